"""What the shipped dream pays a uniform random policy: the baseline for the imagined returns of session 25's SB3
runs (same starts, same dream horizon, same 8 envs), as imagined return per dream episode with a 95% bootstrap
interval over episodes, and imagined unlocks per 1 000 imagined steps by achievement.

    .venv/bin/python benchmarks/session25/random_in_dream.py [--horizon 15] [--steps 8000] --out OUT.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from gymnasium.vector import AutoresetMode

from deltasim.checkpoint import load_checkpoint
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.dream.dream_env import DreamVectorEnv
from deltasim.dream.registration import load_components
from deltasim.dream.starts import StoreStarts
from deltasim.eval.rollout_fidelity import bootstrap
from deltasim.training.sb3_agent import imagined_unlock_rates

ROOT = Path(__file__).resolve().parents[2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ckpt", type=Path, default=ROOT / "checkpoints" / "crafter-cpu.safetensors")
    parser.add_argument("--store", type=Path, default=ROOT / "runs" / "s23" / "agentmix")
    parser.add_argument("--horizon", type=int, default=15)
    parser.add_argument("--steps", type=int, default=8000, help="imagined steps, all envs together")
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    components = load_components(ckpt, "cpu")
    sampler = SegmentSampler(EpisodeStore.open(args.store), "train", alpha=ckpt.config.sampler.alpha, seed=args.seed)
    starts = StoreStarts(sampler, ckpt.config.actor_critic.burn_in)
    env = DreamVectorEnv(components.tokenizer, components.world_model, starts, num_envs=args.envs,
                         horizon=args.horizon, autoreset_mode=AutoresetMode.SAME_STEP, render_mode=None)
    env.reset(seed=args.seed)
    rng = np.random.default_rng(args.seed)
    returns, running = [], np.zeros(args.envs)
    for _ in range(args.steps // args.envs):
        _, rewards, terminated, truncated, _ = env.step(rng.integers(0, env.single_action_space.n, args.envs))
        running += rewards
        for i in np.flatnonzero(terminated | truncated):
            returns.append(running[i])
            running[i] = 0.0
    returns = np.asarray(returns)
    mean, low, high = bootstrap(returns, rng, rounds=2000)
    paid = imagined_unlock_rates(env.dream.paid_unlocks, env.dream.imagined_steps)
    result = {"ckpt": str(args.ckpt), "store": str(args.store), "horizon": args.horizon, "envs": args.envs,
              "imagined_steps": env.dream.imagined_steps, "episodes": len(returns),
              "imagined_return": mean, "imagined_return_ci95": [low, high],
              "imagined_unlocks_per_1k": {k.split("/", 1)[1]: v for k, v in paid.items()}}
    print(json.dumps(result))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
