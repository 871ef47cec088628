"""The fused GroupNorm + SiLU CPU kernel: equal to PyTorch's two ops (values and gradients), used only where it is
allowed."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from deltasim.models.fused_norm import (
    NormSiLUSequential,
    fused_applies,
    fused_group_norm_silu,
    group_norm_silu,
    load_kernel,
)

CL = torch.channels_last


def _float64_reference(norm: nn.GroupNorm, x: torch.Tensor) -> torch.Tensor:
    """silu(group_norm(x)) computed in float64, returned as float32."""
    weight, bias = norm.weight.double(), norm.bias.double()
    out = nn.functional.group_norm(x.double(), norm.num_groups, weight, bias, norm.eps)
    return nn.functional.silu(out).float()


def _norm(groups: int, channels: int, seed: int = 0) -> nn.GroupNorm:
    torch.manual_seed(seed)
    norm = nn.GroupNorm(groups, channels)
    nn.init.normal_(norm.weight)
    nn.init.normal_(norm.bias)
    return norm


def test_the_kernel_builds_here():
    assert load_kernel() is not None  # a compiler and ninja are part of the set-up


@pytest.mark.parametrize(
    ("shape", "groups"),
    [((3, 16, 64, 64), 16), ((2, 32, 16, 16), 16), ((1, 64, 8, 8), 16), ((2, 12, 5, 7), 4), ((4, 8, 3, 3), 1)],
)
def test_fused_equals_group_norm_then_silu(shape, groups):
    norm = _norm(groups, shape[1])
    x = (torch.randn(shape, generator=torch.Generator().manual_seed(1)) * 3 + 1).contiguous(memory_format=CL)
    with torch.no_grad(), fused_group_norm_silu():
        assert fused_applies(norm, x)
        got = group_norm_silu(norm, x)
        expected = _float64_reference(norm, x)
        torch.testing.assert_close(nn.functional.silu(norm(x)), expected, atol=2e-5, rtol=1e-5)  # PyTorch's ops
    assert got.shape == expected.shape and got.is_contiguous(memory_format=CL)
    torch.testing.assert_close(got, expected, atol=2e-5, rtol=1e-5)


def test_fused_is_stable_for_offset_channels_and_extreme_values():
    """Against float64: channels whose mean is far above their spread (flat image regions), where PyTorch's
    own fp32 GroupNorm is off by hundreds here, and values beyond exp's float range on both sides."""
    norm = _norm(4, 16)
    gen = torch.Generator().manual_seed(2)
    offset = (torch.randn(2, 16, 32, 32, generator=gen) * 0.01 + 50.0).contiguous(memory_format=CL)  # mean >> std
    wide = (torch.randn(2, 16, 32, 32, generator=gen) * 300).contiguous(memory_format=CL)
    with torch.no_grad():
        norm.weight.mul_(40)  # normalised values far outside exp's float range on both sides
        for x, atol in ((offset, 0.1), (wide, 1e-3)):  # offset: x itself is only float-exact to 4e-6 of 0.01
            with fused_group_norm_silu():
                got = group_norm_silu(norm, x)
            assert torch.isfinite(got).all()
            torch.testing.assert_close(got, _float64_reference(norm, x), atol=atol, rtol=1e-4)


def test_falls_back_to_pytorch_outside_its_domain():
    norm = _norm(4, 8)
    x = torch.randn(2, 8, 6, 6).contiguous(memory_format=CL)
    expected = nn.functional.silu(norm(x))
    with torch.no_grad():
        assert not fused_applies(norm, x)  # not enabled
        assert torch.equal(group_norm_silu(norm, x), expected)
    with fused_group_norm_silu():
        with torch.no_grad():
            assert not fused_applies(norm, x.detach().contiguous())  # NCHW
            assert not fused_applies(norm, x.detach().double())
            with fused_group_norm_silu(False):
                assert not fused_applies(norm, x.detach())  # nested off
            assert fused_applies(norm, x.detach())  # and restored on


def test_norm_silu_sequential_is_a_plain_sequential_with_a_fast_path():
    layers = [nn.Conv2d(3, 8, 3, padding=1), nn.GroupNorm(4, 8), nn.SiLU(), nn.Conv2d(8, 8, 3, padding=1),
              nn.GroupNorm(2, 8), nn.SiLU()]
    plain = nn.Sequential(*layers)
    fast = NormSiLUSequential(*layers)
    assert list(fast.state_dict()) == list(plain.state_dict())  # checkpoints load into either
    x = torch.randn(2, 3, 16, 16)
    with torch.no_grad():
        expected = plain(x)
        assert torch.equal(fast(x), expected)  # not enabled: PyTorch's ops, bit for bit
        fast.to(memory_format=CL)
        with fused_group_norm_silu():
            got = fast(x.contiguous(memory_format=CL))
    torch.testing.assert_close(got, expected, atol=2e-5, rtol=1e-5)


def _float64_grads(norm: nn.GroupNorm, x: torch.Tensor, grad: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """(dx, dweight, dbias) of sum(grad * silu(group_norm(x))) in float64."""
    xd = x.detach().double().requires_grad_()
    wd, bd = (p.detach().double().requires_grad_() for p in (norm.weight, norm.bias))
    out = nn.functional.silu(nn.functional.group_norm(xd, norm.num_groups, wd, bd, norm.eps))
    return torch.autograd.grad(out, (xd, wd, bd), grad.double())


@pytest.mark.parametrize(
    ("shape", "groups"),
    [((3, 16, 64, 64), 4), ((2, 8, 9, 9), 8), ((2, 12, 5, 7), 3), ((2, 64, 8, 8), 16), ((2, 8, 3, 3), 1)],
)
def test_fused_training_gradients_equal_float64(shape, groups):
    """With autograd on, the kernel's backward gives PyTorch's gradients of x, weight and bias (vs float64)."""
    norm = _norm(groups, shape[1])
    gen = torch.Generator().manual_seed(3)
    x = (torch.randn(shape, generator=gen) * 2 + 0.5).contiguous(memory_format=CL).requires_grad_()
    grad = torch.randn(shape, generator=gen)
    with fused_group_norm_silu():
        assert fused_applies(norm, x)
        out = group_norm_silu(norm, x)
    assert type(out.grad_fn).__name__ == "GroupNormSiLUBackward"  # the kernel's backward, not PyTorch's ops
    torch.testing.assert_close(out, _float64_reference(norm, x), atol=2e-5, rtol=1e-5)
    got = torch.autograd.grad(out, (x, norm.weight, norm.bias), grad)
    assert got[0].is_contiguous(memory_format=CL)
    for mine, expected in zip(got, _float64_grads(norm, x, grad), strict=True):
        torch.testing.assert_close(mine.double(), expected, atol=1e-5 * float(expected.abs().max()), rtol=1e-4)


def test_fused_training_through_a_conv_stack_matches_pytorch():
    """A NormSiLUSequential trained channels_last with the kernel gets PyTorch's NCHW loss and gradients."""
    torch.manual_seed(4)
    layers = [nn.Conv2d(3, 8, 3, padding=1), nn.GroupNorm(4, 8), nn.SiLU(), nn.Conv2d(8, 8, 3, padding=1)]
    net = NormSiLUSequential(*layers)
    x = torch.randn(3, 3, 16, 16)
    plain_loss = net(x).square().mean()
    plain = torch.autograd.grad(plain_loss, list(net.parameters()))
    net.to(memory_format=CL)
    with fused_group_norm_silu():
        fast_loss = net(x).square().mean()
    fast = torch.autograd.grad(fast_loss, list(net.parameters()))
    torch.testing.assert_close(fast_loss, plain_loss, atol=1e-5, rtol=1e-5)
    for a, b in zip(fast, plain, strict=True):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4)
