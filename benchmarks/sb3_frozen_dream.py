"""Train an SB3 agent (PPO by default) in a checkpoint's frozen dream, then score it in real Crafter.

    .venv/bin/python benchmarks/sb3_frozen_dream.py --steps 100000 [--algo PPO] [--ckpt checkpoints/crafter-cpu.safetensors]
        [--store runs/store] [--curve-every 20000] --out benchmarks/results/sb3_frozen_dream.json

The SB3 counterpart of `agent_frozen_dream.py`, on the same protocol: the world model never changes, dream episodes
start from real contexts of `--store` (train split; `--starts-newest N`: only its newest N episodes) and are cut
after the preset's `dyna.sb3_dream_horizon` imagined steps, the agent is `deltasim.training.sb3_agent.SB3Agent`
(what `train_agent.py --agent sb3:PPO` trains, `CnnPolicy`, the preset's PPO sizes; `--unlocked-input`:
`MultiInputPolicy` on the frame and the achievements unlocked so far, as `--agent-unlocked-input`), and the trained policy
(sampled actions) is scored by `agent_eval.score` on `--episodes` real episodes of the same fixed test worlds (eval
seed 1234) as the native agent. `--curve-every N` also scores it on `--curve-episodes` real episodes (eval seed
4321) every N imagined steps; `--curve-png` plots that curve.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from agent_eval import score
from line_plot import real_score_curve

import deltasim
from deltasim.checkpoint import load_checkpoint
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.dream.registration import load_components
from deltasim.dream.starts import StoreStarts
from deltasim.training.sb3_agent import SB3Agent, imagined_unlock_rates

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", default="PPO", help="stable_baselines3 algorithm name")
    parser.add_argument("--steps", type=int, default=100_000, help="imagined timesteps (all dream envs)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=96)
    parser.add_argument("--ckpt", type=Path, default=ROOT / "checkpoints" / "crafter-cpu.safetensors")
    parser.add_argument("--store", type=Path, default=ROOT / "runs" / "store")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--curve-every", type=int, default=0, help="imagined steps between real-score points")
    parser.add_argument("--curve-episodes", type=int, default=16)
    parser.add_argument("--curve-png", type=Path, default=None)
    parser.add_argument("--starts-newest", type=int, default=0,
                        help="dream episodes start only in the newest N episodes of --store (0: all)")
    parser.add_argument("--gain-floor", type=float, default=None,
                        help="override the checkpoint's world_model.imagined_gain_floor")
    parser.add_argument("--ent-coef", type=float, default=None,
                        help="the algorithm's entropy bonus (DynaConfig.sb3_entropy_coef; default: SB3's, 0 for PPO)")
    parser.add_argument("--dream-horizon", type=int, default=None,
                        help="imagined steps before a dream episode is cut and restarted from a real start "
                             "(DynaConfig.sb3_dream_horizon; default: the checkpoint's preset)")
    parser.add_argument("--n-steps", type=int, default=None,
                        help="on-policy algorithms: steps per env between updates (DynaConfig.sb3_n_steps; default: preset)")
    parser.add_argument("--batch-size", type=int, default=None,
                        help="SB3 minibatch size (DynaConfig.sb3_batch_size; default: preset)")
    parser.add_argument("--unlocked-input", action="store_true",
                        help="the policy also observes the unlocked achievements (DynaConfig.sb3_unlocked_input: "
                             "MultiInputPolicy; needs a world model with achievement memory)")
    args = parser.parse_args()
    if args.steps < 1 or args.episodes < 1 or args.curve_every < 0 or args.starts_newest < 0:
        parser.error("--steps and --episodes must be >= 1, --curve-every and --starts-newest >= 0")
    for name in ("dream_horizon", "n_steps", "batch_size"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1")
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    ckpt = load_checkpoint(args.ckpt)
    components = load_components(ckpt, "cpu")
    if args.gain_floor is not None:
        components.world_model.set_gain_floor(args.gain_floor)
    config = ckpt.config
    config.dyna.sb3_unlocked_input = args.unlocked_input
    config.dyna.sb3_entropy_coef = args.ent_coef
    for name in ("dream_horizon", "n_steps", "batch_size"):
        if getattr(args, name) is not None:
            setattr(config.dyna, f"sb3_{name}", getattr(args, name))
    sampler = SegmentSampler(EpisodeStore.open(args.store), "train", alpha=config.sampler.alpha, seed=args.seed)
    starts = StoreStarts(sampler, config.actor_critic.dream_burn_in, newest=args.starts_newest)
    agent = SB3Agent(args.algo, config, components.tokenizer, components.world_model, starts, "cpu", seed=args.seed)
    chunk = args.curve_every or args.steps
    curve, train_s, imagined, entropy, paid = [], 0.0, None, None, {}

    def point() -> None:
        with torch.random.fork_rng():  # the policy's sampling in the real game leaves training's random draws alone
            real = score(agent.policy(8), "crafter", args.curve_episodes, envs=8, seed=4321)
        curve.append({"imagined_steps": agent.steps, "crafter_score": real["crafter_score"],
                      "mean_return": real["mean_return"], "imagined_return": imagined, "train_s": round(train_s, 1),
                      "policy_entropy": entropy, "imagined_unlocks_per_1k": paid})
        print(json.dumps(curve[-1]), flush=True)

    if args.curve_every:
        point()
    while agent.steps < args.steps:
        agent.steps_per_epoch = min(chunk, args.steps - agent.steps)
        start = time.perf_counter()
        metrics = agent.train_in_dream(update_counts=False)
        imagined, entropy = metrics.get("imagined_return"), metrics.get("policy_entropy")
        paid = {k.split("/", 1)[1]: round(v, 3) for k, v in metrics.items() if k.startswith("imagined_unlocks_per_1k/")}
        train_s += time.perf_counter() - start
        if args.curve_every:
            point()
    result = {
        "algo": args.algo, "seed": args.seed, "imagined_steps": agent.steps, "train_s": train_s,
        "ckpt": str(args.ckpt), "store": str(args.store), "starts_newest": args.starts_newest,
        "gain_floor": components.world_model.config.imagined_gain_floor, "dream_horizon": config.dyna.sb3_dream_horizon,
        "num_envs": config.dyna.sb3_num_envs,
        "n_steps": config.dyna.sb3_n_steps, "batch_size": config.dyna.sb3_batch_size, "unlocked_input": args.unlocked_input, "ent_coef": float(agent.model.ent_coef), "curve": curve,
        "imagined_unlocks_per_1k": {k.split("/", 1)[1]: v for k, v in imagined_unlock_rates(
            agent.dream.dream.paid_unlocks, agent.dream.dream.imagined_steps).items()},
        **score(agent.policy(8), "crafter", args.episodes, envs=8, seed=1234),
        "deltasim": deltasim.__file__,
    }
    print(json.dumps(result), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    if curve and args.curve_png is not None:
        real_score_curve(args.curve_png, curve, "imagined_steps", args.curve_episodes, f"SB3 {args.algo} in the frozen dream of {args.ckpt.name}", "imagined steps")

if __name__ == "__main__":
    main()
