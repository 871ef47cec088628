"""Session 34: SB3 PPO's real Crafter score in a dream over all its seeds, as one figure with two intervals.

    .venv/bin/python benchmarks/session34/sb3_pooled.py [--label session33_crafts] [--out JSON]

Every seed of session 25's recipe (horizon 15, entropy 0.01, 128 x 8 steps per update, batch 256, 90 000 imagined
steps) is scored on the same 96 real worlds of eval seed 1234. Two intervals answer two questions:
- `ci95_bayes_over_worlds` (and the bootstrap's beside it): these trained policies' score, their episodes pooled
  (session 32's `pooled_over_worlds`: every seed's episode in a world carries that world's weight): how sure the 96
  worlds make the figure;
- `ci95_over_seeds`: a t interval over the per-seed scores: where the score of a new training seed may fall.
Needs the result files' per-episode records (written since session 33).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "session32"))
from rescore_intervals import pooled_over_worlds  # noqa: E402

RESULTS = Path(__file__).resolve().parents[1] / "results"
RECIPE = "h15_ent0.01_n128_b256_seed{}_90000.json"
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228,
        11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131}
"""97.5% quantile of Student's t by degrees of freedom (the seed interval: at most 16 seeds)."""


def pooled(files: list[Path], rounds: int = 4000) -> dict:
    """The pooled score of these result files' episodes with the interval over worlds and the one over seeds."""
    runs = [json.loads(f.read_text()) for f in files]
    missing = [f.name for f, r in zip(files, runs, strict=True) if not r.get("per_episode")]
    if missing:
        raise SystemExit(f"no per-episode records in {missing}: they cannot be pooled")
    seeds = np.array([r["crafter_score"] for r in runs])
    half = T975[len(seeds) - 1] * seeds.std(ddof=1) / np.sqrt(len(seeds)) if len(seeds) > 1 else np.nan
    return {"files": [f.name for f in files], "episodes": sum(len(r["per_episode"]) for r in runs),
            **pooled_over_worlds([r["per_episode"] for r in runs], rounds),
            "seed_scores": [round(float(s), 3) for s in seeds], "seed_mean": round(float(seeds.mean()), 3),
            "ci95_over_seeds": [round(float(seeds.mean() - half), 3), round(float(seeds.mean() + half), 3)]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--label", default="session33_crafts", help="result files sb3_frozen_dream_LABEL_<recipe>")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    files = [RESULTS / f"sb3_frozen_dream_{args.label}_{RECIPE.format(s)}" for s in range(16)]
    result = {"label": args.label, **pooled([f for f in files if f.is_file()])}
    print(json.dumps(result, indent=1))
    out = args.out or RESULTS / f"sb3_pooled_{args.label}.json"
    out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
