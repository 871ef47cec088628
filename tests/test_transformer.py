"""Causal transformer and KV cache: cached decoding equals one full causal pass."""

from __future__ import annotations

import pytest
import torch

from deltasim.config import TransformerConfig
from deltasim.models.transformer import Transformer, causal_mask

CONFIG = TransformerConfig(num_layers=2, num_heads=4, embed_dim=32, max_blocks=8)


def make_model() -> Transformer:
    torch.manual_seed(0)
    return Transformer(CONFIG).eval()


def test_causal_mask_slice() -> None:
    mask = causal_mask(3, 2, torch.device("cpu"))  # rows [3, 5), cols [0, 5)
    expected = torch.tensor([[1, 1, 1, 1, 0], [1, 1, 1, 1, 1]], dtype=torch.bool)
    assert torch.equal(mask, expected)
    assert torch.equal(causal_mask(0, 4, torch.device("cpu")), torch.ones(4, 4, dtype=torch.bool).tril())


def test_full_pass_is_causal() -> None:
    model = make_model()
    x = torch.randn(2, 12, 32)
    y = model(x)
    x2 = x.clone()
    x2[:, 7:] = torch.randn(2, 5, 32)
    y2 = model(x2)
    torch.testing.assert_close(y[:, :7], y2[:, :7], rtol=0, atol=1e-6)
    assert not torch.allclose(y[:, 7:], y2[:, 7:])


@pytest.mark.parametrize("chunks", [[1] * 20, [3, 1, 5, 2, 1, 8], [20], [7, 13]])
def test_cache_matches_full_pass(chunks: list[int]) -> None:
    model = make_model()
    x = torch.randn(3, sum(chunks), 32)
    with torch.no_grad():
        full = model(x)
        cache = model.new_cache(3, max_tokens=24, device="cpu")
        outs, start = [], 0
        for n in chunks:
            outs.append(model(x[:, start : start + n], cache))
            start += n
            assert cache.length == start
    torch.testing.assert_close(torch.cat(outs, dim=1), full, rtol=0, atol=1e-5)


def test_cache_reset_and_truncate() -> None:
    model = make_model()
    x = torch.randn(2, 10, 32)
    with torch.no_grad():
        full = model(x)
        cache = model.new_cache(2, max_tokens=10, device="cpu")
        model(torch.randn(2, 6, 32), cache)  # garbage, then forgotten
        cache.reset()
        model(x[:, :4], cache)
        model(torch.randn(2, 3, 32), cache)  # garbage suffix, rolled back
        cache.truncate(4)
        rest = model(x[:, 4:], cache)
    torch.testing.assert_close(rest, full[:, 4:], rtol=0, atol=1e-5)
    with pytest.raises(ValueError, match="truncate"):
        cache.truncate(11)


def test_cache_errors() -> None:
    model = make_model()
    cache = model.new_cache(2, max_tokens=5, device="cpu")
    with torch.no_grad():
        model(torch.randn(2, 4, 32), cache)
        with pytest.raises(ValueError, match="cannot append 2 tokens"):
            model(torch.randn(2, 2, 32), cache)
        with pytest.raises(ValueError, match="batch size 2"):
            model(torch.randn(3, 1, 32), cache)
    assert cache.length == 4
    with pytest.raises(RuntimeError, match="no_grad"):
        model(torch.randn(2, 1, 32), cache)
    with pytest.raises(ValueError, match="embed_dim 30"):
        Transformer(TransformerConfig(num_heads=4, embed_dim=30))
    with pytest.raises(ValueError, match=r"\(B, T, 32\)"):
        model(torch.randn(2, 3, 16))


def test_gradients_flow_without_cache() -> None:
    model = make_model().train()
    x = torch.randn(2, 6, 32, requires_grad=True)
    model(x).square().mean().backward()
    assert x.grad is not None and x.grad.abs().sum() > 0
    assert all(p.grad is not None for p in model.parameters())


def test_init_and_parameter_count() -> None:
    model = Transformer(TransformerConfig())  # paper: 3 layers, E=512
    e = 512
    assert sum(p.numel() for p in model.parameters()) == 3 * (12 * e * e + 13 * e) + 2 * e
    q = model.blocks[0].attn.query
    assert abs(q.weight.std().item() - 0.02) < 1e-3 and torch.all(q.bias == 0)
