"""What ends Crafter episodes: the health losses before each death, read from an episode store.

    .venv/bin/python benchmarks/crafter_deaths.py STORE [--split train] [--ids FIRST LAST] [--window 15]
        [--out benchmarks/results/crafter_deaths.json]

Crafter's reward is the number of achievements the step unlocked plus (health change) / 10, so with the store's
recorded unlock steps (`Episode.unlock_steps`) each step's health change is exact: round(10 * (r_t - unlocks_t)).
For every terminated episode (ids in `--ids` when given, inclusive) it takes the health losses of the last
`--window` steps and sorts the death by the largest single loss: >= 2 points at once is an attack (a zombie
deals 2, or 7 to a sleeping player; a skeleton's arrow 2), 1-point losses only are Crafter's needs (food, drink
or energy at 0) or lava. It also reports the episode lengths and how many steps of a life lose health. Stores collected before unlock steps were recorded are refused.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from deltasim.data.store import EpisodeStore
from deltasim.data.unlocks import health_changes

RESULTS = Path(__file__).parent / "results"


def death_kind(changes: np.ndarray, window: int) -> str:
    """The class of a death from the health changes of its episode."""
    losses = -changes[-window:][changes[-window:] < 0]
    if len(losses) == 0:
        return "no loss in the window"
    if losses.max() >= 7:
        return "hit of 7+ (zombie on a sleeping player)"
    if losses.max() >= 2:
        return "hit of 2-6 (zombie or arrow)"
    return "1-point losses only (needs at 0, lava)"


def deaths(store: EpisodeStore, split: str, ids: tuple[int, int] | None, window: int) -> dict:
    """Counts of death kinds, episode lengths and health-loss events over the selected episodes."""
    kinds, lengths, loss_events = Counter(), [], []
    for episode_id in store.ids(split):
        episode_id = int(episode_id)
        if ids is not None and not ids[0] <= episode_id <= ids[1]:
            continue
        info = store.info(episode_id)
        if info.unlock_steps is None:
            raise SystemExit(f"episode {episode_id} of {store.root} records no unlock steps: collect it again with "
                             "this version (`python -m deltasim collect`)")
        if not info.complete:
            continue
        episode = store.load(episode_id)
        if not bool(np.asarray(episode.terminated).any()):
            continue
        changes = health_changes(episode.rewards, info.unlock_steps)
        kinds[death_kind(changes, window)] += 1
        lengths.append(len(changes))
        loss_events.append(int((changes < 0).sum()))
    if not lengths:
        raise SystemExit("no complete terminated episode selected")
    return {"deaths": len(lengths), "kinds": dict(kinds.most_common()),
            "length_mean": float(np.mean(lengths)), "length_median": float(np.median(lengths)),
            "health_loss_steps_per_life": float(np.mean(loss_events))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("store", type=Path)
    parser.add_argument("--split", default="train")
    parser.add_argument("--ids", type=int, nargs=2, default=None, metavar=("FIRST", "LAST"))
    parser.add_argument("--window", type=int, default=15)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    result = {"store": str(args.store), "split": args.split, "ids": args.ids, "window": args.window,
              **deaths(EpisodeStore.open(args.store), args.split, tuple(args.ids) if args.ids else None, args.window)}
    print(json.dumps(result, indent=1))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
