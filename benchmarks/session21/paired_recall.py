"""Session 21: paired differences of the dreams' event recalls from `event_ceiling.py --arrays DIR`.

    .venv/bin/python benchmarks/session21/paired_recall.py runs/s21_arrays [--base dream] [--out JSON]

Every dream in DIR replayed the same states under the same reference actions, so the difference of two dreams'
recalls is paired: resampling the states (a state's copies together, 1 000 rounds) and recomputing both recalls
on the same draw gives a 95% bootstrap interval of `recall(other) - recall(base)` per event kind (positive and
negative rewards at the same step with the same sign, deaths within one step; `event_ceiling.event_hits`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from event_ceiling import event_hits, state_counts  # noqa: E402


def per_state(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per event kind, (real events, hits) summed per state, from one predictor's arrays."""
    data = np.load(path)
    ref = {k[4:]: data[k] for k in data.files if k.startswith("ref_")}
    return state_counts(event_hits(data["rewards"], data["ends"], ref), data["groups"])


def paired_difference(base: dict, other: dict, rounds: int = 1000, seed: int = 0) -> dict[str, dict]:
    """Per event kind: both recalls, their difference and its 95% paired bootstrap interval over states."""
    rng = np.random.default_rng(seed)
    n = len(next(iter(base.values()))[0])
    picks = rng.integers(0, n, size=(rounds, n))
    out = {}
    for name in base:
        (real_b, hit_b), (real_o, hit_o) = base[name], other[name]
        if not np.array_equal(real_b, real_o):
            raise SystemExit(f"{name}: the two predictors were not scored against the same reference events")
        den = real_b[picks].sum(axis=1)
        diff = (hit_o[picks].sum(axis=1) - hit_b[picks].sum(axis=1)) / np.maximum(den, 1)
        out[name] = {"real": int(real_b.sum()), "base_recall": round(float(hit_b.sum() / real_b.sum()), 3),
                     "recall": round(float(hit_o.sum() / real_b.sum()), 3),
                     "difference": round(float((hit_o.sum() - hit_b.sum()) / real_b.sum()), 3),
                     "interval": [round(float(q), 3) for q in np.percentile(diff, [2.5, 97.5])]}
    return out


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
