"""Beyond the paper: the tile target (`WorldModelConfig.tile_target_weight`, `deltasim.models.tile_target`) asks the
action-position state to reconstruct the pixels of the player's 3x3 tiles through a training-only head."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.config import DeltaIrisConfig, make_config
from deltasim.models.build import build_components
from deltasim.models.world_model import WorldModel
from deltasim.training.warm_start import load_weights
from deltasim.training.world_model_stage_config import WorldModelStageConfig, resolve_model_config


def tiny(weight: float = 0.0, **overrides) -> DeltaIrisConfig:
    """The tiny preset with `tile_target_weight = weight`."""
    config = make_config("tiny")
    config.world_model = dataclasses.replace(config.world_model, tile_target_weight=weight, **overrides)
    return config


def batch(config: DeltaIrisConfig, seed: int = 3, b: int = 4, t: int = 4) -> dict:
    """A loss batch of random frames whose player tiles are one of two flat colours (what the head must tell)."""
    gen = torch.Generator().manual_seed(seed)
    wm = config.world_model
    frames = torch.rand(b, t, 3, 64, 64, generator=gen)
    top, bottom, left, right = wm.fovea_box
    colour = torch.randint(2, (b, t, 1, 1, 1), generator=gen).float()
    frames[..., top:bottom, left:right] = colour  # (B, T, 3, 21, 21) all 0 or all 1
    none = torch.zeros(b, t, wm.num_achievements, dtype=torch.bool)
    return {"frames": frames, "actions": torch.randint(wm.num_actions, (b, t), generator=gen),
            "rewards": torch.zeros(b, t), "terminated": torch.zeros(b, t, dtype=torch.bool),
            "mask": torch.ones(b, t, dtype=torch.bool),
            "tokens": torch.randint(wm.vocab_size, (b, t - 1, wm.tokens_per_frame), generator=gen),
            **({"unlocked": none, "unlocks": none, "events": none} if wm.num_achievements else {})}


def test_the_tile_loss_joins_the_total_and_is_off_by_default() -> None:
    torch.manual_seed(0)
    plain = WorldModel(tiny().world_model)
    assert plain.tile_target is None
    losses = plain.compute_loss(**batch(tiny()))
    assert losses.tiles is None and "tile_mse" not in losses.metrics
    config = tiny(10.0)
    wm = WorldModel(config.world_model)
    losses = wm.compute_loss(**batch(config))
    parts = losses.latents + losses.rewards + losses.ends + (losses.unlocks if losses.unlocks is not None else 0.0)
    torch.testing.assert_close(losses.tiles, 10.0 * losses.metrics["tile_mse"])
    torch.testing.assert_close(losses.total, parts + losses.tiles)
    losses.tiles.backward()  # the loss shapes the transformer's state and the I-token, not only its own head
    for module in (wm.transformer, wm.frame_cnn):
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in module.parameters())
    assert wm.head_tokens[0].weight.grad is None  # the prediction heads are not its business


def test_the_action_state_learns_the_tiles() -> None:
    torch.manual_seed(0)
    config = tiny(10.0)
    wm = WorldModel(config.world_model)
    optimizer = torch.optim.Adam(wm.parameters(), lr=1e-3)
    data = batch(config, seed=5, b=8)
    first = wm.compute_loss(**data).metrics["tile_mse"].item()
    for _ in range(60):
        optimizer.zero_grad()
        wm.compute_loss(**data).total.backward()
        optimizer.step()
    held_out = batch(config, seed=6, b=8)  # new frames, new colours: the state must carry them, not memorise
    assert wm.compute_loss(**held_out).metrics["tile_mse"].item() < 0.5 * first


def test_a_bad_tile_target_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="tile_target_weight"):
        WorldModel(tiny(-1.0).world_model)
    with pytest.raises(ValueError, match="tile-target-weight"):
        WorldModelStageConfig(data=tmp_path, tile_target_weight=1.0, use_i_tokens=False)
    stage = WorldModelStageConfig(data=tmp_path, preset="cpu", tile_target_weight=3.0)
    assert resolve_model_config(stage, "crafter", torch.device("cpu")).world_model.tile_target_weight == 3.0


def test_a_world_model_without_it_warm_starts_one_with_it(tmp_path: Path) -> None:
    torch.manual_seed(0)
    source_config = tiny()
    source = build_components(source_config)
    path = save_checkpoint(tmp_path / "plain.safetensors", source_config, source.modules())
    config = tiny(10.0)
    target = build_components(config)
    assert load_weights(path, target.modules(), config, ["world_model"]) == ["world_model"]
    data = batch(config)
    with torch.no_grad():
        before = source.world_model.eval()(data["frames"], data["actions"], torch.nn.functional.pad(
            data["tokens"], (0, 0, 0, 1)))
        after = target.world_model.eval()(data["frames"], data["actions"], torch.nn.functional.pad(
            data["tokens"], (0, 0, 0, 1)))
    torch.testing.assert_close(after.logits_tokens, before.logits_tokens)  # a training-only head
    saved = save_checkpoint(tmp_path / "tiles.safetensors", config, target.modules())
    loaded = load_checkpoint(saved)
    assert loaded.config.world_model.tile_target_weight == 10.0
    again = build_components(loaded.config).world_model
    loaded.load_into("world_model", again)
    torch.testing.assert_close(again.tile_target.net[-1].weight, target.world_model.tile_target.net[-1].weight)


def paint(frames: torch.Tensor, labels: torch.Tensor, textures: torch.Tensor, brightness: float = 1.0) -> None:
    """Draw material `labels[..., j]` (..., 8) on neighbour tile j of frames (..., 3, 64, 64), darkened by
    `brightness` (night)."""
    from deltasim.envs.crafter_tiles import NEIGHBOURS, UNIT

    for j, (row, col) in enumerate(NEIGHBOURS):
        frames[..., row * UNIT:(row + 1) * UNIT, col * UNIT:(col + 1) * UNIT] = brightness * textures[labels[..., j]]


def test_the_tiles_materials_are_read_back_by_day_and_by_night() -> None:
    from deltasim.envs.crafter_tiles import MATERIALS, material_textures, tile_materials

    textures = material_textures()
    assert tuple(textures.shape) == (len(MATERIALS), 3, 7, 7) and 0.0 <= float(textures.min()) <= float(textures.max()) <= 1.0
    gen = torch.Generator().manual_seed(0)
    labels = torch.randint(len(MATERIALS), (5, 8), generator=gen)
    for brightness in (1.0, 0.5):
        frames = torch.rand(5, 3, 64, 64, generator=gen)
        paint(frames, labels, textures, brightness)
        assert torch.equal(tile_materials(frames, textures), labels)


def test_the_action_state_learns_to_name_the_materials() -> None:
    from deltasim.envs.crafter_tiles import MATERIALS

    torch.manual_seed(0)
    config = tiny(1.0, tile_target="materials")
    wm = WorldModel(config.world_model)
    textures = wm.tile_target.textures

    def materials_batch(seed: int) -> dict:
        data = batch(config, seed=seed, b=8)
        gen = torch.Generator().manual_seed(seed)
        table, grass = MATERIALS.index("table"), MATERIALS.index("grass")
        has_table = torch.rand(8, 4, 1, generator=gen) < 0.2  # a table on every tile or grass on every tile
        paint(data["frames"], torch.where(has_table, table, grass).expand(8, 4, 8), textures)
        return data

    optimizer = torch.optim.Adam(wm.parameters(), lr=1e-3)
    data = materials_batch(5)
    first = wm.compute_loss(**data).metrics["tile_ce"].item()
    for _ in range(60):
        optimizer.zero_grad()
        wm.compute_loss(**data).total.backward()
        optimizer.step()
    assert wm.compute_loss(**materials_batch(6)).metrics["tile_ce"].item() < 0.5 * first
    assert not any("textures" in key for key in wm.state_dict())  # the classifier's textures are not saved with the model
    with pytest.raises(ValueError, match="tile_target"):
        WorldModel(tiny(1.0, tile_target="heights").world_model)
