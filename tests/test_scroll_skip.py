"""Beyond the paper: the decoder can copy the previous frame scrolled one step each way, through per-pixel gates
(`TokenizerConfig.scroll_skip_px`), so a view that scrolls when the player moves can be copied, not redrawn."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.config import DeltaIrisConfig, make_config
from deltasim.models.build import build_components
from deltasim.models.tokenizer import SCROLL_GATE_GAIN, DeltaTokenizer, scrolled_copies
from deltasim.training.warm_start import load_weights


def tiny(scroll: int = 0, **overrides):
    """The tiny preset (the `cpu` recipe's U-Net decoder at test sizes) with `scroll_skip_px = scroll`."""
    config = make_config("tiny")
    config.tokenizer = dataclasses.replace(config.tokenizer, scroll_skip_px=scroll, **overrides)
    return config


def test_scrolled_copies_move_the_frame_one_step_each_way() -> None:
    frame = torch.zeros(1, 1, 64, 64)
    frame[0, 0, 20, 30] = 1.0
    right, left, down, up = scrolled_copies(frame, 7)[0]  # (4 * C, 64, 64) with C = 1
    for copy, (y, x) in ((right, (20, 37)), (left, (20, 23)), (down, (27, 30)), (up, (13, 30))):
        assert copy[y, x] == 1.0 and copy.sum() == 1.0
    edge = torch.ones(1, 1, 64, 64)
    right, left, down, up = scrolled_copies(edge, 7)[0]
    assert right[:, :7].sum() == 0 and left[:, -7:].sum() == 0 and down[:7].sum() == 0 and up[-7:].sum() == 0
    assert right[:, 7:].min() == 1 and up[:-7].min() == 1  # the rest is the frame itself


def test_scroll_skip_starts_off_and_trains() -> None:
    torch.manual_seed(0)
    plain = build_components(tiny()).tokenizer.eval()
    config = tiny(7)
    scrolled = build_components(config).tokenizer
    own = scrolled.state_dict()
    new = sorted(set(own) - set(plain.state_dict()))
    assert new == ["scroll_skip.bias", "scroll_skip.weight", "scroll_skip_action.weight"]
    assert own["scroll_skip.weight"].shape[0] == 4  # one gate per scroll direction
    scrolled.load_state_dict({**plain.state_dict(), **{k: own[k] for k in new}})
    gen = torch.Generator().manual_seed(1)
    prev, action = torch.rand(4, 3, 64, 64, generator=gen), torch.randint(17, (4,), generator=gen)
    q = torch.randn(4, plain.tokens_per_frame, plain.token_dim, generator=gen)
    with torch.no_grad():
        torch.testing.assert_close(scrolled.eval().decode(prev, action, q), plain.decode(prev, action, q))
        scrolled.scroll_skip.bias[1] = 1.0 / SCROLL_GATE_GAIN  # gate "left" fully open everywhere: the decoder adds the scroll
        moved = scrolled_copies(prev, 7)[:, 3:6]  # the frame moved left
        torch.testing.assert_close(scrolled.decode(prev, action, q), moved)  # the scrolled frame, exactly
        scrolled.scroll_skip.bias.zero_()
    scrolled.train()
    out = scrolled.decode(prev, action, q)
    out.square().mean().backward()
    assert scrolled.scroll_skip.weight.grad.abs().sum() > 0  # zero weights, but a gradient: it can learn
    assert scrolled.scroll_skip_action.weight.grad[action].abs().sum() > 0


def test_scroll_skip_needs_the_unet_decoder_and_a_sane_shift() -> None:
    with pytest.raises(ValueError, match="scroll_skip_px needs decoder='unet'"):
        DeltaTokenizer(tiny(7, decoder="paper").tokenizer)
    for bad in (-1, 64):
        with pytest.raises(ValueError, match="scroll_skip_px must be in"):
            DeltaTokenizer(tiny(bad).tokenizer)


def test_a_tokenizer_without_it_warm_starts_one_with_it(tmp_path) -> None:
    """--init-from a checkpoint written without the input: it starts at zero, decoding exactly as the file; a
    checkpoint written with it loads back exactly (and its config says so)."""
    torch.manual_seed(0)
    source_config = tiny()
    source = build_components(source_config)
    path = save_checkpoint(tmp_path / "plain.safetensors", source_config, source.modules())
    config = tiny(7)
    target = build_components(config)
    assert load_weights(path, target.modules(), config, ["tokenizer"]) == ["tokenizer"]
    tok = target.tokenizer.eval()
    assert tok.scroll_skip.weight.abs().sum() == 0 and tok.scroll_skip_action.weight.abs().sum() == 0
    gen = torch.Generator().manual_seed(2)
    prev, action = torch.rand(3, 3, 64, 64, generator=gen), torch.randint(17, (3,), generator=gen)
    q = torch.randn(3, tok.tokens_per_frame, tok.token_dim, generator=gen)
    with torch.no_grad():
        torch.testing.assert_close(tok.decode(prev, action, q), source.tokenizer.eval().decode(prev, action, q))
        tok.scroll_skip.weight.normal_()  # as after training
        tok.scroll_skip_action.weight.normal_()
        expected = tok.decode(prev, action, q)
    saved = save_checkpoint(tmp_path / "scroll.safetensors", config, target.modules())
    loaded = load_checkpoint(saved)
    assert loaded.config.tokenizer.scroll_skip_px == 7
    again = build_components(loaded.config).tokenizer.eval()
    loaded.load_into("tokenizer", again)
    with torch.no_grad():
        torch.testing.assert_close(again.decode(prev, action, q), expected)


def test_a_config_written_before_the_field_builds_no_scroll_input() -> None:
    data = json.loads(make_config("tiny").to_json())
    del data["tokenizer"]["scroll_skip_px"]
    config = DeltaIrisConfig.from_json(json.dumps(data))
    assert config.tokenizer.scroll_skip_px == 0 and build_components(config).tokenizer.scroll_skip is None
