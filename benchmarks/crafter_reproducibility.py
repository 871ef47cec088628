"""How long real Crafter trajectories stay identical for the same seed and actions.

    python benchmarks/crafter_reproducibility.py [--pairs 32] [--steps 400]

For each seed, two `make_real_env("crafter")` envs in this process are reset with the same seed and stepped
with the same uniform-random actions; the first step whose observation (or reward / end flag) differs is
recorded (None: identical for all `--steps`, or both ended identically). Crafter keeps its objects in
`set`s ordered by memory address, so the order in which creatures move is not fixed by the seed. Writes
`results/crafter_reproducibility.json`.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from deltasim.envs import make_real_env

RESULTS = Path(__file__).parent / "results"


def first_divergence(seed: int, steps: int) -> int | None:
    """Step (1-based) at which two identically seeded, identically driven envs first differ; None if never."""
    a, b = make_real_env("crafter"), make_real_env("crafter")
    rng = np.random.default_rng(seed)
    oa, _ = a.reset(seed=seed)
    ob, _ = b.reset(seed=seed)
    if not np.array_equal(oa, ob):
        return 0
    try:
        for t in range(1, steps + 1):
            action = int(rng.integers(a.action_space.n))
            ra, rb = a.step(action), b.step(action)
            if not (np.array_equal(ra[0], rb[0]) and ra[1:4] == rb[1:4]):
                return t
            if ra[2] or ra[3]:
                return None
    finally:
        a.close()
        b.close()
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pairs", type=int, default=32)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--out", type=Path, default=RESULTS / "crafter_reproducibility.json")
    args = parser.parse_args()
    found = [first_divergence(seed, args.steps) for seed in range(args.pairs)]
    diverged = sorted(t for t in found if t is not None)
    result = {
        "pairs": args.pairs, "steps": args.steps, "first_divergence": found,
        "diverged": len(diverged), "identical_until_end_or_limit": args.pairs - len(diverged),
        "min": min(diverged, default=None), "median": float(np.median(diverged)) if diverged else None,
        "max": max(diverged, default=None), "load_average": os.getloadavg(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(json.dumps({k: v for k, v in result.items() if k != "first_divergence"}))


if __name__ == "__main__":
    main()
