"""One comparison, one protocol: a Dyna run's native agent, SB3 PPO trained in its dream, SB3 PPO trained on the
real env for the same real frames, and the uniform random policy, each scored in real Crafter.

    .venv/bin/python benchmarks/agent_crafter.py --run-dir runs/s8/dyna [--episodes 96] [--sb3-dream-steps 30000]
        [--out benchmarks/results/agent_crafter]

`--run-dir` is a finished `train_agent.py` run (native agent). Without one there, a run is trained first with
the `cpu` preset for `--epochs` epochs (from scratch). Then, each part written to `<run-dir>/agent_crafter/`
as it finishes (so a killed comparison resumes where it stopped):

- `native`: the run's `latest.safetensors` actor-critic;
- `sb3_dream`: SB3 PPO trained from scratch for `--sb3-dream-steps` imagined steps in the run's final, frozen
  dream (`sb3_frozen_dream.py`, starts from the run's store);
- `ppo_real`: SB3 PPO (`CnnPolicy`) trained on real Crafter train worlds for as many real steps as the run's
  checkpoint was trained on (its seeded episodes included), scored every fifth of the way for the curve;
- `random`: uniform random actions;

all by `agent_eval.score` on `--episodes` episodes of the same fixed test worlds (seed 1234): Crafter score with
a 95% episode-bootstrap interval, return, per-achievement success rates. Writes `<out>.json`, `<out>.md` and
`<out>.png` (real score against real frames: the run's own evaluations and PPO's curve).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import torch
from agent_eval import score
from line_plot import line_plot

from deltasim.checkpoint import load_checkpoint
from deltasim.config import make_config
from deltasim.data.policies import RandomPolicy
from deltasim.data.store import EpisodeStore
from deltasim.training.agents import native_agent_from_checkpoint
from deltasim.training.dyna import train_agent
from deltasim.training.run_config import TrainAgentConfig
from deltasim.training.warm_start import seeded_frames

REPO = Path(__file__).resolve().parents[1]
BENCH = Path(__file__).resolve().parent
EVAL_SEED, CURVE_SEED, CURVE_EPISODES = 1234, 4321, 16


def ppo_real(frames: int, episodes: int, curve_points: int, threads: int, seed: int = 0) -> dict:
    """SB3 PPO on 4 real Crafter train envs for `frames` steps, scored every `frames / curve_points` steps on
    `CURVE_EPISODES` test episodes and at the end by `score` on `episodes`."""
    from stable_baselines3 import PPO

    from deltasim.envs import make_real_vector_env
    from deltasim.sb3 import SB3VecEnv

    torch.set_num_threads(threads)
    env = SB3VecEnv(make_real_vector_env("crafter", 4, seed=100 + seed))
    model = PPO("CnnPolicy", env, n_steps=128, batch_size=128, n_epochs=4, seed=seed, device="cpu", verbose=0)

    def policy(obs):
        return model.predict(obs, deterministic=False)[0]

    curve, train_s = [], 0.0
    for i in range(1, curve_points + 1):
        start = time.perf_counter()
        model.learn(total_timesteps=frames * i // curve_points - model.num_timesteps, reset_num_timesteps=False)
        train_s += time.perf_counter() - start
        point = score(policy, "crafter", CURVE_EPISODES, envs=8, seed=CURVE_SEED)
        curve.append({"real_frames": int(model.num_timesteps), "crafter_score": point["crafter_score"],
                      "mean_return": point["mean_return"], "train_s": round(train_s, 1)})
        print(json.dumps(curve[-1]), flush=True)
    env.close()
    return {"real_frames": int(model.num_timesteps), "train_s": train_s, "curve": curve,
            **score(policy, "crafter", episodes, envs=8, seed=EVAL_SEED)}


def train_from_scratch(run_dir: Path, epochs: int, threads: int) -> None:
    """The `cpu` preset's Dyna loop for `epochs` epochs (resumed if `run_dir` holds a partial run)."""
    config = make_config("cpu")
    config.dyna.epochs = epochs
    config.dyna.eval_episodes = 16
    resume = run_dir if (run_dir / "config.json").exists() else None
    train_agent(TrainAgentConfig(run_dir=run_dir, device="cpu", threads=threads, progress=False, resume=resume),
                None if resume else config)


def part(parts: Path, name: str, make) -> dict:
    """`parts/<name>.json`, computed by `make()` unless it is there already."""
    path = parts / f"{name}.json"
    if not path.is_file():
        print(f"--- {name}", flush=True)
        path.write_text(json.dumps(make(), indent=1))
    return json.loads(path.read_text())


def run_curve(run_dir: Path) -> list[dict]:
    """The run's own real evaluations: (train frames, score, episodes) per evaluated epoch."""
    rows = [json.loads(p.read_text()) for p in sorted((run_dir / "eval").glob("epoch_*.json"))]
    return [{"real_frames": r["frames"], "crafter_score": r["crafter_score_percent"], "episodes": r["n_episodes"],
             "epoch": r["epoch"]} for r in rows]


AGENTS = {
    "native": "native actor-critic, trained only in the dream (Dyna run)",
    "sb3_dream": "SB3 PPO trained in the run's final dream",
    "ppo_real": "SB3 PPO trained on the real env, same real frames",
    "random": "uniform random policy",
}


def markdown(result: dict) -> str:
    """The comparison table for benchmarks/README.md."""
    lines = [f"Run `{result['run_dir']}`: {result['real_frames']} real frames behind its checkpoint "
             f"({result['seeded_frames']} of them seeded from another store); SB3 PPO on the real env: "
             f"{result['ppo_real']['real_frames']} real frames; "
             f"{result['episodes']} real test episodes each (seed {EVAL_SEED}).", "",
             "| agent | Crafter score % [95% CI] | return | top success rates % |", "|---|---|---|---|"]
    for key, label in AGENTS.items():
        r = result[key]
        lo, hi = r["crafter_score_ci95"]
        top = sorted(r["success_rates_percent"].items(), key=lambda kv: -kv[1])[:4]
        rates = ", ".join(f"{k} {v:.0f}" for k, v in top if v > 0)
        lines.append(f"| {label} | {r['crafter_score']:.2f} [{lo:.2f}, {hi:.2f}] | {r['mean_return']:.2f} | {rates} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run-dir", type=Path, required=True)
    parser.add_argument("--epochs", type=int, default=12, help="only for a run trained here, from scratch")
    parser.add_argument("--episodes", type=int, default=96)
    parser.add_argument("--sb3-dream-steps", type=int, default=30_000)
    parser.add_argument("--ppo-curve-points", type=int, default=5)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=BENCH / "results" / "agent_crafter")
    args = parser.parse_args()
    if args.episodes < 1 or args.sb3_dream_steps < 1 or args.ppo_curve_points < 1:
        parser.error("--episodes, --sb3-dream-steps and --ppo-curve-points must be >= 1")
    run_dir = args.run_dir
    if not (run_dir / "latest.safetensors").is_file() or not (run_dir / "summary.md").is_file():
        train_from_scratch(run_dir, args.epochs, args.threads)
    torch.set_num_threads(args.threads)
    ckpt_path = run_dir / "latest.safetensors"
    store = EpisodeStore.open(run_dir / "store")  # a run stopped mid-epoch holds more than its checkpoint saw
    frames = load_checkpoint(ckpt_path).provenance.get("train_frames", store.num_frames("train"))
    seeded = seeded_frames(store)
    parts = run_dir / "agent_crafter"
    parts.mkdir(exist_ok=True)

    def native() -> dict:
        policy = native_agent_from_checkpoint(load_checkpoint(ckpt_path), seed=EVAL_SEED).policy
        return score(policy, "crafter", args.episodes, envs=8, seed=EVAL_SEED)

    def sb3_dream() -> dict:
        out = parts / "sb3_dream_run.json"
        subprocess.run([sys.executable, str(BENCH / "sb3_frozen_dream.py"), "--ckpt", str(ckpt_path),
                        "--store", str(run_dir / "store"), "--steps", str(args.sb3_dream_steps),
                        "--episodes", str(args.episodes), "--threads", str(args.threads), "--out", str(out)],
                       check=True)
        return json.loads(out.read_text())

    result = {
        "run_dir": str(run_dir), "real_frames": frames, "seeded_frames": seeded, "episodes": args.episodes,
        "native": part(parts, "native", native),
        "sb3_dream": part(parts, "sb3_dream", sb3_dream),
        "ppo_real": part(parts, "ppo_real", lambda: ppo_real(frames, args.episodes, args.ppo_curve_points,
                                                             args.threads)),
        "random": part(parts, "random", lambda: score(RandomPolicy(17, seed=EVAL_SEED), "crafter", args.episodes,
                                                      envs=8, seed=EVAL_SEED)),
        "native_curve": run_curve(run_dir),
        "machine": "2 AVX2 cores (AMD EPYC), no GPU",
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(result, indent=1))
    args.out.with_suffix(".md").write_text(markdown(result))
    curve = result["native_curve"]
    series = {
        "native, the run's evaluations": ([c["real_frames"] for c in curve], [c["crafter_score"] for c in curve]),
        "SB3 PPO on the real env": ([c["real_frames"] for c in result["ppo_real"]["curve"]],
                                    [c["crafter_score"] for c in result["ppo_real"]["curve"]]),
    }
    hlines = {f"random {result['random']['crafter_score']:.2f}%": result["random"]["crafter_score"],
              f"SB3 PPO in the dream {result['sb3_dream']['crafter_score']:.2f}%": result["sb3_dream"]["crafter_score"]}
    line_plot(args.out.with_suffix(".png"), series, title="Real Crafter score against real frames",
              xlabel="real frames", ylabel="Crafter score %", hlines=hlines)
    print(markdown(result))


if __name__ == "__main__":
    main()
