"""The control for SB3 in the dream (session 24): SB3 PPO with the dream runs' own settings, trained on the real
game for as many steps as they imagine, scored the same way.

    .venv/bin/python benchmarks/session24/ppo_real.py --seed 0 [--steps 30000] [--threads 1]
        [--n-steps N --batch-size B --ent-coef C --out PATH]

`sb3_frozen_dream.py` trains PPO (`CnnPolicy`, the `cpu` preset's SB3 sizes: 8 envs, n_steps 32, batch 64, SB3's
other defaults) for 30 000 imagined steps in 50-step dream episodes and scores it on 96 real episodes at eval seed
1234. Here the same PPO learns from 30 000 real Crafter steps instead (8 train worlds from seed 100 + SEED,
whole episodes), and is scored by the same `agent_eval.score`. If this scores like the dream runs, the budget
limits SB3 PPO; if it scores clearly higher, the dream does. Writes
`benchmarks/results/ppo_real_session24_seed{SEED}.json` (`..._seed{SEED}_{STEPS}.json` for other `--steps`), or
`--out`. `--n-steps`, `--batch-size` and `--ent-coef` (defaults: the `cpu` preset's) give the control for other
dream settings (session 26: the session-25 recipe, 128 steps x 8 envs, batch 256, entropy 0.01).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

BENCH = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(BENCH))
from agent_eval import score  # noqa: E402

from deltasim.config import make_config  # noqa: E402
from deltasim.envs import make_real_vector_env  # noqa: E402
from deltasim.sb3 import SB3VecEnv  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--episodes", type=int, default=96)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--n-steps", type=int, default=None, help="PPO steps per env per update (preset's)")
    parser.add_argument("--batch-size", type=int, default=None, help="PPO minibatch (preset's)")
    parser.add_argument("--ent-coef", type=float, default=None, help="PPO entropy bonus (preset's)")
    parser.add_argument("--out", type=Path, default=None, help="result JSON (default: ppo_real_session24_...)")
    args = parser.parse_args()
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    torch.set_num_threads(args.threads)
    dyna = make_config("cpu").dyna
    n_steps = args.n_steps or dyna.sb3_n_steps
    batch_size = args.batch_size or dyna.sb3_batch_size
    ent_coef = args.ent_coef if args.ent_coef is not None else (dyna.sb3_entropy_coef or 0.0)
    env = VecMonitor(SB3VecEnv(make_real_vector_env("crafter", dyna.sb3_num_envs, seed=100 + args.seed)))
    model = PPO("CnnPolicy", env, n_steps=n_steps, batch_size=batch_size, ent_coef=ent_coef, seed=args.seed,
                device="cpu", verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    train_s = time.perf_counter() - start
    env.close()
    result = {"algo": "PPO", "seed": args.seed, "real_steps": int(model.num_timesteps), "train_s": train_s,
              "num_envs": dyna.sb3_num_envs, "n_steps": n_steps, "batch_size": batch_size, "ent_coef": ent_coef,
              **score(lambda obs: model.predict(obs, deterministic=False)[0], "crafter", args.episodes, envs=8,
                      seed=1234)}
    print(json.dumps(result), flush=True)
    steps = "" if args.steps == 30_000 else f"_{args.steps}"
    out = args.out or BENCH / "results" / f"ppo_real_session24_seed{args.seed}{steps}.json"
    out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
