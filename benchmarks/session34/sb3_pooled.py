"""Session 34: SB3 PPO's real Crafter score in a dream over all its seeds, as one figure with two intervals.

    .venv/bin/python benchmarks/session34/sb3_pooled.py [--label session33_crafts] [--seeds 0 1 2] [--against LABEL]
        [--out JSON]

Every seed of session 25's recipe (horizon 15, entropy 0.01, 128 x 8 steps per update, batch 256, 90 000 imagined
steps) is scored on the same 96 real worlds of eval seed 1234. Two intervals answer two questions:
- `ci95_bayes_over_worlds` (and the bootstrap's beside it): these trained policies' score, their episodes pooled
  (session 32's `pooled_over_worlds`: every seed's episode in a world carries that world's weight): how sure the 96
  worlds make the figure;
- `ci95_over_seeds`: a t interval over the per-seed scores: where the score of a new training seed may fall.
- `--against LABEL` (session 35): the score of LABEL's seeds subtracted, paired: each (seed, world) episode of
  one dream against the same seed's episode in the same world of the other (`paired_score_difference`; rows are
  weighted one by one, so a world's three or four seeds do not move together: a little narrower than a world
  resampling would be).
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

from deltasim.eval.crafter_score import paired_score_difference  # noqa: E402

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


def paired_over_seeds(first: list[Path], second: list[Path]) -> dict:
    """Score of `second`'s episodes minus `first`'s, each (seed, world) episode matched (same seed order)."""
    rows_a, rows_b = [], []
    for a, b in zip(first, second, strict=True):
        ea = {tuple(ep["world"]): ep for ep in json.loads(a.read_text())["per_episode"]}
        eb = {tuple(ep["world"]): ep for ep in json.loads(b.read_text())["per_episode"]}
        if ea.keys() != eb.keys():
            raise SystemExit(f"{a.name} and {b.name} were not played on the same worlds")
        for key in sorted(ea):
            rows_a.append(dict.fromkeys(ea[key]["unlocked"], 1))
            rows_b.append(dict.fromkeys(eb[key]["unlocked"], 1))
    point, low, high = paired_score_difference(rows_a, rows_b, rounds=4000)
    return {"pairs": len(rows_a), "difference": round(point, 3), "ci95": [round(low, 3), round(high, 3)]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--label", default="session33_crafts", help="result files sb3_frozen_dream_LABEL_<recipe>")
    parser.add_argument("--seeds", type=int, nargs="*", default=None, help="only these seeds (default: every one found)")
    parser.add_argument("--against", default=None, help="another label: the paired difference label - against")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    files = [RESULTS / f"sb3_frozen_dream_{args.label}_{RECIPE.format(s)}" for s in (args.seeds or range(16))]
    if args.seeds and not all(f.is_file() for f in files):
        raise SystemExit(f"missing: {[f.name for f in files if not f.is_file()]}")
    files = [f for f in files if f.is_file()]
    result = {"label": args.label, **pooled(files)}
    if args.against:
        others = [RESULTS / f.name.replace(args.label, args.against, 1) for f in files]
        result["against"] = {"label": args.against, **pooled(others),
                             "paired_difference": paired_over_seeds(others, files)}
    print(json.dumps(result, indent=1))
    tag = ("" if not args.seeds else "_seeds" + "-".join(map(str, args.seeds))) + (f"_vs_{args.against}" if args.against else "")
    out = args.out or RESULTS / f"sb3_pooled_{args.label}{tag}.json"
    out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
