"""Session 16, issue 13: does the native agent score more in the real game when it samples at another
temperature? Crafter's score rewards breadth, and the shipped agent presses some actions (sleep: ~0.4% of its
awake steps) almost never. Each temperature is scored on 96 real episodes at a *selection* seed; the best one and
temperature 1 are then scored on the usual evaluation seed 1234 (never used for the choice).

    .venv/bin/python benchmarks/session16/temperature.py CKPT [--temperatures 0.7 1 1.3 1.6] [--select-seed 999]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from agent_eval import score  # noqa: E402

from deltasim.checkpoint import load_checkpoint  # noqa: E402
from deltasim.training.agents import native_agent_from_checkpoint  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--temperatures", type=float, nargs="+", default=[0.7, 1.0, 1.3, 1.6])
    parser.add_argument("--select-seed", type=int, default=999)
    parser.add_argument("--eval-seed", type=int, default=1234)
    parser.add_argument("--episodes", type=int, default=96)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(1)
    ckpt = load_checkpoint(args.ckpt)

    def run(temperature: float, seed: int) -> dict:
        policy = native_agent_from_checkpoint(ckpt, seed=seed).policy
        policy.temperature = temperature
        row = {"temperature": temperature, "seed": seed, **score(policy, ckpt.env_id, args.episodes, 8, seed)}
        print(f"T={temperature} seed {seed}: {row['crafter_score']:.2f} % {row['crafter_score_ci95']}", flush=True)
        return row

    selection = [run(t, args.select_seed) for t in args.temperatures]
    best = max(selection, key=lambda r: r["crafter_score"])["temperature"]
    final = [run(t, args.eval_seed) for t in sorted({best, 1.0})]
    args.out.write_text(json.dumps({"ckpt": str(args.ckpt), "selection": selection, "best": best,
                                    "evaluation": final}, indent=1))


if __name__ == "__main__":
    main()
