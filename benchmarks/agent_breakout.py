"""A short Atari Breakout run of the Dyna loop on the `cpu` preset with the Atari protocol (sign rewards,
scalar critic, alpha 1, horizon 20), cut to minutes: wall time, real frames and the test-mode score with its
human-normalised score.

    .venv/bin/python benchmarks/agent_breakout.py [--epochs 2] [--run-dir runs/agent-breakout]

Writes benchmarks/results/agent_breakout.json. Far from the 100k protocol: a smoke-scale measurement.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from deltasim.config import make_config
from deltasim.training.dyna import train_agent
from deltasim.training.run_config import TrainAgentConfig

REPO = Path(__file__).resolve().parents[1]


def short_breakout_config(epochs: int):
    """The cpu preset with the Atari overlay and a minutes-sized budget."""
    config = make_config("cpu", env_id="atari:Breakout")
    config.tokenizer_optim.steps_first_epoch, config.tokenizer_optim.steps_per_epoch = 150, 50
    config.world_model_optim.steps_first_epoch, config.world_model_optim.steps_per_epoch = 150, 50
    config.actor_critic.steps_per_epoch = 20
    dyna = config.dyna
    dyna.epochs, dyna.eval_every = epochs, epochs
    dyna.collect_steps_first_epoch, dyna.collect_steps_per_epoch = 2000, 1000
    dyna.eval_episodes, dyna.num_test_envs = 4, 4
    return config


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--epochs", type=int, default=2)
    parser.add_argument("--run-dir", type=Path, default=REPO / "runs" / "agent-breakout")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = short_breakout_config(args.epochs)
    start = time.perf_counter()
    options = TrainAgentConfig(
        run_dir=args.run_dir, env="atari:Breakout", device="cpu", threads=1, progress=False
    )
    run_dir = train_agent(options, config)
    wall_s = time.perf_counter() - start
    final = json.loads(sorted((run_dir / "eval").glob("epoch_*.json"))[-1].read_text())
    result = {
        "game": "Breakout",
        "epochs": args.epochs,
        "real_agent_steps": final["frames"],
        "wall_s": wall_s,
        "eval": {
            k: final[k]
            for k in (
                "n_episodes",
                "mean_return",
                "std_return",
                "mean_length",
                "human_normalized_score",
                "returns",
            )
        },
        "machine": "2 AVX2 cores (AMD EPYC), 1 torch thread, no GPU",
    }
    out = REPO / "benchmarks" / "results" / "agent_breakout.json"
    out.write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
