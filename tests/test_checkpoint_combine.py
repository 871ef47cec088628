"""`combine_checkpoints` on real tiny checkpoint files: each part from the file it was asked from, the token
check for swapped tokenizers, and clear errors."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from deltasim.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from deltasim.checkpoint_combine import combine_checkpoints
from deltasim.models.actor_critic import ActorCritic
from deltasim.models.build import build_components


def variant(base_path, out, perturb: str | None = None, agent_seed: int | None = None, env_id: str | None = None):
    """A copy of checkpoint `base_path` with the first tokenizer tensor under `perturb` shifted, and/or a fresh
    actor-critic (seed `agent_seed`), and/or another env id, written to `out`."""
    base = load_checkpoint(base_path)
    config = dataclasses.replace(base.config, env_id=env_id or base.config.env_id)
    components = build_components(config)
    base.load_into("tokenizer", components.tokenizer)
    base.load_into("world_model", components.world_model)
    modules = dict(components.modules())
    if perturb is not None:
        name = next(n for n in components.tokenizer.state_dict() if n.startswith(perturb) and "weight" in n)
        with torch.no_grad():
            components.tokenizer.get_parameter(name).add_(0.01)
    if agent_seed is not None:
        torch.manual_seed(agent_seed)
        modules["actor_critic"] = ActorCritic(config.actor_critic)
    bank = {k: v for k, v in base.tensors.items() if k.startswith("start_bank.")}
    return save_checkpoint(out, config, modules, extra_tensors=bank, provenance={"variant": perturb or agent_seed})


def part(path, component: str) -> dict[str, torch.Tensor]:
    return load_checkpoint(path).state_dict(component)


def same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_each_part_comes_from_the_file_named(tiny_ckpt, tmp_path) -> None:
    decoder = variant(tiny_ckpt, tmp_path / "decoder.safetensors", perturb="decoder.")
    agent = variant(tiny_ckpt, tmp_path / "agent.safetensors", agent_seed=3)
    out = combine_checkpoints(tmp_path / "out.safetensors", tiny_ckpt, tokenizer=decoder, actor_critic=agent)
    assert same(part(out, "tokenizer"), part(decoder, "tokenizer"))
    assert not same(part(out, "tokenizer"), part(tiny_ckpt, "tokenizer"))  # the decoder really was swapped
    assert same(part(out, "world_model"), part(tiny_ckpt, "world_model"))
    assert same(part(out, "actor_critic"), part(agent, "actor_critic"))
    assert same(part(out, "start_bank"), part(tiny_ckpt, "start_bank"))
    combined = load_checkpoint(out)
    assert combined.provenance["combined"] == {"base": str(tiny_ckpt), "tokenizer": str(decoder),
                                               "actor_critic": str(agent)}
    assert combined.provenance["actor_critic_provenance"] == {"variant": 3}
    assert not combined.config.tokenizer.frozen_encoder


def test_a_base_without_an_agent_gives_a_file_without_one(tiny_ckpt, tmp_path) -> None:
    assert "actor_critic" not in load_checkpoint(tiny_ckpt).components()
    out = combine_checkpoints(tmp_path / "out.safetensors", tiny_ckpt)
    assert load_checkpoint(out).components() == load_checkpoint(tiny_ckpt).components()


def test_a_tokenizer_with_other_tokens_is_refused(tiny_ckpt, tmp_path) -> None:
    encoder = variant(tiny_ckpt, tmp_path / "encoder.safetensors", perturb="encoder.")
    with pytest.raises(CheckpointError, match="tokens are not the ones"):
        combine_checkpoints(tmp_path / "out.safetensors", tiny_ckpt, tokenizer=encoder)
    assert not (tmp_path / "out.safetensors").exists()


def test_parts_of_another_env_and_missing_files_are_refused(tiny_ckpt, tmp_path) -> None:
    other_env = variant(tiny_ckpt, tmp_path / "atari.safetensors", agent_seed=0, env_id="ALE/Breakout-v5")
    with pytest.raises(CheckpointError, match="trained on"):
        combine_checkpoints(tmp_path / "out.safetensors", tiny_ckpt, actor_critic=other_env)
    with pytest.raises(CheckpointError, match="not found"):
        combine_checkpoints(tmp_path / "out.safetensors", tiny_ckpt, tokenizer=tmp_path / "nope.safetensors")
