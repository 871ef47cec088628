"""The factorised EMA quantizer: EMA arithmetic, usage tracking, dead-code revival, straight-through."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F

from deltasim.config import make_config
from deltasim.models.quantizer import Quantizer

VOCAB, DIM = 16, 4


def identity_quantizer(**kwargs) -> Quantizer:
    """token_dim == code_dim with an identity pre-projection, so z = normalise(x)."""
    quantizer = Quantizer(DIM, DIM, VOCAB, **kwargs)
    with torch.no_grad():
        quantizer.pre_quant_proj.weight.copy_(torch.eye(DIM))
        quantizer.pre_quant_proj.bias.zero_()
    return quantizer


def entropy_bits(usage: torch.Tensor) -> float:
    p = usage / usage.sum()
    return float(-(p * torch.log2(p.clamp_min(1e-30))).sum())


def test_init_codebook_normalised_and_usage_uniform() -> None:
    torch.manual_seed(0)
    quantizer = Quantizer(32, DIM, VOCAB)
    assert "codebook" in dict(quantizer.named_buffers())
    assert "codebook" not in dict(quantizer.named_parameters())
    torch.testing.assert_close(quantizer.codebook.norm(dim=1), torch.ones(VOCAB))
    torch.testing.assert_close(quantizer.usage, torch.full((VOCAB,), 1 / VOCAB))
    assert quantizer.usage_entropy() == pytest.approx(math.log2(VOCAB))


def test_ema_update_moves_used_codes_by_one_minus_decay() -> None:
    torch.manual_seed(0)
    decay = 0.9
    quantizer = identity_quantizer(ema_decay=decay, usage_decay=0.98)
    before = quantizer.codebook.clone()
    x = torch.randn(40, DIM)
    out = quantizer(x)  # train mode: one EMA update
    z = F.normalize(x, dim=1)
    ids = (z @ before.t()).argmax(dim=1)
    torch.testing.assert_close(out.ids, ids)
    torch.testing.assert_close(out.z, z)
    used = torch.unique(ids)
    assert 1 < used.numel() < VOCAB  # some codes used, some not
    for code in range(VOCAB):
        if code in used:
            mean = F.normalize(z[ids == code].mean(dim=0), dim=0)
            expected = F.normalize(decay * before[code] + (1 - decay) * mean, dim=0)
        else:
            expected = before[code]  # only shrunk, so the same direction after renormalisation
        torch.testing.assert_close(quantizer.codebook[code], expected, atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(quantizer.codebook.norm(dim=1), torch.ones(VOCAB))
    assert int(quantizer.num_updates) == 1


def test_usage_ema_and_entropy() -> None:
    torch.manual_seed(1)
    quantizer = identity_quantizer(usage_decay=0.98)
    x = torch.randn(50, DIM)
    out = quantizer(x)
    counts = torch.bincount(out.ids, minlength=VOCAB).float()
    expected = 0.98 * torch.full((VOCAB,), 1 / VOCAB) + 0.02 * counts / 50
    torch.testing.assert_close(quantizer.usage, expected)
    assert out.metrics["codebook_entropy"] == pytest.approx(entropy_bits(expected), abs=1e-5)
    assert out.metrics["codewords_revived"] == 0  # entropy ~ log2(V), far above log2(V) - 2


def collapsed_usage(active: int) -> torch.Tensor:
    """Usage concentrated on the first `active` codes (entropy log2(active) bits)."""
    usage = torch.zeros(VOCAB)
    usage[:active] = 1 / active
    return usage


@pytest.mark.parametrize(
    ("active", "window", "num_updates", "revives"),
    [
        (1, 0, 0, True),  # entropy < 1 bit: always allowed
        (3, None, 0, True),  # 1 <= entropy < log2(V) - 2, window unset: allowed
        (3, 0, 0, False),  # Crafter: window 0, only below 1 bit
        (3, 5, 4, True),  # inside the revival window
        (3, 5, 5, False),  # window used up
    ],
)
def test_revival_conditions(active: int, window: int | None, num_updates: int, revives: bool) -> None:
    torch.manual_seed(2)
    quantizer = identity_quantizer(revival_window=window)
    quantizer.usage.copy_(collapsed_usage(active))
    quantizer.num_updates.fill_(num_updates)
    batch = 8
    x = torch.randn(batch, DIM)
    out = quantizer(x)
    ids_counts = torch.bincount(out.ids, minlength=VOCAB).float()
    usage_after_ema = 0.98 * collapsed_usage(active) + 0.02 * ids_counts / batch
    assert entropy_bits(usage_after_ema) < math.log2(VOCAB) - 2
    dead = usage_after_ema < 1 / (10 * VOCAB)
    expected_revived = min(int(dead.sum()), batch) if revives else 0
    assert out.metrics["codewords_revived"] == expected_revived
    changed = (quantizer.usage - usage_after_ema).abs() > 1e-7
    assert int(changed.sum()) == expected_revived
    if revives:
        assert expected_revived > 0
        assert bool(dead[changed].all())  # only dead codes are revived
        torch.testing.assert_close(quantizer.usage[changed], torch.full((expected_revived,), 1 / VOCAB))
        # each revived code is a distinct vector of the batch (drawn without replacement)
        sims = quantizer.codebook[changed] @ out.z.t()  # (revived, batch)
        best = sims.argmax(dim=1)
        torch.testing.assert_close(sims.max(dim=1).values, torch.ones(expected_revived))
        assert best.unique().numel() == expected_revived
    assert int(quantizer.num_updates) == num_updates + 1


def test_no_revival_when_entropy_high() -> None:
    torch.manual_seed(3)
    quantizer = identity_quantizer(revival_window=None)
    usage = torch.full((VOCAB,), 1 / VOCAB)
    usage[0] = 1e-5  # a dead code, but the entropy stays near log2(V)
    quantizer.usage.copy_(usage / usage.sum())
    out = quantizer(torch.randn(8, DIM))
    assert out.metrics["codebook_entropy"] > math.log2(VOCAB) - 2
    assert out.metrics["codewords_revived"] == 0


def test_straight_through_gradient_and_commitment() -> None:
    torch.manual_seed(4)
    quantizer = Quantizer(12, DIM, VOCAB, commitment_weight=0.5)
    x = torch.randn(3, 5, 12, requires_grad=True)
    out = quantizer(x)
    assert out.q.shape == (3, 5, 12) and out.ids.shape == (3, 5) and out.z.shape == (3, 5, DIM)
    out.q.square().sum().backward()
    assert x.grad is not None and x.grad.abs().sum() > 0
    assert quantizer.pre_quant_proj.weight.grad.abs().sum() > 0
    quantizer.eval()
    x.grad = None
    out = quantizer(x)
    # forward value is the code itself; commitment is the weighted squared distance to it
    torch.testing.assert_close(out.q, quantizer.embed_tokens(out.ids))
    code = quantizer.codebook[out.ids]
    torch.testing.assert_close(out.commitment_loss, 0.5 * (out.z - code).pow(2).mean())
    out.commitment_loss.backward()
    assert x.grad.abs().sum() > 0  # the commitment loss pulls the encoder towards its code


def test_no_update_in_eval_mode_or_without_grad() -> None:
    torch.manual_seed(5)
    quantizer = identity_quantizer()
    quantizer.usage.copy_(collapsed_usage(1))  # would trigger revival in train mode
    state = {k: v.clone() for k, v in quantizer.state_dict().items()}
    quantizer.eval()
    quantizer(torch.randn(8, DIM))
    quantizer.train()
    with torch.no_grad():
        quantizer(torch.randn(8, DIM))
    for key, value in quantizer.state_dict().items():
        torch.testing.assert_close(value, state[key], msg=key)


def test_ema_runs_in_fp32_under_bf16_autocast() -> None:
    torch.manual_seed(6)
    quantizer = Quantizer(32, DIM, VOCAB)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        out = quantizer(torch.randn(10, 32))
    assert quantizer.codebook.dtype == torch.float32 and out.z.dtype == torch.float32
    torch.testing.assert_close(quantizer.codebook.norm(dim=1), torch.ones(VOCAB))
    assert int(quantizer.num_updates) == 1


def test_from_config_and_bad_input() -> None:
    config = make_config("tiny").tokenizer
    quantizer = Quantizer.from_config(config, token_dim=256)
    assert quantizer.codebook.shape == (config.vocab_size, config.code_dim)
    assert quantizer.revival_window == config.revival_window
    with pytest.raises(ValueError, match="last dimension 256"):
        quantizer(torch.randn(2, 255))
    with pytest.raises(ValueError, match="ema_decay"):
        Quantizer(4, 4, 4, ema_decay=1.0)
