"""How much a checkpoint's actor-critic uses its unlocked-achievement input (`ActorCriticConfig.unlocked_input`).

    .venv/bin/python benchmarks/unlocked_input_use.py CKPT --store STORE [--contexts 256]

On real start contexts of the store's train split (burn-in as configured), the policy's action distribution
with the episodes' true unlocked sets against the same frames with nothing unlocked: the mean total-variation
distance between the two and the mean probability of each action either way; plus the input weights' size.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.dream.starts import StoreStarts
from deltasim.envs.crafter import ACTION_NAMES
from deltasim.models.actor_critic import ActorCritic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--contexts", type=int, default=256)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    ckpt = load_checkpoint(args.ckpt)
    config = ckpt.config.actor_critic
    if not config.unlocked_input:
        raise SystemExit(f"{args.ckpt}: its actor-critic does not read the unlocked achievements")
    net = ActorCritic(config)
    ckpt.load_into("actor_critic", net)
    net.eval()
    sampler = SegmentSampler(EpisodeStore.open(args.store), "train", alpha=0.0, seed=args.seed)
    contexts = StoreStarts(sampler, config.burn_in).sample(args.contexts, np.random.default_rng(args.seed))
    frames, mask = contexts.float_frames("cpu"), contexts.mask  # (S, n+1, 3, 64, 64), (S, n+1)
    bits = contexts.unlocked_bits(config.unlocked_input, "cpu")  # (S, n+1, A)
    probs = {}
    with torch.no_grad():
        for name, b in (("true", bits), ("none", torch.zeros_like(bits))):
            state = net.burn_in(frames[:, :-1], mask[:, :-1], net.initial_state(len(contexts)), b[:, :-1])
            probs[name] = net(frames[:, -1], state, b[:, -1]).logits.softmax(-1)  # (S, num_actions)
    tv = 0.5 * (probs["true"] - probs["none"]).abs().sum(-1)  # (S,)
    result = {
        "ckpt": str(args.ckpt), "contexts": len(contexts),
        "share_with_any_unlock": float(bits[:, -1].any(-1).float().mean()),
        "total_variation_mean": float(tv.mean()), "total_variation_max": float(tv.max()),
        "input_weight_abs_mean": float(net.unlocked_proj.weight.detach().abs().mean()),
        "action_probability": {ACTION_NAMES[a]: {"true_unlocked": round(float(probs["true"][:, a].mean()), 4),
                                                 "nothing_unlocked": round(float(probs["none"][:, a].mean()), 4)}
                               for a in range(config.num_actions)},
    }
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
