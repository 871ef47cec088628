"""Two agents scored on the same real worlds, compared paired: the score difference with an interval (`paired_score_difference`).

    .venv/bin/python benchmarks/paired_agents.py FIRST.json[:RUN] SECOND.json[:RUN] [--out results/paired.json]

Each file is a result of `agent_eval.py` (RUN: the index into its `runs`, default 0) or of a script that merges
`agent_eval.score` into its top level (`sb3_frozen_dream.py`, ...), written since session 31 with `per_episode`
records. With the same seed, env count and episode count `evaluate_policy` plays the same worlds under the same
keys (env index, episode index in that env), whatever the policy: the episodes are matched by key and resampled
together (`deltasim.eval.crafter_score.paired_score_difference`), so the luck of the worlds, which the two
agents share, cancels out of the interval. Unmatched keys are an error.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from deltasim.eval.crafter_score import PRIOR_COUNT, paired_score_difference


def episodes(spec: str) -> tuple[str, dict[tuple[int, int], dict[str, int]]]:
    """`FILE[:RUN]` -> (its checkpoint or file name, {world key: {achievement: 1}})."""
    path, _, run = spec.partition(":")
    data = json.loads(Path(path).read_text())
    row = data["runs"][int(run or 0)] if "runs" in data else data
    if "per_episode" not in row:
        raise SystemExit(f"{spec}: has no per_episode records (written before session 31): evaluate it again")
    return row.get("ckpt", path), {tuple(ep["world"]): dict.fromkeys(ep["unlocked"], 1) for ep in row["per_episode"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("first")
    parser.add_argument("second")
    parser.add_argument("--rounds", type=int, default=4000)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    (name_a, a), (name_b, b) = episodes(args.first), episodes(args.second)
    if set(a) != set(b):
        raise SystemExit(f"the two files hold different worlds ({len(set(a) ^ set(b))} keys unmatched): evaluate "
                         "both with the same --seed, --envs and --episodes")
    keys = sorted(a)
    first, second = [a[k] for k in keys], [b[k] for k in keys]
    point, low, high = paired_score_difference(first, second, rounds=args.rounds)
    _, boot_low, boot_high = paired_score_difference(first, second, rounds=args.rounds, method="bootstrap")
    print(f"{name_b} minus {name_a} over {len(keys)} paired worlds: {point:+.2f} points [{low:+.2f}, {high:+.2f}] "
          f"(episode bootstrap, a never-seen achievement certain: [{boot_low:+.2f}, {boot_high:+.2f}])")
    if args.out:
        args.out.write_text(json.dumps({"first": args.first, "second": args.second, "worlds": len(keys),
                                        "difference": point, "ci95": [low, high],
                                        "ci95_method": f"bayes, prior {PRIOR_COUNT:g}",
                                        "ci95_bootstrap": [boot_low, boot_high]}, indent=1))


if __name__ == "__main__":
    main()
