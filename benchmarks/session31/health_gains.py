"""Which positive rewards does the dream miss? Unlocks against health gains, and how far back a gain's cause lies.

    .venv/bin/python benchmarks/session31/health_gains.py --arrays runs/s31/ec_arrays --store runs/s23/agentmix \
        [--context 21] [--out benchmarks/results/health_gains_session31.json]

Crafter pays +1 for an achievement's first unlock and +0.1 per health point gained (-0.1 per point lost), and
`rollout_fidelity`/`event_ceiling` count both kinds of positive reward as one event class. Part 1 splits them, for
every predictor of an `event_ceiling.py --arrays` directory (the game with fresh random draws, the dreams): the
recall of unlocks and of health gains (a step's health change is its reward minus its unlocks), with 95% bootstrap
intervals over states (a state's copies together). Part 2 reads a store's episodes: the game heals one point each
time a hidden counter passes 25 (+1 per step while food, drink and rest are all above zero, +2 asleep) and the
reward shows only the gains below full health, so a gain's timing can be read only from the previous gain;
it reports the steps between consecutive gains in an episode and the share of gains whose previous gain lies
inside a world-model context of `--context` blocks (the step before the predicted transition and the
context - 1 before it), against 32 blocks.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from deltasim.data.store import EpisodeStore
from deltasim.eval.event_recall import state_recall_interval


def health_change(rewards: np.ndarray, unlocks: np.ndarray) -> np.ndarray:
    """Rewards (..., H) minus the unlocks paid at the same step ((..., H, A) bool): the health change x 0.1."""
    return rewards - unlocks.sum(axis=-1)


def recall(real: np.ndarray, hit: np.ndarray, groups: np.ndarray) -> dict:
    """Hits / real events over rows (S, H) with a bootstrap interval over `groups` (S,) resampled whole."""
    return {"real": int(real.sum()), "hits": int(hit.sum()), "recall": float(hit.sum() / max(real.sum(), 1)),
            "ci95": state_recall_interval(real, hit, groups)}


def split_recalls(path: Path) -> dict:
    """Recall of unlocks and of health gains (same step, imagined reward > 0.05) for one predictor's arrays."""
    data = np.load(path)
    valid, ref_r, ref_u = data["ref_valid"], data["ref_rewards"], data["ref_unlocks"]
    hit = data["rewards"] > 0.05
    gains = (health_change(ref_r, ref_u) > 0.05) & valid
    unlocks = ref_u.any(axis=-1) & (ref_r > 0.05) & valid
    return {"unlocks": recall(unlocks, unlocks & hit, data["groups"]),
            "health_gains": recall(gains, gains & hit, data["groups"]),
            "imagined_at_gains_mean": float(data["rewards"][gains].mean()),
            "imagined_elsewhere_mean": float(data["rewards"][valid & ~gains & ~unlocks].mean())}


def gain_gaps(store_path: Path, split: str, contexts: list[int]) -> dict:
    """Steps between consecutive health gains of each episode in a store's split; shares inside each context."""
    gaps: Counter[int] = Counter()
    gains = 0
    with EpisodeStore.open(store_path) as store:
        for episode_id in store.ids(split, complete_only=True):
            episode = store.load(episode_id)
            rewards = np.asarray(episode.rewards, dtype=np.float64)  # (T,)
            paid = np.zeros(len(rewards))
            for step in (episode.unlock_steps or {}).values():
                paid[step] += 1.0
            steps = np.flatnonzero(rewards - paid > 0.05)
            gains += len(steps)
            gaps.update(int(g) for g in np.diff(steps))
    after_one = sum(gaps.values())
    return {"episodes_split": split, "health_gains": gains, "gains_after_a_gain": after_one,
            "gap_counts": dict(sorted(gaps.items())),
            "share_of_gains_whose_previous_gain_is_in_context": {
                str(c): sum(k for g, k in gaps.items() if g <= c - 1) / max(gains, 1) for c in contexts}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arrays", type=Path, required=True)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--split", default="train")
    parser.add_argument("--context", type=int, default=21)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    result = {"predictors": {p.stem: split_recalls(p) for p in sorted(args.arrays.glob("*.npz"))},
              "store": gain_gaps(args.store, args.split, [args.context, 32])}
    for name, row in result["predictors"].items():
        u, g = row["unlocks"], row["health_gains"]
        print(f"{name:24s} unlocks {u['recall']:.3f} [{u['ci95'][0]:.3f}, {u['ci95'][1]:.3f}] of {u['real']}, "
              f"health gains {g['recall']:.3f} [{g['ci95'][0]:.3f}, {g['ci95'][1]:.3f}] of {g['real']}")
    print(json.dumps(result["store"], indent=1))
    if args.out:
        args.out.write_text(json.dumps({"settings": {k: str(v) for k, v in vars(args).items()}, **result}, indent=1))


if __name__ == "__main__":
    main()
