"""Which actions a policy took in the real game: the share of each Crafter action, read from an episode store.

    .venv/bin/python benchmarks/action_shares.py STORE [--split train] [--ids FIRST LAST]...
        [--out benchmarks/results/action_shares.json]

Each `--ids FIRST LAST` (inclusive; repeatable) is one group, e.g. the episodes a Dyna run collected in an epoch
range; without it, the whole split is one group. For every group: episodes, steps, the share of each action
over all its steps (noop, moves, do, sleep, place_*, make_*), and a 95% bootstrap interval over episodes for
`place_plant` and `do` (the two actions a dream-trained Crafter agent is prone to farm).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from deltasim.data.store import EpisodeStore
from deltasim.envs.crafter import ACTION_NAMES

RESULTS = Path(__file__).parent / "results"


def action_counts(store: EpisodeStore, ids: list[int]) -> np.ndarray:
    """int (E, A): how often each episode of `ids` took each action."""
    counts = np.zeros((len(ids), len(ACTION_NAMES)), dtype=np.int64)
    for row, episode_id in enumerate(ids):
        actions = store.read(episode_id, 0, store.info(episode_id).length)["actions"]
        counts[row] = np.bincount(actions.astype(np.int64), minlength=len(ACTION_NAMES))[: len(ACTION_NAMES)]
    return counts


def bootstrap_share(counts: np.ndarray, column: int, seed: int = 0, draws: int = 2000) -> list[float]:
    """95% interval of one action's pooled share, resampling episodes."""
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(counts), size=(draws, len(counts)))
    totals = counts.sum(1)
    shares = counts[picks, column].sum(1) / np.maximum(totals[picks].sum(1), 1)
    return [float(np.quantile(shares, 0.025)), float(np.quantile(shares, 0.975))]


def group_report(counts: np.ndarray) -> dict:
    """Episodes, steps and action shares of one group."""
    pooled = counts.sum(0)
    shares = pooled / max(pooled.sum(), 1)
    report = {"episodes": len(counts), "steps": int(pooled.sum()),
              "shares": {name: round(float(s), 4) for name, s in zip(ACTION_NAMES, shares, strict=True)}}
    for name in ("place_plant", "do"):
        report[f"{name}_interval"] = [round(v, 4) for v in bootstrap_share(counts, ACTION_NAMES.index(name))]
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("store", type=Path)
    parser.add_argument("--split", default="train")
    parser.add_argument("--ids", type=int, nargs=2, action="append", metavar=("FIRST", "LAST"))
    parser.add_argument("--out", type=Path, default=RESULTS / "action_shares.json")
    args = parser.parse_args()
    store = EpisodeStore.open(args.store)
    available = store.ids(args.split, complete_only=True)
    ranges = args.ids or [[min(available), max(available)]]
    groups = {}
    for first, last in ranges:
        ids = [i for i in available if first <= i <= last]
        if not ids:
            raise SystemExit(f"no complete {args.split} episodes with ids in [{first}, {last}] in {args.store}")
        groups[f"{first}-{last}"] = group_report(action_counts(store, ids))
        g = groups[f"{first}-{last}"]
        print(f"ids {first}-{last}: {g['episodes']} episodes, {g['steps']} steps, place_plant "
              f"{g['shares']['place_plant']:.3f} {g['place_plant_interval']}, do {g['shares']['do']:.3f}, moves "
              + " ".join(f"{n[5:]} {g['shares'][n]:.3f}" for n in ACTION_NAMES if n.startswith("move")))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"store": str(args.store), "split": args.split, "groups": groups}, indent=1))


if __name__ == "__main__":
    main()
