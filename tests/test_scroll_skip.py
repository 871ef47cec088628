"""Beyond the paper: the decoder can copy the previous frame scrolled one step each way, through masked gates
(`TokenizerConfig.scroll_skip_px`, `deltasim.models.scroll_gates`), so a view that scrolls when the player moves
can be copied, not redrawn."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.config import DeltaIrisConfig, make_config
from deltasim.models.build import build_components
from deltasim.models.scroll_gates import scroll_masks, scrolled_copies
from deltasim.models.tokenizer import DeltaTokenizer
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


def test_the_masks_are_where_crafter_really_scrolls() -> None:
    """In the real game, after a move that scrolls the view, the previous frame moved one tile the other way is
    the next frame on its direction's mask (up to the daylight changing by a step); off the mask it is not."""
    import crafter

    masks = scroll_masks(7, (0, 49, 0, 63), (21, 28, 28, 35))  # the config's defaults
    env = crafter.Env(size=(64, 64), seed=3)
    prev = torch.from_numpy(env.reset()).permute(2, 0, 1).float() / 255.0
    checked = set()
    for action in [1] * 4 + [2] * 4 + [3] * 4 + [4] * 4 + [1, 3, 2, 4] * 6:  # left, right, up, down
        obs, *_ = env.step(action)
        nxt = torch.from_numpy(obs).permute(2, 0, 1).float() / 255.0
        d = action - 1  # moving left moves the view's content right, ...
        moved = scrolled_copies(prev[None], 7)[0, 3 * d : 3 * d + 3]
        if (moved - nxt).abs()[:, masks[d]].max() < 4 / 255:  # it scrolled
            checked.add(d)
            assert (moved - nxt).abs().amax(0)[~masks[d]].max() > 0.1  # the new strip and the player's tile
            assert (prev - nxt).abs()[:, masks[d]].max() > 0.2  # a real change, not a still view
        prev = nxt
    assert checked == {0, 1, 2, 3}, f"the view scrolled only in directions {checked}"


def test_scroll_gates_start_off_and_train() -> None:
    torch.manual_seed(0)
    plain = build_components(tiny()).tokenizer.eval()
    config = tiny(7)
    scrolled = build_components(config).tokenizer
    own = scrolled.state_dict()
    new = sorted(set(own) - set(plain.state_dict()))
    assert all(k.startswith("scroll_gates.") for k in new) and "scroll_gates.masks" not in new  # not saved
    scrolled.load_state_dict({**plain.state_dict(), **{k: own[k] for k in new}})
    gen = torch.Generator().manual_seed(1)
    prev, action = torch.rand(4, 3, 64, 64, generator=gen), torch.randint(17, (4,), generator=gen)
    q = torch.randn(4, plain.tokens_per_frame, plain.token_dim, generator=gen)
    gates = scrolled.scroll_gates
    with torch.no_grad():
        torch.testing.assert_close(scrolled.eval().decode(prev, action, q), plain.decode(prev, action, q))
        gates.tokens[2].bias[1] = 1.0 / gates.token_gain  # the per-frame gate "left" fully open: the scroll on its mask
        out, decoded = scrolled.decode(prev, action, q), plain.decode(prev, action, q)
        mask = gates.masks[1].bool()
        moved = scrolled_copies(prev, 7)[:, 3:6]  # the frame moved left
        torch.testing.assert_close(out[:, :, mask], moved[:, :, mask])  # the scrolled frame, exactly
        torch.testing.assert_close(out[:, :, ~mask], decoded[:, :, ~mask])  # the decoder's, off the mask
        gates.tokens[2].bias.zero_()
        gates.pixel.bias[1] = 1.0 / gates.pixel_gain  # the per-pixel term open everywhere: masked the same way
        torch.testing.assert_close(scrolled.decode(prev, action, q), out)
        gates.pixel.bias.zero_()
    scrolled.train()
    scrolled.decode(prev, action, q).square().mean().backward()
    for term in (gates.pixel.weight, gates.tokens[2].weight):  # zero weights, but a gradient: they can learn
        assert term.grad.abs().sum() > 0
    assert gates.action.weight.grad[action].abs().sum() > 0


def test_scroll_skip_needs_the_unet_decoder_and_a_sane_shift() -> None:
    with pytest.raises(ValueError, match="scroll_skip_px needs decoder='unet'"):
        DeltaTokenizer(tiny(7, decoder="paper").tokenizer)
    for bad in (-1, 64):
        with pytest.raises(ValueError, match="scroll_skip_px must be in"):
            DeltaTokenizer(tiny(bad).tokenizer)
    with pytest.raises(ValueError, match="scroll_gains must be"):
        DeltaTokenizer(tiny(7, scroll_gains=(10.0, 100.0)).tokenizer)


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
    gates = tok.scroll_gates
    assert gates.pixel.weight.abs().sum() == 0 and gates.tokens[2].weight.abs().sum() == 0
    gen = torch.Generator().manual_seed(2)
    prev, action = torch.rand(3, 3, 64, 64, generator=gen), torch.randint(17, (3,), generator=gen)
    q = torch.randn(3, tok.tokens_per_frame, tok.token_dim, generator=gen)
    with torch.no_grad():
        torch.testing.assert_close(tok.decode(prev, action, q), source.tokenizer.eval().decode(prev, action, q))
        for term in (gates.pixel.weight, gates.action.weight, gates.tokens[2].weight):  # as after training
            term.normal_()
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
    for name in ("scroll_skip_px", "scroll_region", "scroll_still_box", "scroll_still_gate", "scroll_target_gate",
                 "scroll_gains"):
        del data["tokenizer"][name]
    config = DeltaIrisConfig.from_json(json.dumps(data))
    assert config.tokenizer.scroll_skip_px == 0 and build_components(config).tokenizer.scroll_gates is None


def test_the_still_gate_copies_the_previous_frame_and_needs_the_scroll_gates() -> None:
    torch.manual_seed(0)
    plain = build_components(tiny()).tokenizer.eval()
    still = build_components(tiny(7, scroll_still_gate=True)).tokenizer
    own = still.state_dict()
    still.load_state_dict({**plain.state_dict(), **{k: v for k, v in own.items() if k.startswith("scroll_gates.")}})
    gates = still.eval().scroll_gates
    assert gates.pixel.weight.shape[0] == 5 and gates.masks.shape[0] == 5
    gen = torch.Generator().manual_seed(3)
    prev, action = torch.rand(2, 3, 64, 64, generator=gen), torch.randint(17, (2,), generator=gen)
    q = torch.randn(2, plain.tokens_per_frame, plain.token_dim, generator=gen)
    with torch.no_grad():
        torch.testing.assert_close(still.decode(prev, action, q), plain.decode(prev, action, q))  # off at init
        gates.action.weight[:, 4] = 0.5 / gates.action_gain  # half open for every action: halfway to the previous frame everywhere
        torch.testing.assert_close(still.decode(prev, action, q), (plain.decode(prev, action, q) + prev) / 2)
    with pytest.raises(ValueError, match="scroll_still_gate needs scroll_skip_px"):
        DeltaTokenizer(tiny(0, scroll_still_gate=True).tokenizer)


def test_the_target_term_reads_the_tiles_next_to_the_player() -> None:
    """The target term (whether the move happens: is the tile walked to free) scales the per-action term by what
    the previous frame's four tiles next to the player show, and reads nothing else; it starts at zero and gets
    a gradient."""
    torch.manual_seed(0)
    tok = build_components(tiny(7, scroll_target_gate=True)).tokenizer.eval()
    gates = tok.scroll_gates
    gen = torch.Generator().manual_seed(4)
    prev, action = torch.rand(2, 3, 64, 64, generator=gen), torch.randint(17, (2,), generator=gen)
    q = torch.randn(2, tok.tokens_per_frame, tok.token_dim, generator=gen)
    features = torch.randn(2, tok.decoder.feature_width, 64, 64, generator=gen)
    decoded = torch.rand(2, 3, 64, 64, generator=gen)
    assert gates.gates(prev, features, action, q).abs().max() == 0  # zero at init
    with torch.no_grad():
        gates.action.weight.normal_()
        plain = gates.gates(prev, features, action, q)
        gates.target[2].weight.normal_()
        before = gates.gates(prev, features, action, q)
        assert (before - plain).abs().max() > 1e-3
        elsewhere = prev.clone()
        elsewhere[:, :, 0:14, 0:14] = 0.0  # far from the player
        torch.testing.assert_close(gates.gates(elsewhere, features, action, q), before)
        left_tile = prev.clone()
        left_tile[:, :, 21:28, 21:28] = 0.0  # the tile a move left walks to
        assert (gates.gates(left_tile, features, action, q) - before).abs().max() > 1e-3
    gates.zero_()
    with torch.no_grad():
        gates.action.weight.fill_(0.1)  # the factor learns once the per-action term has opened
    tok.train()
    out = gates(decoded, prev, features, action, q)
    (out - prev).square().mean().backward()
    assert gates.target[2].weight.grad.abs().sum() > 0


def test_the_gains_are_saved_with_the_checkpoint_and_decide_the_decoding(tmp_path) -> None:
    """Gate weights decode only with the gains they were trained with: a file saved with other gains loads back
    with them (not the defaults), and the same weights under the default gains decode differently."""
    torch.manual_seed(0)
    config = tiny(7, scroll_still_gate=True, scroll_gains=(1.0, 5.0, 1.0, 2.0))
    components = build_components(config)
    tok = components.tokenizer.eval()
    gates = tok.scroll_gates
    assert (gates.pixel_gain, gates.action_gain, gates.token_gain, gates.target_gain) == (1.0, 5.0, 1.0, 2.0)
    gen = torch.Generator().manual_seed(5)
    prev, action = torch.rand(2, 3, 64, 64, generator=gen), torch.randint(17, (2,), generator=gen)
    q = torch.randn(2, tok.tokens_per_frame, tok.token_dim, generator=gen)
    with torch.no_grad():
        gates.action.weight[:, 4] = 0.1  # the still gate 5 x 0.1 = half open under these gains
        expected = tok.decode(prev, action, q)
    saved = save_checkpoint(tmp_path / "gains.safetensors", config, components.modules())
    loaded = load_checkpoint(saved)
    assert tuple(loaded.config.tokenizer.scroll_gains) == (1.0, 5.0, 1.0, 2.0)
    again = build_components(loaded.config).tokenizer.eval()
    default = build_components(tiny(7, scroll_still_gate=True)).tokenizer.eval()
    loaded.load_into("tokenizer", again)
    default.load_state_dict(tok.state_dict())
    with torch.no_grad():
        torch.testing.assert_close(again.decode(prev, action, q), expected)
        assert (default.decode(prev, action, q) - expected).abs().max() > 0.05  # gate 100 x 0.1: not the same
