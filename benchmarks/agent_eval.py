"""Real-env score of checkpoints' native agents over many episodes: how wide is a 16-episode score's noise?

    .venv/bin/python benchmarks/agent_eval.py --ckpts checkpoints/crafter-cpu.safetensors runs/x/latest.safetensors \
        [--episodes 96] [--envs 8] [--seed 1234] [--out results/agent_eval.json]

Each checkpoint's actor-critic acts in real Crafter test envs (policy sampled at temperature 1, as in the Dyna
loop's evaluation) through `deltasim.eval.real_eval.evaluate_policy`; besides the score over all episodes, the
score of every consecutive block of 16 episodes is reported (the Dyna loop evaluates 16), so their spread shows
how far apart two 16-episode evaluations of one agent fall.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.eval.crafter_score import PRIOR_COUNT, score_interval, summarize
from deltasim.eval.real_eval import evaluate_policy
from deltasim.training.agents import native_agent_from_checkpoint

RESULTS = Path(__file__).parent / "results"


def score(policy, env_id: str, episodes: int, envs: int, seed: int) -> dict:
    """`policy` over `episodes` real episodes (`envs` test envs seeded from `seed`): its score with a 95%
    interval (`crafter_score.score_interval`'s default, rates from Beta posteriors with episodes weighted
    together; the plain episode bootstrap beside it, which takes a never-seen achievement as certain), return, mean episode length, per-achievement success rates, and the score of each
    consecutive block
    of 16 episodes (in finish order); and per episode its world key, return and unlocked achievements."""
    start = time.perf_counter()
    with torch.no_grad():
        result = evaluate_policy(policy, env_id, envs, episodes, seed=seed)
    blocks = [
        summarize(result.returns[i : i + 16], result.lengths[i : i + 16], result.achievements[i : i + 16])
        .crafter_score_percent
        for i in range(0, episodes - 15, 16)
    ]
    return {
        "episodes": episodes,
        "crafter_score": result.summary.crafter_score_percent,
        "crafter_score_ci95": list(score_interval(result.achievements)),
        "crafter_score_ci95_method": f"bayes, prior {PRIOR_COUNT:g}",
        "crafter_score_ci95_bootstrap": list(score_interval(result.achievements, method="bootstrap")),
        "success_rates_percent": result.summary.success_rates_percent,
        "mean_return": result.summary.mean_return,
        "std_return": result.summary.std_return,
        "mean_length": float(np.mean(result.lengths)),
        "block16_scores": blocks,
        "per_episode": [  # same seed, envs and episodes: the same worlds (`paired_agents.py` pairs them)
            {"world": list(w), "return": r, "unlocked": sorted(name for name, n in a.items() if n > 0)}
            for w, r, a in zip(result.worlds, result.returns, result.achievements, strict=True)
        ],
        "seconds": time.perf_counter() - start,
    }


def evaluate(path: Path, episodes: int, envs: int, seed: int) -> dict:
    """Score of the checkpoint's actor-critic over `episodes` real episodes, and per block of 16."""
    ckpt = load_checkpoint(path)
    policy = native_agent_from_checkpoint(ckpt, seed=seed).policy  # batched, temperature 1
    return {"ckpt": str(path), **score(policy, ckpt.env_id, episodes, envs, seed)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ckpts", type=Path, nargs="+", required=True)
    parser.add_argument("--episodes", type=int, default=96)
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--seed", type=int, default=1234)
    parser.add_argument("--out", type=Path, default=RESULTS / "agent_eval.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    for path in args.ckpts:
        row = evaluate(path, args.episodes, args.envs, args.seed)
        rows.append(row)
        blocks = np.array(row["block16_scores"])
        spread = f", 16-episode blocks {blocks.min():.2f}-{blocks.max():.2f} %" if len(blocks) else ""
        print(f"{path}: score {row['crafter_score']:.2f} % over {args.episodes} episodes, return "
              f"{row['mean_return']:.2f} ± {row['std_return']:.2f}{spread} ({row['seconds']:.0f} s)", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"settings": {k: str(v) for k, v in vars(args).items()}, "runs": rows}, indent=1))


if __name__ == "__main__":
    main()
