"""The `cpu` preset's Dyna loop on real Crafter for a fixed budget of real frames, beside the random baseline
and beside SB3 PPO trained on the *real* env for the same number of real frames (sample efficiency is what a
world model is for).

    .venv/bin/python benchmarks/agent_crafter.py [--epochs 5] [--run-dir runs/agent-cpu] [--ship]

The PPO baseline runs in a second process at the same time (one torch thread each: this machine has 2
cores). Writes benchmarks/results/agent_crafter.json and .md; `--ship` copies the run's checkpoint to
checkpoints/crafter-cpu.safetensors (the default of `gym.make("DeltaIris-Crafter-v0")`).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import torch

from deltasim.config import make_config
from deltasim.training.dyna import train_agent
from deltasim.training.run_config import TrainAgentConfig

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"

PPO_BASELINE = """
import json, sys, time
import torch
torch.set_num_threads(1)
from stable_baselines3 import PPO
from deltasim.envs import make_real_vector_env
from deltasim.eval.real_eval import evaluate_policy
from deltasim.sb3 import SB3VecEnv
frames, episodes, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
start = time.perf_counter()
env = SB3VecEnv(make_real_vector_env("crafter", 4, seed=100))
model = PPO("CnnPolicy", env, n_steps=128, batch_size=128, n_epochs=4, seed=0, device="cpu", verbose=0)
model.learn(total_timesteps=frames)
train_s = time.perf_counter() - start
policy = lambda obs: model.predict(obs, deterministic=False)[0]
result = evaluate_policy(policy, "crafter", num_envs=4, num_episodes=episodes, seed=1000)
json.dump({"frames": int(model.num_timesteps), "train_s": train_s, "eval": result.to_dict()}, open(out, "w"))
"""


def cpu_budget_config(epochs: int):
    """The cpu preset, with the first-epoch world-model budget cut to fit the hour, and dead-code revival
    allowed during the first updates (short runs otherwise collapse onto a handful of codes)."""
    config = make_config("cpu")
    config.tokenizer_optim.steps_first_epoch = 400
    config.world_model_optim.steps_first_epoch = 400
    config.tokenizer.revival_window = 400
    config.dyna.epochs = epochs
    config.dyna.eval_every = epochs
    config.dyna.eval_episodes = 16
    return config


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--epochs", type=int, default=5)
    parser.add_argument("--run-dir", type=Path, default=REPO / "runs" / "agent-cpu")
    parser.add_argument("--eval-episodes", type=int, default=16)
    parser.add_argument("--ship", action="store_true", help="copy the checkpoint to checkpoints/")
    args = parser.parse_args()
    config = cpu_budget_config(args.epochs)
    config.dyna.eval_episodes = args.eval_episodes
    frames = config.dyna.collect_steps_first_epoch + (args.epochs - 1) * config.dyna.collect_steps_per_epoch
    ppo_out = args.run_dir.with_name(args.run_dir.name + "-ppo.json")
    ppo = subprocess.Popen([sys.executable, "-c", PPO_BASELINE, str(frames), str(args.eval_episodes), str(ppo_out)])
    torch.set_num_threads(1)
    start = time.perf_counter()
    options = TrainAgentConfig(run_dir=args.run_dir, device="cpu", threads=1, progress=False,
                               resume=args.run_dir if (args.run_dir / "config.json").exists() else None)
    run_dir = train_agent(options, config)
    wall_s = time.perf_counter() - start
    ppo.wait()
    evals = sorted((run_dir / "eval").glob("epoch_*.json"))
    final = json.loads(evals[-1].read_text())
    baseline = json.loads((REPO / "benchmarks" / "baselines" / "crafter_random_1000.json").read_text())["summary"]
    result = {
        "budget_real_frames": frames,
        "epochs": args.epochs,
        "deltasim_cpu": {"wall_s": wall_s, "frames_per_s": frames / wall_s, "eval": final},
        "sb3_ppo_real_env": json.loads(ppo_out.read_text()),
        "random_baseline": {k: baseline[k] for k in ("n_episodes", "mean_return", "std_return", "mean_length",
                                                     "crafter_score_percent")},
        "machine": "2 AVX2 cores (AMD EPYC), 1 torch thread per process, no GPU",
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "agent_crafter.json").write_text(json.dumps(result, indent=1, default=str))
    (RESULTS / "agent_crafter.md").write_text(markdown(result))
    print(markdown(result))
    if args.ship:
        target = REPO / "checkpoints" / "crafter-cpu.safetensors"
        shutil.copy(run_dir / "latest.safetensors", target)
        print(f"shipped {target} ({target.stat().st_size / 2**20:.1f} MiB)")


def _summary(ev: dict) -> dict:
    return ev.get("summary", ev)


def markdown(result: dict) -> str:
    """The table for benchmarks/README.md."""
    ours = _summary(result["deltasim_cpu"]["eval"])
    ppo = _summary(result["sb3_ppo_real_env"]["eval"])
    rnd = result["random_baseline"]
    rows = [
        ("deltasim `cpu` preset (native actor-critic in the dream)", ours["mean_return"], ours["std_return"],
         ours["crafter_score_percent"], ours["n_episodes"]),
        ("SB3 PPO on the real env, same real frames", ppo["mean_return"], ppo["std_return"],
         ppo["crafter_score_percent"], ppo["n_episodes"]),
        ("random policy (committed baseline)", rnd["mean_return"], rnd["std_return"], rnd["crafter_score_percent"],
         rnd["n_episodes"]),
    ]
    lines = [f"Budget: {result['budget_real_frames']} real frames; deltasim wall time "
             f"{result['deltasim_cpu']['wall_s'] / 60:.1f} min "
             f"({result['deltasim_cpu']['frames_per_s']:.2f} real frames/s including all training); "
             f"PPO {result['sb3_ppo_real_env']['train_s'] / 60:.1f} min.", "",
             "| agent | return | std | Crafter score % | episodes |", "|---|---|---|---|---|"]
    lines += [f"| {name} | {r:.2f} | {s:.2f} | {c:.2f} | {n} |" for name, r, s, c, n in rows]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
