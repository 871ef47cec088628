"""Beyond the paper: a fovea adds an MLP of the full-resolution pixels around the player to each I-token
(`WorldModelConfig.fovea_dim`, `deltasim.models.fovea`); it starts at zero, so a warm start predicts as before."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from deltasim.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from deltasim.config import DeltaIrisConfig, OptimConfig, make_config
from deltasim.models.build import build_components
from deltasim.models.fovea import Fovea
from deltasim.models.world_model import WorldModel
from deltasim.training.component_trainer import ComponentTrainer
from deltasim.training.optim import make_adamw
from deltasim.training.warm_start import load_weights
from deltasim.training.world_model_stage_config import WorldModelStageConfig


def tiny(fovea: int = 0, **overrides) -> DeltaIrisConfig:
    """The tiny preset with `fovea_dim = fovea`."""
    config = make_config("tiny")
    config.world_model = dataclasses.replace(config.world_model, fovea_dim=fovea, **overrides)
    return config


def blocks(config: DeltaIrisConfig, seed: int = 3):
    """Random frames (2, 4, 3, 64, 64), actions (2, 4) and tokens (2, 4, K) for the tiny world model."""
    gen = torch.Generator().manual_seed(seed)
    wm = config.world_model
    frames = torch.rand(2, 4, 3, 64, 64, generator=gen)
    actions = torch.randint(wm.num_actions, (2, 4), generator=gen)
    tokens = torch.randint(wm.vocab_size, (2, 4, wm.tokens_per_frame), generator=gen)
    return frames, actions, tokens


def test_the_fovea_reads_only_its_box_and_starts_at_zero() -> None:
    torch.manual_seed(0)
    fovea = Fovea((14, 35, 21, 42), hidden=16, embed_dim=8)
    frames = torch.rand(3, 3, 64, 64)
    assert fovea(frames).shape == (3, 8) and fovea(frames).abs().max() == 0
    torch.nn.init.normal_(fovea.net[-1].weight)  # as after training
    outside, inside = frames.clone(), frames.clone()
    outside[:, :, :14] = 0.0  # rows above the box
    outside[:, :, :, 42:] = 1.0  # columns right of it
    inside[:, :, 20, 30] += 0.5  # one pixel next to the player
    torch.testing.assert_close(fovea(outside), fovea(frames))
    assert (fovea(inside) - fovea(frames)).abs().max() > 1e-4


def test_a_bad_fovea_is_refused() -> None:
    with pytest.raises(ValueError, match="fovea_box"):
        Fovea((30, 20, 0, 10), hidden=4, embed_dim=8)
    with pytest.raises(ValueError, match="fovea_box"):
        WorldModel(tiny(8, fovea_box=(0, 70, 0, 10)).world_model)
    with pytest.raises(ValueError, match="fovea_dim must be >= 1"):
        WorldModel(tiny(-2).world_model)
    with pytest.raises(ValueError, match="needs use_i_tokens"):
        WorldModel(tiny(8, use_i_tokens=False).world_model)
    with pytest.raises(ValueError, match="--fovea-dim"):
        WorldModelStageConfig(data="store", fovea_dim=-1)


def test_without_a_fovea_the_world_model_is_the_papers() -> None:
    """fovea_dim = 0 builds no new tensor, and a config written before the field reads as 0."""
    torch.manual_seed(0)
    plain = WorldModel(tiny().world_model)
    assert plain.fovea is None and not any(k.startswith("fovea.") for k in plain.state_dict())
    with_fovea = WorldModel(tiny(16).world_model)
    extra = set(with_fovea.state_dict()) - set(plain.state_dict())
    assert extra == {"fovea.net.0.weight", "fovea.net.0.bias", "fovea.net.2.weight", "fovea.net.2.bias"}
    data = json.loads(make_config("tiny").to_json())
    del data["world_model"]["fovea_dim"], data["world_model"]["fovea_box"]
    assert DeltaIrisConfig.from_json(json.dumps(data)).world_model.fovea_dim == 0


def test_a_world_model_without_it_warm_starts_one_with_it(tmp_path) -> None:
    """--init-from a checkpoint without a fovea: the same predictions; once trained, the fovea changes them, is
    saved with the checkpoint and loads back exactly; a fovea-less model refuses a file that has one."""
    torch.manual_seed(0)
    source_config = tiny()
    source = build_components(source_config)
    path = save_checkpoint(tmp_path / "plain.safetensors", source_config, source.modules())
    config = tiny(16)
    target = build_components(config)
    assert load_weights(path, target.modules(), config, ["world_model"]) == ["world_model"]
    frames, actions, tokens = blocks(config)
    wm, before = target.world_model.eval(), source.world_model.eval()
    with torch.no_grad():
        expected = before(frames, actions, tokens)
        got = wm(frames, actions, tokens)
        torch.testing.assert_close(got.logits_tokens, expected.logits_tokens)
        torch.testing.assert_close(got.logits_rewards, expected.logits_rewards)
        torch.nn.init.normal_(wm.fovea.net[-1].weight)  # as after training
        trained = wm(frames, actions, tokens).logits_tokens
    assert (trained - expected.logits_tokens).abs().max() > 1e-3
    saved = save_checkpoint(tmp_path / "fovea.safetensors", config, target.modules())
    loaded = load_checkpoint(saved)
    assert loaded.config.world_model.fovea_dim == 16
    again = build_components(loaded.config).world_model.eval()
    loaded.load_into("world_model", again)
    with torch.no_grad():
        torch.testing.assert_close(again(frames, actions, tokens).logits_tokens, trained)
    plain = build_components(source_config)
    with pytest.raises(CheckpointError):
        load_weights(saved, plain.modules(), source_config, ["world_model"])


class FrameBatch:
    """The least a `ComponentTrainer.train_step` needs of a batch: frames that move to a device."""

    def __init__(self, frames: torch.Tensor) -> None:
        self.frames = frames

    def to(self, device) -> FrameBatch:
        return FrameBatch(self.frames.to(device))


@dataclasses.dataclass
class Loss:
    total: torch.Tensor


class FoveaOnly(ComponentTrainer):
    """Trains a fovea (and a plain Linear beside it) to make its embedding's mean match 1."""

    def losses(self, batch: FrameBatch) -> Loss:
        fovea, other = self.module
        out = fovea(batch.frames) + other(batch.frames.mean(dim=(2, 3)))  # (N, 8)
        return Loss(total=(out.mean() - 1.0) ** 2)


def test_the_foveas_learning_rate_is_scaled_and_the_rest_unchanged() -> None:
    """`fovea_lr_scale`: its parameters get their own optimizer groups at lr x scale; a world model without a
    fovea keeps the two groups of before, so optimizer states written earlier still load."""
    groups = make_adamw(WorldModel(tiny().world_model), OptimConfig()).param_groups
    assert [g["lr_scale"] for g in groups] == [1.0, 1.0]
    model = WorldModel(tiny(16, fovea_lr_scale=10.0).world_model)
    scaled = {id(p) for g in make_adamw(model, OptimConfig()).param_groups if g["lr_scale"] == 10.0
              for p in g["params"]}
    assert scaled == {id(p) for p in model.fovea.parameters()}
    with pytest.raises(ValueError, match="fovea_lr_scale"):
        WorldModel(tiny(16, fovea_lr_scale=0.0).world_model)
    torch.manual_seed(0)
    module = torch.nn.ModuleList([Fovea((14, 35, 21, 42), 16, 8, lr_scale=10.0), torch.nn.Linear(3, 8)])
    trainer = FoveaOnly(module, OptimConfig(lr=1e-3, warmup_steps=0), torch.device("cpu"), bf16=False)
    trainer.cpu_layout = False
    trainer.train_step(FrameBatch(torch.rand(4, 3, 64, 64)))
    lrs = {g["lr_scale"]: g["lr"] for g in trainer.optimizer.param_groups}
    assert lrs == {10.0: pytest.approx(1e-2), 1.0: pytest.approx(1e-3)}
    assert float(module[0].net[-1].weight.detach().abs().max()) == pytest.approx(1e-2, rel=1e-3)  # Adam's first step: lr x 10
