"""Open-loop decoder training (each transition decoded from the previous decoded frame) and the cool-down
learning-rate schedule."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from deltasim.config import OptimConfig, make_config
from deltasim.models.open_loop_decoding import open_loop_reconstruct
from deltasim.models.tokenizer import DeltaTokenizer, quantize_pixels
from deltasim.training.component_trainer import ComponentTrainer


def tokenizer(open_loop: bool) -> DeltaTokenizer:
    torch.manual_seed(0)
    config = dataclasses.replace(make_config("tiny").tokenizer, open_loop_fraction=1.0 if open_loop else 0.0)
    return DeltaTokenizer(config).eval()


def segments(b: int = 3, t: int = 4, seed: int = 0):
    gen = torch.Generator().manual_seed(seed)
    return torch.rand(b, t, 3, 64, 64, generator=gen), torch.randint(17, (b, t), generator=gen)


@torch.no_grad()
def test_open_loop_chains_decoded_frames_and_restarts_after_padding() -> None:
    tok = tokenizer(open_loop=True)
    frames, actions = segments()
    mask = torch.ones(3, 4, dtype=torch.bool)
    mask[1, 0] = False  # segment 1 starts with padding: its first real transition is 1 -> 2
    enc, recon, target = open_loop_reconstruct(tok, frames, actions, mask)
    valid = mask[:, :-1] & mask[:, 1:]
    assert recon.shape == target.shape == (int(valid.sum()), 3, 64, 64)
    torch.testing.assert_close(target, frames[:, 1:][valid])
    q = torch.zeros(3, 3, *enc.q.shape[1:])
    q[valid] = enc.q
    # By hand: segment 0 decodes step 0 from the real frame, then each step from the last decoded frame.
    expected, prev = [], frames[0, 0:1]
    for s in range(3):
        out = tok.decode(prev, actions[0, s : s + 1], q[0, s : s + 1])
        expected.append(out)
        prev = quantize_pixels(out)
    # (batch composition changes the last float bits, which may flip a pixel's rounding: a loose tolerance)
    torch.testing.assert_close(recon[:3], torch.cat(expected), atol=1e-2, rtol=0)
    # Segment 1 restarts from its first real frame (index 1) after the padding.
    first = tok.decode(frames[1, 1:2], actions[1, 1:2], q[1, 1:2])
    torch.testing.assert_close(recon[3:4], first, atol=1e-4, rtol=0)
    # Teacher forcing would decode step 1 of segment 0 from the real frame: a different output.
    teacher = tok.decode(frames[0, 1:2], actions[0, 1:2], q[0, 1:2])
    assert (teacher - recon[1:2]).abs().max() > 0.05


def test_open_loop_loss_trains_encoder_and_decoder() -> None:
    tok = tokenizer(open_loop=True).train()
    frames, actions = segments(seed=1)
    losses = tok.compute_loss(frames, actions, torch.ones(3, 4, dtype=torch.bool))
    losses.total.backward()
    for part in (tok.encoder, tok.decoder, tok.frame_cnn):
        grads = [p.grad for p in part.parameters() if p.grad is not None]
        assert grads and all(torch.isfinite(g).all() for g in grads)
        assert sum(float(g.abs().sum()) for g in grads) > 0
    assert losses.metrics["num_samples"] == 9.0


def test_open_loop_off_is_the_teacher_forced_loss() -> None:
    frames, actions = segments(seed=2)
    mask = torch.ones(3, 4, dtype=torch.bool)
    teacher = tokenizer(open_loop=False).compute_loss(frames, actions, mask)
    chained = tokenizer(open_loop=True).compute_loss(frames, actions, mask)
    prev, action, target = frames[:, :-1].flatten(0, 1), actions[:, :-1].flatten(), frames[:, 1:].flatten(0, 1)
    tok = tokenizer(open_loop=False)
    with torch.no_grad():
        by_hand = ((tok.decode(prev, action, tok.encode(prev, action, target).q) - target) ** 2).mean()
    torch.testing.assert_close(teacher.metrics["mse"], float(by_hand), rtol=1e-4, atol=1e-6)
    assert abs(chained.metrics["mse"] - teacher.metrics["mse"]) > 1e-6


def test_learning_rate_warms_up_holds_then_cools_down_to_zero() -> None:
    config = OptimConfig(lr=1.0, warmup_steps=10, cooldown_fraction=0.25)
    trainer = ComponentTrainer(torch.nn.Linear(2, 2), config, torch.device("cpu"), bf16=False)
    rates = []
    for step in range(100):
        trainer.steps = step
        rates.append(trainer.learning_rate())
    assert rates[0] == pytest.approx(0.1) and rates[9] == pytest.approx(1.0)  # no cool-down without a total
    trainer.total_steps = 100
    rates = []
    for step in range(100):
        trainer.steps = step
        rates.append(trainer.learning_rate())
    assert rates[0] == pytest.approx(0.1) and rates[50] == rates[75] == pytest.approx(1.0)
    assert all(a > b for a, b in zip(rates[75:], rates[76:], strict=False))  # falls over the last 25
    assert rates[99] == pytest.approx(1 / 25)


@torch.no_grad()
def test_fraction_splits_the_batch_into_chained_and_teacher_forced_segments() -> None:
    tok = tokenizer(open_loop=True)
    frames, actions = segments(b=4, t=3, seed=3)
    mask = torch.ones(4, 3, dtype=torch.bool)
    enc, recon, _ = open_loop_reconstruct(tok, frames, actions, mask, fraction=0.5)
    recon = recon.reshape(4, 2, 3, 64, 64)
    q = enc.q.reshape(4, 2, *enc.q.shape[1:])
    teacher = tok.decode(frames[:, 1], actions[:, 1], q[:, 1])  # step 1 from the real frame 1
    torch.testing.assert_close(recon[2:, 1], teacher[2:], atol=1e-4, rtol=0)  # segments 2, 3: teacher forced
    assert (recon[:2, 1] - teacher[:2]).abs().amax(dim=(1, 2, 3)).min() > 0.05  # segments 0, 1: chained
    with pytest.raises(ValueError, match="fraction"):
        open_loop_reconstruct(tok, frames, actions, mask, fraction=1.5)
