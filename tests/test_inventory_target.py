"""Beyond the paper: the inventory target (`WorldModelConfig.inventory_target_weight`,
`deltasim.models.inventory_target`) asks the action-position state to name the frame's 16 inventory counts, read
from the pixels by `deltasim.envs.crafter_inventory`."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.config import DeltaIrisConfig, make_config
from deltasim.envs.crafter_inventory import ITEMS, MAX_COUNT, TOP, inventory_counts, slot_references
from deltasim.models.build import build_components
from deltasim.models.world_model import WorldModel
from deltasim.training.warm_start import load_weights
from deltasim.training.world_model_stage_config import WorldModelStageConfig, resolve_model_config


def tiny(weight: float = 0.0) -> DeltaIrisConfig:
    """The tiny preset with `inventory_target_weight = weight`."""
    config = make_config("tiny")
    config.world_model = dataclasses.replace(config.world_model, inventory_target_weight=weight)
    return config


def draw_inventories(frames: torch.Tensor, counts: np.ndarray) -> None:
    """Draw the inventories `counts` (N, 16) into frames (N, 3, 64, 64) with Crafter's own item renderer."""
    import crafter
    from crafter import engine

    view = engine.ItemView(engine.Textures(Path(crafter.__file__).parent / "assets"), [9, 2])
    for n, row in enumerate(counts):
        canvas = view(dict(zip(ITEMS, (int(c) for c in row), strict=True)), [7, 7])  # (x, y, 3)
        frames[n, :, TOP:TOP + 14, :63] = torch.as_tensor(canvas.transpose(2, 1, 0) / 255.0)


def test_the_reader_gives_the_real_game_inventory() -> None:
    from deltasim.envs import make_real_env

    env = make_real_env("crafter")
    env.reset(seed=11)
    rng, frames, real = np.random.default_rng(0), [], []
    for _ in range(300):
        obs, _, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))
        frames.append(obs)
        real.append([info["inventory"][item] for item in ITEMS])
        if terminated or truncated:
            env.reset(seed=12)
    env.close()
    x = torch.as_tensor(np.stack(frames)).permute(0, 3, 1, 2).float() / 255.0
    counts = inventory_counts(x, slot_references()).numpy()
    assert np.array_equal(counts, np.array(real))
    assert len(np.unique(counts, axis=0)) >= 5  # the inventory changed along the way, not only the starting counts


def test_the_reader_gives_every_count_of_every_item_over_any_view() -> None:
    gen = np.random.default_rng(1)
    counts = gen.integers(0, MAX_COUNT + 1, (40, len(ITEMS)))
    frames = torch.rand(40, 3, 64, 64, generator=torch.Generator().manual_seed(1))  # noise in the local view
    draw_inventories(frames, counts)
    assert np.array_equal(inventory_counts(frames, slot_references()).numpy(), counts)


def inventory_batch(config: DeltaIrisConfig, seed: int, b: int = 8, t: int = 4) -> dict:
    """A loss batch of random frames whose inventories differ in wood (0 or 5) and health (2 or 9)."""
    gen = torch.Generator().manual_seed(seed)
    wm = config.world_model
    frames = 0.3 * torch.rand(b, t, 3, 64, 64, generator=gen)
    counts = np.zeros((b * t, len(ITEMS)), np.int64)
    coin = torch.rand(b * t, 2, generator=gen).numpy() < 0.5
    counts[:, ITEMS.index("wood")] = np.where(coin[:, 0], 5, 0)
    counts[:, ITEMS.index("health")] = np.where(coin[:, 1], 9, 2)
    flat = frames.reshape(b * t, 3, 64, 64)
    draw_inventories(flat, counts)
    none = torch.zeros(b, t, wm.num_achievements, dtype=torch.bool)
    return {"frames": flat.reshape(b, t, 3, 64, 64),
            "actions": torch.randint(wm.num_actions, (b, t), generator=gen),
            "rewards": torch.zeros(b, t), "terminated": torch.zeros(b, t, dtype=torch.bool),
            "mask": torch.ones(b, t, dtype=torch.bool),
            "tokens": torch.randint(wm.vocab_size, (b, t - 1, wm.tokens_per_frame), generator=gen),
            **({"unlocked": none, "unlocks": none, "events": none} if wm.num_achievements else {})}


def test_the_inventory_loss_joins_the_total_and_is_off_by_default() -> None:
    torch.manual_seed(0)
    plain = WorldModel(tiny().world_model)
    assert plain.inventory_target is None
    losses = plain.compute_loss(**inventory_batch(tiny(), seed=3))
    assert losses.inventory is None and "inventory_ce" not in losses.metrics
    config = tiny(2.0)
    wm = WorldModel(config.world_model)
    losses = wm.compute_loss(**inventory_batch(config, seed=3))
    parts = losses.latents + losses.rewards + losses.ends + (losses.unlocks if losses.unlocks is not None else 0.0)
    torch.testing.assert_close(losses.inventory, 2.0 * losses.metrics["inventory_ce"])
    torch.testing.assert_close(losses.total, parts + losses.inventory)
    losses.inventory.backward()  # it shapes the transformer's state and the I-token CNN
    for module in (wm.transformer, wm.frame_cnn):
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in module.parameters())
    assert wm.head_tokens[0].weight.grad is None
    assert not any("references" in key for key in wm.state_dict())  # the reader's drawings are not saved


def test_the_action_state_learns_the_counts() -> None:
    torch.manual_seed(0)
    config = tiny(1.0)
    wm = WorldModel(config.world_model)
    optimizer = torch.optim.Adam(wm.parameters(), lr=1e-3)
    data, held_out = inventory_batch(config, seed=5), inventory_batch(config, seed=6)
    first = wm.compute_loss(**held_out).metrics["inventory_accuracy"].item()
    for _ in range(200):  # the term alone: the tiny model's random Δ-tokens would drown a digit's signal
        optimizer.zero_grad()
        wm.compute_loss(**data).inventory.backward()
        optimizer.step()
    assert wm.compute_loss(**data).metrics["inventory_accuracy"].item() > 0.95  # the state carries the counts
    held = wm.compute_loss(**held_out).metrics["inventory_accuracy"].item()  # new frames and inventories
    assert held > 0.7 and held > first + 0.2  # read, not memorised: health 2 or 9 and wood 0 or 5 at chance ~0.5


def test_a_bad_inventory_target_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="inventory_target_weight"):
        WorldModel(tiny(-1.0).world_model)
    with pytest.raises(ValueError, match="inventory-target-weight"):
        WorldModelStageConfig(data=tmp_path, inventory_target_weight=1.0, use_i_tokens=False)
    stage = WorldModelStageConfig(data=tmp_path, preset="cpu", inventory_target_weight=2.0)
    assert resolve_model_config(stage, "crafter", torch.device("cpu")).world_model.inventory_target_weight == 2.0
    with pytest.raises(ValueError, match="Crafter's inventory"):
        resolve_model_config(stage, "atari:Pong", torch.device("cpu"))


def test_a_world_model_without_it_warm_starts_one_with_it(tmp_path: Path) -> None:
    torch.manual_seed(0)
    source_config = tiny()
    source = build_components(source_config)
    path = save_checkpoint(tmp_path / "plain.safetensors", source_config, source.modules())
    config = tiny(2.0)
    target = build_components(config)
    assert load_weights(path, target.modules(), config, ["world_model"]) == ["world_model"]
    data = inventory_batch(config, seed=3)
    padded = torch.nn.functional.pad(data["tokens"], (0, 0, 0, 1))
    with torch.no_grad():
        before = source.world_model.eval()(data["frames"], data["actions"], padded)
        after = target.world_model.eval()(data["frames"], data["actions"], padded)
    torch.testing.assert_close(after.logits_tokens, before.logits_tokens)  # a training-only head
    loaded = load_checkpoint(save_checkpoint(tmp_path / "inventory.safetensors", config, target.modules()))
    assert loaded.config.world_model.inventory_target_weight == 2.0
    again = build_components(loaded.config).world_model
    loaded.load_into("world_model", again)
    torch.testing.assert_close(again.inventory_target.net[-1].weight, target.world_model.inventory_target.net[-1].weight)
