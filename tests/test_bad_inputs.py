"""Bad inputs get a clear error, never a silent wrong result (issue 14, item 5 and the autoreset spelling)."""

from __future__ import annotations

import gymnasium as gym
import pytest
import torch
from gymnasium.vector import AutoresetMode
from safetensors.torch import load_file, save_file

import deltasim  # noqa: F401  (registers the dream envs)
from deltasim.checkpoint import CheckpointError, load_checkpoint, read_metadata
from deltasim.dream.dream_env import parse_autoreset_mode


def _vec(ckpt, **kw):
    return gym.make_vec("DeltaIris-Crafter-v0", ckpt=ckpt, device="cpu", **kw)


@pytest.mark.parametrize("temperature", [float("nan"), float("inf"), -0.5, "1.0", None, True])
def test_bad_temperature_is_refused(tiny_ckpt, temperature) -> None:
    with pytest.raises(ValueError, match="temperature"):
        _vec(tiny_ckpt, num_envs=2, temperature=temperature)


@pytest.mark.parametrize("num_envs", [2.5, 0, -1, True, "2"])
def test_bad_num_envs_is_refused(tiny_ckpt, num_envs) -> None:
    with pytest.raises(ValueError, match="num_envs"):
        _vec(tiny_ckpt, num_envs=num_envs)


def test_bad_horizon_is_refused(tiny_ckpt) -> None:
    with pytest.raises(ValueError, match="horizon"):
        _vec(tiny_ckpt, num_envs=1, horizon=1.5)


@pytest.mark.parametrize(
    ("spelling", "mode"),
    [("disabled", AutoresetMode.DISABLED), ("SAME_STEP", AutoresetMode.SAME_STEP), ("SameStep", AutoresetMode.SAME_STEP),
     ("next-step", AutoresetMode.NEXT_STEP), (AutoresetMode.DISABLED, AutoresetMode.DISABLED)],
)
def test_autoreset_mode_accepts_any_case(spelling, mode) -> None:
    assert parse_autoreset_mode(spelling) is mode


def test_autoreset_mode_names_the_choices(tiny_ckpt) -> None:
    with pytest.raises(ValueError, match="NEXT_STEP, SAME_STEP, DISABLED"):
        _vec(tiny_ckpt, num_envs=1, autoreset_mode="sometimes")
    env = _vec(tiny_ckpt, num_envs=1, autoreset_mode="disabled")
    assert env.metadata["autoreset_mode"] is AutoresetMode.DISABLED


def _rewrite(src, dst, tensors=None, **metadata) -> None:
    meta = read_metadata(src)
    meta.update(metadata)
    save_file(tensors if tensors is not None else load_file(str(src)), str(dst), metadata=meta)


def test_checkpoint_env_id_must_match_its_config(tiny_ckpt, tmp_path) -> None:
    edited = tmp_path / "edited.safetensors"
    _rewrite(tiny_ckpt, edited, env_id="atari:Pong")
    with pytest.raises(CheckpointError, match="metadata says env 'atari:Pong' but its config says 'crafter'"):
        load_checkpoint(edited)


def test_checkpoint_with_nan_weights_is_refused(tiny_ckpt, tmp_path) -> None:
    tensors = load_file(str(tiny_ckpt))
    name = next(k for k, v in tensors.items() if k.startswith("world_model.") and v.is_floating_point())
    tensors[name] = tensors[name].clone()
    tensors[name].view(-1)[0] = float("nan")
    broken = tmp_path / "nan.safetensors"
    _rewrite(tiny_ckpt, broken, tensors=tensors)
    with pytest.raises(CheckpointError, match=f"non-finite .* in {name}"):
        load_checkpoint(broken)
    with pytest.raises(CheckpointError, match="nan.safetensors"):
        _vec(broken, num_envs=1)
    assert torch.isfinite(load_checkpoint(tiny_ckpt).tensors[name]).all()  # the original still loads
