"""Beyond the paper: a reconstruction loss that weights the player's neighbourhood (`focus_weight`) and tokenizer
updates that change only the decoder side (`frozen_encoder`), so a trained world model's tokens stay valid."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from deltasim.config import make_config
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.models.build import build_components
from deltasim.models.reconstruction_loss import focus_map
from deltasim.training.component_trainer import TokenizerTrainer


def tiny_tokenizer(**overrides):
    config = make_config("tiny")
    config.tokenizer = dataclasses.replace(config.tokenizer, **overrides)
    torch.manual_seed(0)
    return config, build_components(config).tokenizer


def test_focus_map_weights_the_box_and_keeps_the_mean() -> None:
    config, _ = tiny_tokenizer()
    assert focus_map(config.tokenizer, "cpu") is None  # the paper's uniform loss
    focused, _ = tiny_tokenizer(focus_weight=5.0, focus_box=(14, 35, 21, 42))
    weights = focus_map(focused.tokenizer, "cpu")
    assert weights.shape == (1, 1, 64, 64)
    assert weights.mean().item() == pytest.approx(1.0)
    inside, outside = weights[0, 0, 20, 30].item(), weights[0, 0, 0, 0].item()
    assert inside / outside == pytest.approx(5.0)
    assert int((weights > outside + 1e-6).sum()) == 21 * 21  # the 3x3 tiles of 7 px around the player


def test_inventory_weight_weighs_the_inventory_strip_on_top_of_the_box() -> None:
    inventory, _ = tiny_tokenizer(inventory_weight=4.0)
    weights = focus_map(inventory.tokenizer, "cpu")
    assert weights.mean().item() == pytest.approx(1.0)
    strip, view = weights[0, 0, 55, 10].item(), weights[0, 0, 20, 30].item()
    assert strip / view == pytest.approx(4.0)
    assert torch.equal(weights[0, 0, 49:63] > view + 1e-6, torch.ones(14, 64, dtype=torch.bool))
    assert (weights[0, 0, :49] == view).all() and (weights[0, 0, 63] == view).all()
    both, _ = tiny_tokenizer(inventory_weight=4.0, focus_weight=5.0)
    weights = focus_map(both.tokenizer, "cpu")
    assert weights[0, 0, 20, 30].item() / weights[0, 0, 0, 0].item() == pytest.approx(5.0)
    assert weights[0, 0, 55, 10].item() / weights[0, 0, 0, 0].item() == pytest.approx(4.0)


def test_focus_weight_changes_the_loss_not_the_reported_error(crafter_store) -> None:
    batch = SegmentSampler(EpisodeStore.open(crafter_store), "train", seed=0).sample("tokenizer", 4, 4)
    args = (batch.float_frames(), batch.actions, batch.mask)
    _, plain = tiny_tokenizer()
    _, focused = tiny_tokenizer(focus_weight=20.0)
    focused.load_state_dict(plain.state_dict())
    a, b = plain.eval().compute_loss(*args), focused.eval().compute_loss(*args)
    assert a.metrics["mse"] == pytest.approx(b.metrics["mse"])  # the same reconstruction, scored the same
    assert a.l2.item() == pytest.approx(a.metrics["mse"])
    assert b.l2.item() != pytest.approx(a.l2.item(), rel=1e-3)  # the player's tiles count 20x


def test_frozen_encoder_keeps_every_token_and_trains_the_decoder(crafter_store) -> None:
    config, tokenizer = tiny_tokenizer(frozen_encoder=True, focus_weight=5.0, open_loop_fraction=0.5)
    sampler = SegmentSampler(EpisodeStore.open(crafter_store), "train", seed=0)
    probe = sampler.sample("tokenizer", 4, 4)
    frames, actions = probe.float_frames(), probe.actions
    prev, nxt, act = frames[:, 0], frames[:, 1], actions[:, 0]
    tokenizer.eval()
    ids_before = tokenizer.encode(prev, act, nxt).ids
    before = {k: v.clone() for k, v in tokenizer.state_dict().items()}
    trainer = TokenizerTrainer(tokenizer, config.tokenizer_optim, torch.device("cpu"), False)
    for _ in range(3):
        trainer.train_step(sampler.sample("tokenizer", 4, 4))
    after = tokenizer.state_dict()
    changed = {k for k in before if not torch.equal(before[k], after[k])}
    assert not {k for k in changed if k.startswith(("encoder.", "encoder_action_plane.", "quantizer.codebook",
                                                     "quantizer.pre_quant_proj", "quantizer.usage",
                                                     "quantizer.standardize", "quantizer.num_updates"))}
    assert any(k.startswith("decoder.") for k in changed) and "quantizer.post_quant_proj.weight" in changed
    assert any(k.startswith("frame_cnn.") for k in changed)
    torch.testing.assert_close(tokenizer.encode(prev, act, nxt).ids, ids_before)


def test_freeze_encoder_needs_a_loaded_tokenizer(tmp_path) -> None:
    from deltasim.training.world_model_stage_config import WorldModelStageConfig

    with pytest.raises(ValueError, match="--freeze-encoder"):
        WorldModelStageConfig(data=tmp_path, freeze_encoder=True)
    with pytest.raises(ValueError, match="--freeze-encoder"):
        WorldModelStageConfig(data=tmp_path, freeze_encoder=True, init_from=tmp_path / "x.safetensors",
                              init_components=("world_model",))
    with pytest.raises(ValueError, match="focus-weight"):
        WorldModelStageConfig(data=tmp_path, tokenizer_focus_weight=0.0)
    with pytest.raises(ValueError, match="tokenizer-lr"):
        WorldModelStageConfig(data=tmp_path, tokenizer_lr=-1.0)


def test_the_tokenizer_batch_shape_and_open_loop_share_reach_the_config(tmp_path) -> None:
    from deltasim.training.world_model_stage_config import WorldModelStageConfig, resolve_model_config

    stage = WorldModelStageConfig(data=tmp_path, preset="cpu", tokenizer_seq_len=16, tokenizer_batch_size=4,
                                  tokenizer_open_loop_fraction=1.0)
    config = resolve_model_config(stage, "crafter", torch.device("cpu"))
    assert (config.tokenizer_optim.seq_len, config.tokenizer_optim.batch_size) == (16, 4)
    assert config.tokenizer.open_loop_fraction == 1.0
    default = resolve_model_config(WorldModelStageConfig(data=tmp_path, preset="cpu"), "crafter", torch.device("cpu"))
    assert (default.tokenizer_optim.seq_len, default.tokenizer.open_loop_fraction) == (5, 0.5)
    for bad, match in (({"tokenizer_seq_len": 1}, "tokenizer-seq-len"), ({"tokenizer_batch_size": 0}, "batch-size"),
                       ({"tokenizer_open_loop_fraction": 1.5}, "open-loop-fraction")):
        with pytest.raises(ValueError, match=match):
            WorldModelStageConfig(data=tmp_path, **bad)
