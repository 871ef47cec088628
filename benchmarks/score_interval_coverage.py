"""How often does a 95% Crafter-score interval hold the true score? Simulated evaluations of known agents.

    .venv/bin/python benchmarks/score_interval_coverage.py [--sims 300] [--episodes 96 288] [--priors 0.05 0.1 0.25 0.5]

Two runs of the shipped agent on the same 288 worlds (sessions 24 and 31) scored 3.75% [3.13, 4.23] and 2.88%
[2.62, 3.08]: each interval excludes the other run's point. The rare achievements (coal, stone, furnace, placed
stone: 2-4 episodes of 288 in one run, none in the other) decide such scores, and the episode bootstrap takes an
achievement no episode unlocked as certainly never unlocked. Here agents whose true score is known play simulated
evaluations of `--episodes` episodes, and each interval method is scored by its coverage (the share of
evaluations whose interval holds the truth) and by the share that misses below / above it:

- `independent:<run>`: the true agent unlocks each achievement independently at a measured run's rates (the
  session-24 shipped run, the two session-31 runs), so rare achievements are truly > 0 yet often never seen;
- `episodes:<run>`: the true agent is the measured run's own 288 episodes (drawn with replacement), so
  achievements keep their correlations (stone, furnace and placed stone go together) and the never-seen ones are
  truly 0.

Methods: `bootstrap` (episodes resampled, percentile interval: `score_interval(method="bootstrap")`), `basic`
(the same draws reflected about the point, 2 S - q), and `bayes@a` (`score_interval(method="bayes", prior=a)`:
rates from Beta(k + a, n - k + a) posteriors with episode weights shared, `crafter_score.posterior_rates`).
Writes benchmarks/results/score_interval_coverage.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from deltasim.eval.crafter_score import ACHIEVEMENTS, crafter_score, score_interval

RESULTS = Path(__file__).parent / "results"
SESSION24 = RESULTS / "agent_eval_session24_shipped_288_seed2024.json"
SESSION31 = RESULTS / "agent_eval_session31_paired_shipped_dyna30e6_seed2024.json"


def run_row(path: Path, index: int = 0) -> dict:
    data = json.loads(path.read_text())
    return data["runs"][index] if "runs" in data else data


def true_agents() -> dict[str, tuple[str, np.ndarray]]:
    """name -> (kind, rates (22,) in [0, 1] for `independent`, episodes (n, 22) 0/1 for `episodes`)."""
    rows = {"shipped_s24": run_row(SESSION24), "shipped_s31": run_row(SESSION31, 0), "dyna_e6_s31": run_row(SESSION31, 1)}
    agents = {f"independent:{name}": ("independent", np.array([row["success_rates_percent"][a] / 100.0
                                                                 for a in ACHIEVEMENTS]))
              for name, row in rows.items()}
    for name in ("shipped_s31", "dyna_e6_s31"):
        episodes = np.array([[a in ep["unlocked"] for a in ACHIEVEMENTS] for ep in rows[name]["per_episode"]], float)
        agents[f"episodes:{name}"] = ("episodes", episodes)
    return agents


def simulate(kind: str, truth: np.ndarray, n: int, rng: np.random.Generator) -> list[dict[str, int]]:
    """One evaluation of n episodes of the true agent, as achievement dicts."""
    if kind == "independent":
        unlocked = rng.random((n, len(ACHIEVEMENTS))) < truth
    else:
        unlocked = truth[rng.integers(0, len(truth), n)] > 0
    return [{a: 1 for a, hit in zip(ACHIEVEMENTS, row, strict=True) if hit} for row in unlocked]


def intervals(episodes: list[dict[str, int]], priors: list[float], rounds: int, seed: int) -> dict[str, tuple]:
    """Each method's 95% interval of one evaluation."""
    unlocked = np.array([[a in ep for a in ACHIEVEMENTS] for ep in episodes], float)
    point = crafter_score(100.0 * unlocked.mean(axis=0))
    low, high = score_interval(episodes, rounds=rounds, seed=seed, method="bootstrap")
    out = {"bootstrap": (low, high), "basic": (2 * point - high, 2 * point - low)}
    for a in priors:
        out[f"bayes@{a:g}"] = score_interval(episodes, rounds=rounds, seed=seed, method="bayes", prior=a)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sims", type=int, default=300)
    parser.add_argument("--episodes", type=int, nargs="+", default=[96, 288])
    parser.add_argument("--priors", type=float, nargs="+", default=[0.05, 0.1, 0.25, 0.5])
    parser.add_argument("--rounds", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=RESULTS / "score_interval_coverage.json")
    args = parser.parse_args()
    start, rng, table = time.perf_counter(), np.random.default_rng(0), []
    for name, (kind, truth) in true_agents().items():
        rates = truth if kind == "independent" else truth.mean(axis=0)
        true_score = crafter_score(100.0 * rates)
        for n in args.episodes:
            tally: dict[str, list[float]] = {}
            for sim in range(args.sims):
                for method, (low, high) in intervals(simulate(kind, truth, n, rng), args.priors, args.rounds,
                                                     sim).items():
                    t = tally.setdefault(method, [0, 0, 0, 0.0])
                    t[0] += low <= true_score <= high
                    t[1] += high < true_score
                    t[2] += low > true_score
                    t[3] += high - low
            for method, (held, below, above, width) in tally.items():
                table.append({"agent": name, "true_score": round(true_score, 3), "episodes": n, "method": method,
                              "coverage": round(held / args.sims, 3), "interval_below_truth": round(below / args.sims, 3),
                              "interval_above_truth": round(above / args.sims, 3),
                              "mean_width": round(width / args.sims, 3)})
            print(name, n, {r["method"]: r["coverage"] for r in table[-len(tally):]}, flush=True)
    result = {"sims": args.sims, "rounds": args.rounds, "level": 0.95, "rows": table,
              "seconds": round(time.perf_counter() - start, 1), "load_average": [round(x, 2) for x in os.getloadavg()]}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    methods = list(dict.fromkeys(r["method"] for r in table))
    lines = ["| true agent | true score | episodes | " + " | ".join(methods) + " |",
             "|---|---|---|" + "---|" * len(methods)]
    for key in dict.fromkeys((r["agent"], r["episodes"]) for r in table):
        rows = {r["method"]: r for r in table if (r["agent"], r["episodes"]) == key}
        cells = [f"{rows[m]['coverage']:.2f} ({rows[m]['interval_below_truth']:.2f} / {rows[m]['interval_above_truth']:.2f})"
                 for m in methods]
        lines.append(f"| {key[0]} | {rows[methods[0]]['true_score']:.2f} | {key[1]} | " + " | ".join(cells) + " |")
    note = (f"\nCoverage of 95% intervals over {args.sims} simulated evaluations each (in brackets: the share whose "
            "interval lies wholly below / above the true score).\n")
    args.out.with_suffix(".md").write_text("\n".join(lines) + "\n" + note)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
