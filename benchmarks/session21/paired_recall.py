"""Session 21: paired differences of the dreams' event recalls from `event_ceiling.py --arrays DIR`.

    .venv/bin/python benchmarks/session21/paired_recall.py runs/s21_arrays [--base dream] [--out JSON]

Every dream in DIR replayed the same states under the same reference actions, so the difference of two dreams'
recalls is paired (`deltasim.eval.event_recall.paired_difference`): resampling the states (a state's copies
together, 1 000 rounds) and recomputing both recalls on the same draw gives a 95% bootstrap interval of `recall(other) - recall(base)` per event kind (positive and
negative rewards at the same step with the same sign, deaths within one step; `event_recall.event_hits`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from deltasim.eval.event_recall import event_hits, paired_difference, state_counts


def per_state(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per event kind, (real events, hits) summed per state, from one predictor's arrays."""
    data = np.load(path)
    ref = {k[4:]: data[k] for k in data.files if k.startswith("ref_")}
    return state_counts(event_hits(data["rewards"], data["ends"], ref), data["groups"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("arrays", type=Path)
    parser.add_argument("--base", default="dream")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    base = per_state(args.arrays / f"{args.base}.npz")
    result = {"base": args.base, "states": len(base["positive"][0]), "against": {}}
    for path in sorted(args.arrays.glob("dream*.npz")):
        if path.stem != args.base:
            result["against"][path.stem] = paired_difference(base, per_state(path))
            print(path.stem, json.dumps(result["against"][path.stem]))
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=1))
        print("wrote", args.out)


if __name__ == "__main__":
    main()
