"""What does a checkpoint's dream pay its own agent, by action? The agent acts in the dream; every imagined
positive reward is binned by the action that earned it.

    .venv/bin/python benchmarks/dream_pay_by_action.py CKPT --store STORE [--envs 16] [--steps 90]
        [--out results/dream_pay_by_action.json]

Dream episodes start from real contexts of `--store` (train split, as the Dyna loop's actor-critic starts) and
are cut after 15 imagined steps; the checkpoint's actor-critic samples its actions (temperature 1; its LSTM
starts fresh at each dream episode). Compare the paid reward per step with what the same agent earns in the real
game (the Dyna loop's `return/real_collect_reward_per_step`): benchmarks/README.md, "Dyna loop from a checkpoint".
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.dream.registration import make_dream_vector_env
from deltasim.envs.crafter import ACTION_NAMES
from deltasim.training.agents import native_agent_from_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=90, help="imagined steps per env")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "dream_pay_by_action.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    env = make_dream_vector_env(ckpt, num_envs=args.envs, store=args.store, horizon=15)
    policy = native_agent_from_checkpoint(ckpt, seed=args.seed).policy
    obs, info = env.reset(seed=args.seed)
    policy.observe_infos(info)
    n = len(ACTION_NAMES)
    paid, taken, confident = np.zeros(n), np.zeros(n), np.zeros(n)
    for _ in range(args.steps):
        actions = policy(obs)
        obs, rewards, terminated, truncated, info = env.step(actions)
        np.add.at(paid, actions, np.clip(rewards, 0, None))
        np.add.at(taken, actions, 1)
        np.add.at(confident, actions, (rewards > 0.5).astype(float))
        done = terminated | truncated
        if done.any():
            policy.reset(np.flatnonzero(done))
        policy.observe_infos(info)
    env.close()
    rows = {ACTION_NAMES[k]: {"steps": int(taken[k]), "paid": float(paid[k]), "rewards_over_0.5": int(confident[k])}
            for k in np.argsort(-paid) if taken[k] > 0}
    result = {"ckpt": str(args.ckpt), "store": str(args.store), "gain_floor": ckpt.config.world_model.imagined_gain_floor,
              "imagined_steps": int(taken.sum()), "paid_per_step": float(paid.sum() / taken.sum()), "by_action": rows}
    for name, r in list(rows.items())[:6]:
        print(f"{name:20s} steps {r['steps']:5d} paid {r['paid']:7.2f} rewards > 0.5: {r['rewards_over_0.5']}")
    print(f"paid per imagined step: {result['paid_per_step']:.4f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
