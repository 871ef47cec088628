"""Train the native actor-critic from scratch in a checkpoint's frozen world model, then score it in real Crafter.

    .venv/bin/python benchmarks/agent_frozen_dream.py --seed 0 [--updates 150] [--ckpt checkpoints/crafter-cpu.safetensors]
        [--store runs/agent-cpu/store] [--out /tmp/agent_frozen_dream_0.json]

Isolates the dream as a training ground: the world model never changes, starts come from `--store` (the run's
real episodes, burn-in as configured), the actor-critic takes `--updates` `ActorCriticTrainer.train_step`s
and is then scored on 96 real episodes (temperature 1, eval seed 1234; `agent_eval.score`). Its API is the same since session 1,
so running it with `PYTHONPATH` on a worktree of an older commit compares dream code versions on equal terms
(session 3: `benchmarks/results/agent_frozen_dream.json`). `--save CKPT` writes the checkpoint with this
actor-critic beside the frozen tokenizer, world model and start bank (how sessions 4 and 5 shipped their agent);
`--init-from CKPT` starts from that checkpoint's actor-critic; `--curve-every N` scores the agent on
`--curve-episodes` real episodes every N updates (a learning curve, `--curve-png`); `--lr`, `--batch`,
`--horizon`, `--world-model-burn-in`, `--entropy-weight`, `--unlocked-input`, `--starts-newest N` (starts only in the store's newest N episodes)
and `--late-fraction F --late-from S` (that share of starts at episode steps >= S) override the actor-critic's
settings; `--eval-seeds` scores the final agent on several 96-episode world sets; `--reset-actor-head` zeroes the
warm-started agent's policy layer (a uniform policy on its learnt features and critic: the reset against the
primacy bias of Nikishin et al. 2022, so that actions it stopped trying, such as `sleep`, are tried again).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from agent_eval import score
from line_plot import real_score_curve
from tqdm import tqdm

import deltasim
from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.dream.registration import load_components
from deltasim.dream.starts import StoreStarts
from deltasim.models.actor_critic import ActorCritic
from deltasim.training.actor_critic_trainer import ActorCriticTrainer
from deltasim.training.agents import ActorCriticPolicy
from deltasim.training.warm_start import load_actor_critic

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--updates", type=int, default=150)
    parser.add_argument("--episodes", type=int, default=96)
    parser.add_argument("--ckpt", type=Path, default=ROOT / "checkpoints" / "crafter-cpu.safetensors")
    parser.add_argument("--store", type=Path, default=ROOT / "runs" / "agent-cpu" / "store")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--save", type=Path, default=None,
                        help="also write the checkpoint with this actor-critic beside its world model here")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--init-from", type=Path, default=None,
                        help="warm start: the actor-critic of this checkpoint instead of a fresh one")
    parser.add_argument("--curve-every", type=int, default=0,
                        help="score the agent every N updates on --curve-episodes real episodes (0: only at the end)")
    parser.add_argument("--curve-episodes", type=int, default=16)
    parser.add_argument("--lr", type=float, default=None, help="actor-critic learning rate (default: the preset's)")
    parser.add_argument("--batch", type=int, default=None,
                        help="imagined rollouts per update (default: the checkpoint's actor_critic.batch_size)")
    parser.add_argument("--horizon", type=int, default=None,
                        help="imagined steps per rollout (default: the checkpoint's actor_critic.horizon)")
    parser.add_argument("--world-model-burn-in", type=int, default=None,
                        help="real transitions priming the world model per start (default: the LSTMs' burn_in)")
    parser.add_argument("--entropy-weight", type=float, default=None,
                        help="weight of the entropy bonus (default: the checkpoint's actor_critic.entropy_weight)")
    parser.add_argument("--unlocked-input", action="store_true",
                        help="the policy also reads the episode's unlocked achievements (ActorCriticConfig."
                             "unlocked_input = the world model's achievement memory; a warm start gains it at zero)")
    parser.add_argument("--starts-newest", type=int, default=0,
                        help="imagination starts only in the newest N episodes of --store (0: all)")
    parser.add_argument("--late-fraction", type=float, default=None,
                        help="share of starts at episode steps >= --late-from (default: the checkpoint's "
                             "actor_critic.late_start_fraction)")
    parser.add_argument("--late-from", type=int, default=None,
                        help="first episode step of a late start (default: actor_critic.late_start_step)")
    parser.add_argument("--eval-seeds", type=int, nargs="+", default=[1234],
                        help="score the final agent on each of these world sets (the first is the headline)")
    parser.add_argument("--reset-actor-head", action="store_true",
                        help="with --init-from: zero the policy layer (uniform policy, features and critic kept)")
    parser.add_argument("--curve-png", type=Path, default=None, help="learning-curve PNG (with --curve-every)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    components = load_components(ckpt, "cpu")
    config = ckpt.config.actor_critic
    if args.lr is not None:
        config.lr = args.lr
    if args.batch is not None:
        config.batch_size = args.batch
    if args.horizon is not None:
        config.horizon = args.horizon
    if args.entropy_weight is not None:
        config.entropy_weight = args.entropy_weight
    if args.world_model_burn_in is not None:
        config.world_model_burn_in = args.world_model_burn_in
    if args.late_fraction is not None:
        config.late_start_fraction = args.late_fraction
    if args.late_from is not None:
        config.late_start_step = args.late_from
    if args.unlocked_input:
        config.unlocked_input = components.world_model.num_achievements
    sampler = SegmentSampler(EpisodeStore.open(args.store), "train", alpha=ckpt.config.sampler.alpha, seed=args.seed)
    torch.manual_seed(args.seed)
    net = ActorCritic(config)
    if args.init_from is not None:
        load_actor_critic(load_checkpoint(args.init_from), net)
    if args.reset_actor_head:
        torch.nn.init.zeros_(net.actor.weight)
        torch.nn.init.zeros_(net.actor.bias)
    trainer = ActorCriticTrainer(net, components.tokenizer, components.world_model,
                                 StoreStarts(sampler, config.dream_burn_in, newest=args.starts_newest,
                                            late_fraction=config.late_start_fraction,
                                            late_from=config.late_start_step), config, "cpu",
                                 seed=args.seed)
    curve, imagined, entropies, train_s = [], [], [], 0.0

    def point(updates: int) -> None:  # real score of the current policy (eval seed 4321: not the final one's)
        policy = ActorCriticPolicy(trainer.online.eval(), temperature=1.0, seed=4321)
        real = score(policy, "crafter", args.curve_episodes, envs=8, seed=4321)
        recent = imagined[-args.curve_every:] if imagined else [float("nan")]
        curve.append({"updates": updates, "crafter_score": real["crafter_score"], "mean_return": real["mean_return"],
                      "imagined_return": sum(recent) / len(recent), "train_s": round(train_s, 1)})
        trainer.online.train()
        print(json.dumps(curve[-1]), flush=True)

    if args.curve_every:
        point(0)
    for step in tqdm(range(1, args.updates + 1), desc="actor-critic", mininterval=10):
        start = time.perf_counter()
        metrics = trainer.train_step().metrics
        imagined.append(metrics["imagined_return"])
        entropies.append(metrics["entropy"])
        train_s += time.perf_counter() - start
        if args.curve_every and step % args.curve_every == 0:
            point(step)
    if args.save is not None:
        modules = {"tokenizer": components.tokenizer, "world_model": components.world_model,
                   "actor_critic": trainer.online}
        bank = {k: v for k, v in ckpt.tensors.items() if k.startswith("start_bank.")}
        provenance = {**ckpt.provenance, "actor_critic": {"updates": args.updates, "seed": args.seed,
                                                          "init_from": None if args.init_from is None
                                                          else str(args.init_from),
                                                          "train_s": round(train_s, 1), "store": str(args.store),
                                                          "frozen_world_model": str(args.ckpt)}}
        save_checkpoint(args.save, ckpt.config, modules, extra_tensors=bank, provenance=provenance)
    finals = []
    for eval_seed in args.eval_seeds:
        policy = ActorCriticPolicy(trainer.online.eval(), temperature=1.0, seed=eval_seed)
        finals.append({"eval_seed": eval_seed, **score(policy, "crafter", args.episodes, envs=8, seed=eval_seed)})
    result = {
        "seed": args.seed,
        "updates": args.updates,
        "train_s": train_s,
        "init_from": None if args.init_from is None else str(args.init_from),
        "lr": config.lr,
        "batch": config.batch_size,
        "horizon": config.horizon,
        "starts_newest": args.starts_newest,
        "reset_actor_head": args.reset_actor_head,
        "late_start_fraction": config.late_start_fraction,
        "late_start_step": config.late_start_step,
        "entropy_weight": config.entropy_weight,
        "unlocked_input": config.unlocked_input,
        "unlocked_lr_scale": config.unlocked_lr_scale,
        "imagined_return_per_update": [round(v, 4) for v in imagined],
        "policy_entropy_per_update": [round(v, 4) for v in entropies],
        "curve": curve,
        **finals[0],
        "other_eval_seeds": finals[1:],
        "deltasim": deltasim.__file__,
    }
    print(json.dumps(result), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    if curve and args.curve_png is not None:
        real_score_curve(args.curve_png, curve, "updates", args.curve_episodes, f"actor-critic in the frozen dream of {args.ckpt.name}", "actor-critic updates")

if __name__ == "__main__":
    main()
