"""Session 19: a checkpoint = DECODER_CKPT's tokenizer (whose encoder was frozen, so its tokens are BASE_CKPT's)
+ BASE_CKPT's world model, start bank and actor-critic. Refuses tokenizers whose encoder side differs.

    .venv/bin/python benchmarks/session19/swap_decoder.py DECODER_CKPT BASE_CKPT OUT
"""
import sys

import torch

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.models.actor_critic import ActorCritic
from deltasim.models.build import build_components

decoder_path, base_path, out = sys.argv[1:4]
dec, base = load_checkpoint(decoder_path), load_checkpoint(base_path)
encoder_side = ("tokenizer.encoder.", "tokenizer.encoder_action_plane.", "tokenizer.quantizer.codebook",
                "tokenizer.quantizer.pre_quant_proj.", "tokenizer.quantizer.standardize.")
for name, tensor in base.tensors.items():
    if name.startswith(encoder_side) and not torch.equal(tensor, dec.tensors[name]):
        raise SystemExit(f"{decoder_path}: {name} differs from {base_path}'s: its tokens are not the same")
config = base.config
config.tokenizer = dec.config.tokenizer
config.tokenizer.frozen_encoder = False  # a fine-tuning option, not part of the model
components = build_components(config)
dec.load_into("tokenizer", components.tokenizer)
base.load_into("world_model", components.world_model)
net = ActorCritic(config.actor_critic)
base.load_into("actor_critic", net)
bank = {k: v for k, v in base.tensors.items() if k.startswith("start_bank.")}
save_checkpoint(out, config, {**components.modules(), "actor_critic": net}, extra_tensors=bank,
                provenance={"tokenizer": decoder_path, "world_model+actor_critic": base_path,
                            "train_frames": base.provenance.get("train_frames"),
                            "tokenizer_provenance": dec.provenance, "base_provenance": base.provenance})
print("wrote", out)
