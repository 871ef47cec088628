"""Beyond the paper: a world model with a longer context warm-starts from one with a shorter context
(`--context-blocks`, `warm_start.longer_positions`): the file's positions are kept, each new block starts as the
file's last block, so on what the file's context holds it predicts as the file did."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch

from deltasim.checkpoint import CheckpointError, save_checkpoint
from deltasim.config import DeltaIrisConfig, make_config
from deltasim.models.build import build_components
from deltasim.training.warm_start import POSITIONS, load_weights, longer_positions
from deltasim.training.world_model_stage_config import WorldModelStageConfig, resolve_model_config


def tiny(max_blocks: int) -> DeltaIrisConfig:
    """The tiny preset with a context of `max_blocks` blocks."""
    config = make_config("tiny")
    transformer = dataclasses.replace(config.world_model.transformer, max_blocks=max_blocks)
    config.world_model = dataclasses.replace(config.world_model, transformer=transformer)
    return config


def segment(config: DeltaIrisConfig, length: int, seed: int = 3):
    """Random frames (2, T, 3, 64, 64), actions (2, T) and tokens (2, T, K) for the tiny world model."""
    gen = torch.Generator().manual_seed(seed)
    wm = config.world_model
    return (torch.rand(2, length, 3, 64, 64, generator=gen), torch.randint(wm.num_actions, (2, length), generator=gen),
            torch.randint(wm.vocab_size, (2, length, wm.tokens_per_frame), generator=gen))


def test_new_blocks_repeat_the_last_one_and_bad_tables_are_refused() -> None:
    table = torch.arange(12.0).reshape(6, 2)  # 2 blocks of 3 tokens
    longer = longer_positions(table, 3, 4)
    assert longer.shape == (12, 2)
    torch.testing.assert_close(longer[:6], table)
    torch.testing.assert_close(longer[6:9], table[3:])
    torch.testing.assert_close(longer[9:], table[3:])
    with pytest.raises(CheckpointError):
        longer_positions(table[:5], 3, 4)  # not whole blocks
    with pytest.raises(CheckpointError):
        longer_positions(table, 3, 1)  # shorter, not longer


def test_a_longer_context_predicts_as_the_file_on_its_context_and_reads_further(tmp_path: Path) -> None:
    torch.manual_seed(0)
    short_config = tiny(8)
    source = build_components(short_config)
    path = save_checkpoint(tmp_path / "short.safetensors", short_config, source.modules())
    config = tiny(12)
    target = build_components(config)
    assert load_weights(path, target.modules(), config, ["world_model"]) == ["world_model"]
    wm, before = target.world_model.eval(), source.world_model.eval()
    assert wm.position_embedding.weight.shape[0] == 12 * wm.tokens_per_block
    frames, actions, tokens = segment(config, 8)
    with torch.no_grad():
        expected, got = before(frames, actions, tokens), wm(frames, actions, tokens)
        torch.testing.assert_close(got.logits_tokens, expected.logits_tokens)
        torch.testing.assert_close(got.logits_rewards, expected.logits_rewards)
        longer = wm(*segment(config, 12))  # 12 blocks: the file's model could not take them
    assert longer.logits_tokens.shape[1] == 12
    with pytest.raises(ValueError, match="exceed the context"):
        before(*segment(config, 12))
    saved = save_checkpoint(tmp_path / "long.safetensors", config, target.modules())
    with pytest.raises(CheckpointError, match=POSITIONS):  # a shorter net refuses the longer file
        load_weights(saved, build_components(short_config).modules(), short_config, ["world_model"])


def test_context_blocks_set_the_context_and_the_segments(tmp_path: Path) -> None:
    stage = WorldModelStageConfig(data=tmp_path, preset="cpu", context_blocks=32)
    config = resolve_model_config(stage, "crafter", torch.device("cpu"))
    assert config.world_model.transformer.max_blocks == config.world_model_optim.seq_len == 32
    default = resolve_model_config(WorldModelStageConfig(data=tmp_path, preset="cpu"), "crafter", torch.device("cpu"))
    assert default.world_model.transformer.max_blocks == default.world_model_optim.seq_len == 21
    with pytest.raises(ValueError, match="context-blocks"):
        WorldModelStageConfig(data=tmp_path, context_blocks=1)
