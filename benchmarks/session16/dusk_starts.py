"""Session 16, issue 13: can the native agent learn to live through the night if the dream shows it nights?
Every real episode of the shipped agent ends in death at Crafter's first dusk, and the dream kills at dusk about as
the game does (`option_pay.py`), but imagination starts anywhere in the store, where dusk is rare. Here half of
each update's starts are real dusk contexts (the shipped agent's own play in training worlds, seeds 90 000+, copied
at episode steps `--snapshots`), half come from the store as before; the shipped agent trains `--updates` updates
in the frozen shipped dream and is then scored on 96 real episodes (eval seed 1234), with their mean length.

    .venv/bin/python benchmarks/session16/dusk_starts.py [--updates 60] [--dusk-share 0.5] --out OUT.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from agent_eval import score  # noqa: E402

from deltasim.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from deltasim.data.sampler import SegmentSampler  # noqa: E402
from deltasim.data.store import EpisodeStore  # noqa: E402
from deltasim.dream.registration import load_components  # noqa: E402
from deltasim.dream.starts import StartBank, StartContexts, StoreStarts  # noqa: E402
from deltasim.eval.live_states import play_to_snapshots, snapshot_contexts  # noqa: E402
from deltasim.models.actor_critic import ActorCritic  # noqa: E402
from deltasim.training.actor_critic_trainer import ActorCriticTrainer  # noqa: E402
from deltasim.training.agents import ActorCriticPolicy  # noqa: E402
from deltasim.training.warm_start import load_actor_critic  # noqa: E402


class MixedStarts:
    """A share of every batch of starts from `dusk`, the rest from `store`."""

    def __init__(self, dusk: StartBank, store: StoreStarts, share: float) -> None:
        self.dusk, self.store, self.share = dusk, store, share

    @property
    def burn_in(self) -> int:
        return self.store.burn_in

    def sample(self, num: int, rng: np.random.Generator) -> StartContexts:
        k = int(round(self.share * num))
        parts = [self.dusk.sample(k, rng), self.store.sample(num - k, rng)]
        parts = [p for p in parts if len(p)]
        return StartContexts(*(torch.cat([getattr(p, f) for p in parts]) for f in
                               ("frames", "actions", "mask", "unlocked")))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ckpt", type=Path, default=Path("checkpoints/crafter-cpu.safetensors"))
    parser.add_argument("--store", type=Path, default=Path("runs/s14/mix"))
    parser.add_argument("--updates", type=int, default=60)
    parser.add_argument("--dusk-share", type=float, default=0.5)
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--snapshots", type=int, nargs="+", default=[140, 155, 170, 185])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--save", type=Path, default=None, help="also write the checkpoint with this agent here")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    snaps = [s for s in play_to_snapshots(ckpt, args.envs, args.snapshots, 5, 90_000)
             if s.step >= min(args.snapshots)]  # not the episodes restarted after an early death
    bank = StartBank(snapshot_contexts(snaps))
    steps = [s.step for s in snaps]
    print(f"{len(snaps)} dusk contexts, episode steps {min(steps)}-{max(steps)}", flush=True)
    components = load_components(ckpt, "cpu")
    config = ckpt.config.actor_critic
    sampler = SegmentSampler(EpisodeStore.open(args.store), "train", alpha=ckpt.config.sampler.alpha, seed=args.seed)
    starts = MixedStarts(bank, StoreStarts(sampler, config.burn_in), args.dusk_share)
    torch.manual_seed(args.seed)
    net = ActorCritic(config)
    load_actor_critic(ckpt, net)
    trainer = ActorCriticTrainer(net, components.tokenizer, components.world_model, starts, config, "cpu",
                                 seed=args.seed)
    start, imagined, ends = time.perf_counter(), [], []
    for _ in range(args.updates):
        metrics = trainer.train_step().metrics
        imagined.append(round(metrics["imagined_return"], 4))
        ends.append(round(metrics.get("imagined_end_fraction", float("nan")), 4))
    train_s = time.perf_counter() - start
    if args.save is not None:
        modules = {"tokenizer": components.tokenizer, "world_model": components.world_model,
                   "actor_critic": trainer.online}
        extra = {k: v for k, v in ckpt.tensors.items() if k.startswith("start_bank.")}
        save_checkpoint(args.save, ckpt.config, modules, extra_tensors=extra, provenance={
            **ckpt.provenance, "actor_critic": {"updates": args.updates, "seed": args.seed, "dusk_share":
                                                args.dusk_share, "frozen_world_model": str(args.ckpt),
                                                "command": "benchmarks/session16/dusk_starts.py"}})
    policy = ActorCriticPolicy(trainer.online.eval(), temperature=1.0, seed=1234)
    real = score(policy, "crafter", 96, envs=8, seed=1234)  # with the mean episode length (how long it lives)
    result = {"updates": args.updates, "dusk_share": args.dusk_share, "dusk_contexts": len(snaps),
              "train_s": round(train_s, 1), "imagined_return_per_update": imagined,
              "imagined_end_fraction_per_update": ends, **real}
    print(json.dumps({k: v for k, v in result.items() if not k.endswith("per_update")}), flush=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
