"""Checkpoint round trip and each of its error cases, on real files."""

import pytest
import torch
from safetensors.torch import save_file

from deltasim.checkpoint import CheckpointError, load_checkpoint, read_metadata, save_checkpoint
from deltasim.config import ConvNetConfig, make_config
from deltasim.models.conv import FrameEncoder


def _encoder(channels: int = 8) -> FrameEncoder:
    torch.manual_seed(0)
    return FrameEncoder(3, 4, ConvNetConfig(channels=channels, norm_groups=8))


def test_round_trip(tmp_path):
    config = make_config("tiny")
    module = _encoder()
    bank = torch.arange(12, dtype=torch.uint8).reshape(2, 6)
    path = save_checkpoint(
        tmp_path / "m.safetensors",
        config,
        {"tokenizer": module},
        extra_tensors={"start_bank.frames": bank},
        provenance={"frames": 123},
    )
    assert not list(tmp_path.glob("*.tmp"))
    ckpt = load_checkpoint(path)
    assert ckpt.config == config
    assert ckpt.env_id == "crafter"
    assert ckpt.provenance == {"frames": 123}
    assert ckpt.components() == {"tokenizer", "start_bank"}
    assert torch.equal(ckpt.tensors["start_bank.frames"], bank)
    other = FrameEncoder(3, 4, ConvNetConfig(channels=8, norm_groups=8))
    ckpt.load_into("tokenizer", other)
    x = torch.rand(1, 3, 64, 64)
    assert torch.equal(other(x), module(x))


def test_missing_file(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "nope.safetensors")


def test_not_a_safetensors_file(tmp_path):
    path = tmp_path / "junk.safetensors"
    path.write_bytes(b"this is not a checkpoint at all")
    with pytest.raises(CheckpointError, match="junk.safetensors"):
        load_checkpoint(path)


def test_foreign_safetensors_and_unknown_version(tmp_path):
    foreign = tmp_path / "foreign.safetensors"
    save_file({"w": torch.zeros(2)}, str(foreign))
    with pytest.raises(CheckpointError, match="not a deltasim checkpoint"):
        read_metadata(foreign)
    future = tmp_path / "future.safetensors"
    save_file(
        {"w": torch.zeros(2)}, str(future), metadata={"format": "deltasim-checkpoint", "format_version": "99"}
    )
    with pytest.raises(CheckpointError, match="unknown checkpoint format version '99'"):
        load_checkpoint(future)


def test_shape_mismatch_and_missing_component(tmp_path):
    path = save_checkpoint(tmp_path / "m.safetensors", make_config("tiny"), {"tokenizer": _encoder(8)})
    ckpt = load_checkpoint(path)
    with pytest.raises(CheckpointError, match="shapes do not match"):
        ckpt.load_into("tokenizer", _encoder(16))
    with pytest.raises(CheckpointError, match="no 'world_model' tensors"):
        ckpt.state_dict("world_model")


def test_corrupt_config_metadata(tmp_path):
    path = tmp_path / "bad.safetensors"
    meta = {
        "format": "deltasim-checkpoint",
        "format_version": "1",
        "config": '{"nonsense": 1}',
        "env_id": "x",
    }
    save_file({"w": torch.zeros(2)}, str(path), metadata=meta)
    with pytest.raises(CheckpointError, match="config in the metadata is invalid"):
        load_checkpoint(path)


def test_save_as_keeps_config_and_tensors_and_replaces_provenance(tmp_path):
    config = make_config("tiny")
    bank = torch.arange(12, dtype=torch.uint8).reshape(2, 6)
    src = save_checkpoint(tmp_path / "a.safetensors", config, {"tokenizer": _encoder()},
                          extra_tensors={"start_bank.frames": bank}, provenance={"frames": 1})
    ckpt = load_checkpoint(src)
    same = load_checkpoint(ckpt.save_as(tmp_path / "same.safetensors"))
    renamed = load_checkpoint(ckpt.save_as(tmp_path / "b.safetensors", {"frames": 1, "init_from": "a"}))
    assert same.provenance == {"frames": 1}
    assert renamed.provenance == {"frames": 1, "init_from": "a"}
    assert renamed.config == config and renamed.tensors.keys() == ckpt.tensors.keys()
    assert all(torch.equal(renamed.tensors[k], t) for k, t in ckpt.tensors.items())
