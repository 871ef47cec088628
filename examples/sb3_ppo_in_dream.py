"""Train Stable-Baselines3 PPO inside a Δ-IRIS dream, then evaluate the policy in the real Crafter env.

    python examples/sb3_ppo_in_dream.py [--ckpt checkpoints/crafter-cpu.safetensors] --steps 200000 \\
        --num-envs 16 --eval-episodes 16

The dream is one batched world model behind the Gymnasium vector API:

    venv = gym.make_vec("DeltaIris-Crafter-v0", num_envs=N, ckpt=PATH, device=...)   # import deltasim registers it
    model = PPO("CnnPolicy", SB3VecEnv(venv)).learn(steps)                              # SB3 never sees the model

Observations are uint8 (64, 64, 3) frames as in the real env, so the same policy then plays real Crafter
(`make_real_vector_env("crafter", ...)`) without any change; the script prints the mean return, episode length
and Crafter score of K real episodes.
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

import deltasim  # noqa: F401  (registers DeltaIris-Crafter-v0)
from deltasim.envs import make_real_vector_env
from deltasim.eval.crafter_score import ACHIEVEMENTS, CrafterSummary, summarize
from deltasim.sb3 import SB3VecEnv


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--ckpt", default=None, help="world-model checkpoint (.safetensors with a start bank; default: the shipped one)"
    )
    parser.add_argument("--steps", type=int, default=100_000, help="PPO timesteps in the dream (all envs)")
    parser.add_argument("--num-envs", type=int, default=16, help="dream envs stepped together")
    parser.add_argument("--n-steps", type=int, default=128, help="PPO rollout length per env")
    parser.add_argument("--batch-size", type=int, default=64, help="PPO minibatch (at most n-steps x num-envs)")
    parser.add_argument("--ent-coef", type=float, default=0.0, help="PPO entropy bonus")
    parser.add_argument("--horizon", type=int, default=1000, help="dream episodes are truncated after this")
    parser.add_argument("--eval-episodes", type=int, default=8, help="real Crafter episodes to evaluate")
    parser.add_argument("--eval-envs", type=int, default=4, help="real envs run side by side for evaluation")
    parser.add_argument(
        "--length", type=int, default=10_000, help="real episode length limit (short for tests)"
    )
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--threads", type=int, default=min(4, os.cpu_count() or 1), help="torch CPU threads")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--save", help="write the trained PPO policy's weights here (.safetensors, no pickle)")
    parser.add_argument("--verbose", type=int, default=0, help="SB3 verbosity (1 prints training tables)")
    args = parser.parse_args(argv)
    for name in (
        "steps",
        "num_envs",
        "n_steps",
        "horizon",
        "eval_episodes",
        "eval_envs",
        "length",
        "threads",
    ):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.batch_size < 2:
        parser.error(f"--batch-size must be >= 2 (PPO normalises advantages per minibatch), got {args.batch_size}")
    if args.ent_coef < 0:
        parser.error(f"--ent-coef must be >= 0, got {args.ent_coef}")
    return args


def train_in_dream(args: argparse.Namespace) -> PPO:
    """PPO with a CNN policy on `args.num_envs` dream envs for `args.steps` timesteps."""
    dream = gym.make_vec(
        "DeltaIris-Crafter-v0",
        num_envs=args.num_envs,
        ckpt=args.ckpt,
        device=args.device,
        horizon=args.horizon,
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    venv = VecMonitor(SB3VecEnv(dream))
    venv.seed(args.seed)
    batch_size = min(args.batch_size, args.n_steps * args.num_envs)
    model = PPO(
        "CnnPolicy",
        venv,
        n_steps=args.n_steps,
        batch_size=batch_size,
        ent_coef=args.ent_coef,
        seed=args.seed,
        device=args.device,
        verbose=args.verbose,
    )
    print(f"PPO: n_steps {model.n_steps} x {args.num_envs} envs per update, batch {model.batch_size}, "
          f"ent_coef {model.ent_coef:g}, dream episodes cut after {args.horizon} steps")
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    seconds = time.perf_counter() - start
    print(
        f"dream: {model.num_timesteps} PPO steps on {args.num_envs} dream envs in {seconds:.1f} s "
        f"({model.num_timesteps / seconds:.0f} steps/s, learning included)"
    )
    venv.close()
    return model


def evaluate_in_real(model: PPO, args: argparse.Namespace) -> CrafterSummary:
    """Run the policy (sampled actions) in real Crafter until `args.eval_episodes` episodes have finished."""
    num_envs = min(args.eval_envs, args.eval_episodes)
    env = make_real_vector_env("crafter", num_envs, seed=args.seed + 1, length=args.length)
    returns, lengths, achievements = [], [], []
    running_return, running_length = np.zeros(num_envs), np.zeros(num_envs, dtype=np.int64)
    try:
        obs, _ = env.reset()
        while len(returns) < args.eval_episodes:
            actions, _ = model.predict(obs, deterministic=False)
            obs, rewards, terminated, truncated, info = env.step(actions)
            running_return += rewards
            running_length += 1
            for i in np.flatnonzero(terminated | truncated):  # SAME_STEP: the final info is in final_info
                if len(returns) < args.eval_episodes:
                    vector = info["final_info"]["achievements_vector"][i]
                    achievements.append(dict(zip(ACHIEVEMENTS, map(int, vector), strict=True)))
                    returns.append(float(running_return[i]))
                    lengths.append(int(running_length[i]))
                running_return[i], running_length[i] = 0.0, 0
    finally:
        env.close()
    return summarize(returns, lengths, achievements)


def main(argv: list[str] | None = None) -> CrafterSummary:
    """Train in the dream, evaluate in the real env, print the summary."""
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    model = train_in_dream(args)
    if args.save:
        from safetensors.torch import save_file

        state = {k: v.detach().cpu().contiguous().clone() for k, v in model.policy.state_dict().items()}
        save_file(state, args.save)
        print(f"saved the PPO policy weights to {args.save}")
    summary = evaluate_in_real(model, args)
    print(f"real Crafter, {summary.n_episodes} episodes (length limit {args.length}):")
    print(summary.format())
    return summary


if __name__ == "__main__":
    main()
