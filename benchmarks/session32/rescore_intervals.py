"""Session 32: the score intervals of session 31's 288-world runs (the first committed agent results with
per-episode records) again, with `score_interval`'s new default (rates from Beta(k + 0.1, n - k + 0.1) posteriors,
episodes weighted together) beside the episode bootstrap they were reported with, and the paired difference both
ways; then the shipped agent's runs on those worlds that keep per-episode records (session 31's and session 32's
three) pooled: every run's episode in a world carries that world's weight, so the interval is over worlds.

    .venv/bin/python benchmarks/session32/rescore_intervals.py [--out benchmarks/results/rescored_intervals_session32.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from deltasim.eval.crafter_score import paired_score_difference, score_interval, summarize

RESULTS = Path(__file__).resolve().parents[1] / "results"
SESSION31 = RESULTS / "agent_eval_session31_paired_shipped_dyna30e6_seed2024.json"
SHIPPED_RUNS = [SESSION31] + [RESULTS / f"agent_eval_session32_shipped_288_seed2024{tail}.json"
                              for tail in ("", "_run4", "_run5")]


def pooled_over_worlds(runs: list[list[dict]], rounds: int = 4000) -> dict:
    """Score of several runs' per-episode records on the same worlds pooled, with a 95% interval whose rounds weight
    worlds (all runs' episodes in a world together, `score_interval(groups=...)`)."""
    episodes = [ep for run in runs for ep in run]
    achievements = [dict.fromkeys(ep["unlocked"], 1) for ep in episodes]
    groups = [hash(tuple(ep["world"])) for ep in episodes]
    score = summarize([0.0] * len(episodes), [1] * len(episodes), achievements).crafter_score_percent
    return {"runs": len(runs), "worlds": len(set(groups)), "crafter_score": round(score, 3),
            "ci95_bayes_over_worlds": [round(x, 3) for x in score_interval(achievements, rounds, groups=groups)],
            "ci95_bootstrap_over_worlds": [round(x, 3) for x in score_interval(achievements, rounds, groups=groups,
                                                                             method="bootstrap")]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=RESULTS / "rescored_intervals_session32.json")
    args = parser.parse_args()
    runs = json.loads(SESSION31.read_text())["runs"]
    episodes = [[dict.fromkeys(ep["unlocked"], 1) for ep in sorted(run["per_episode"], key=lambda e: e["world"])]
                for run in runs]
    rows = []
    for run, eps in zip(runs, episodes, strict=True):
        rows.append({"ckpt": run["ckpt"], "episodes": len(eps), "crafter_score": round(run["crafter_score"], 3),
                     "ci95_bayes": [round(x, 3) for x in score_interval(eps, rounds=4000)],
                     "ci95_bootstrap": [round(x, 3) for x in score_interval(eps, rounds=4000, method="bootstrap")]})
        print(rows[-1])
    point, low, high = paired_score_difference(*episodes, rounds=4000)
    _, b_low, b_high = paired_score_difference(*episodes, rounds=4000, method="bootstrap")
    paired = {"second_minus_first": round(point, 3), "ci95_bayes": [round(low, 3), round(high, 3)],
              "ci95_bootstrap": [round(b_low, 3), round(b_high, 3)]}
    print(paired)
    shipped = [json.loads(path.read_text())["runs"][0]["per_episode"] for path in SHIPPED_RUNS]
    pooled = {"files": [p.name for p in SHIPPED_RUNS], **pooled_over_worlds(shipped),
              "run_scores": [round(json.loads(p.read_text())["runs"][0]["crafter_score"], 3) for p in SHIPPED_RUNS]}
    print(pooled)
    args.out.write_text(json.dumps({"source": str(SESSION31.name), "runs": rows, "paired": paired,
                                    "shipped_pooled": pooled}, indent=1))


if __name__ == "__main__":
    main()
