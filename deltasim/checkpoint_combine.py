"""One checkpoint from the parts of others: a base's world model with another tokenizer or another agent.

Two uses recur: an agent trained elsewhere put beside a world model (to evaluate it in that dream, or to ship the
pair), and a decoder fine-tuned with `TokenizerConfig.frozen_encoder` swapped into the checkpoint whose world
model was trained on its tokens. A world model is only valid on the tokens it was trained on, so a replacement
tokenizer must tokenize exactly as the base's does: its encoder side (encoder, action plane, codebook and the
quantizer's projections) must equal the base's tensor for tensor.
"""

from __future__ import annotations

from pathlib import Path

import torch

from deltasim.checkpoint import Checkpoint, CheckpointError, load_checkpoint, save_checkpoint
from deltasim.models.actor_critic import ActorCritic
from deltasim.models.build import build_components

ENCODER_SIDE = ("tokenizer.encoder.", "tokenizer.encoder_action_plane.", "tokenizer.quantizer.codebook",
                "tokenizer.quantizer.pre_quant_proj.", "tokenizer.quantizer.standardize.")
"""Tensor-name prefixes that decide which tokens a tokenizer gives a transition."""


def check_same_tokens(base: Checkpoint, other: Checkpoint) -> None:
    """CheckpointError unless `other`'s tokenizer encodes as `base`'s does (equal encoder-side tensors)."""
    for name, tensor in base.tensors.items():
        if not name.startswith(ENCODER_SIDE):
            continue
        if name not in other.tensors or not torch.equal(tensor, other.tensors[name]):
            raise CheckpointError(
                f"{other.path}: {name} differs from {base.path}'s, so its tokens are not the ones {base.path}'s "
                "world model was trained on (fine-tune a decoder with frozen_encoder=True to keep them)")


def combine_checkpoints(out: str | Path, base: str | Path, tokenizer: str | Path | None = None,
                        actor_critic: str | Path | None = None) -> Path:
    """Write to `out` the world model, start bank and env of checkpoint `base`, with the tokenizer of checkpoint
    `tokenizer` (checked by `check_same_tokens`) and the actor-critic of checkpoint `actor_critic` where given,
    else `base`'s (a base without an actor-critic gives a file without one). Each part keeps its own config
    section; the provenance names each part's file and keeps their provenance. Returns `out`."""
    base_ckpt = load_checkpoint(base)
    tok_ckpt = load_checkpoint(tokenizer) if tokenizer is not None else base_ckpt
    ac_ckpt = load_checkpoint(actor_critic) if actor_critic is not None else base_ckpt
    for part in (tok_ckpt, ac_ckpt):
        if part.env_id != base_ckpt.env_id:
            raise CheckpointError(f"{part.path}: trained on {part.env_id!r}, {base_ckpt.path} on {base_ckpt.env_id!r}")
    if tok_ckpt is not base_ckpt:
        check_same_tokens(base_ckpt, tok_ckpt)
    config = base_ckpt.config
    config.tokenizer = tok_ckpt.config.tokenizer
    config.tokenizer.frozen_encoder = False  # a fine-tuning option, not part of the model
    config.actor_critic = ac_ckpt.config.actor_critic
    components = build_components(config)
    tok_ckpt.load_into("tokenizer", components.tokenizer)
    base_ckpt.load_into("world_model", components.world_model)
    modules = dict(components.modules())
    if "actor_critic" in ac_ckpt.components():
        modules["actor_critic"] = ActorCritic(config.actor_critic)
        ac_ckpt.load_into("actor_critic", modules["actor_critic"])
    bank = {k: v for k, v in base_ckpt.tensors.items() if k.startswith("start_bank.")}
    provenance = {"combined": {"base": str(base), "tokenizer": str(tok_ckpt.path), "actor_critic": str(ac_ckpt.path)},
                  "train_frames": base_ckpt.provenance.get("train_frames"), "base_provenance": base_ckpt.provenance}
    if tok_ckpt is not base_ckpt:
        provenance["tokenizer_provenance"] = tok_ckpt.provenance
    if ac_ckpt is not base_ckpt:
        provenance["actor_critic_provenance"] = ac_ckpt.provenance
    return save_checkpoint(out, config, modules, extra_tensors=bank, provenance=provenance)
