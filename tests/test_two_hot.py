"""Two-hot / symlog codec: exact round trips inside the range, clamping outside it."""

from __future__ import annotations

import pytest
import torch

from deltasim.models.two_hot import TwoHot, soft_cross_entropy, symexp, symlog


def test_symlog_symexp_inverse() -> None:
    x = torch.tensor([-1e6, -50.0, -1.0, -0.3, 0.0, 0.3, 1.0, 50.0, 1e6], dtype=torch.float64)
    torch.testing.assert_close(symexp(symlog(x)), x, rtol=1e-12, atol=1e-12)
    assert symlog(torch.tensor(0.0)) == 0.0
    assert torch.all(symlog(x).abs() <= x.abs())


def test_encode_is_two_hot_with_exact_expectation() -> None:
    codec = TwoHot(255, -20.0, 20.0)
    x = torch.tensor([-7.5, -1.0, 0.0, 0.1, 1.0, 3.7, 1000.0])
    targets = codec.encode(x)  # (7, 255)
    assert targets.shape == (7, 255)
    torch.testing.assert_close(targets.sum(-1), torch.ones(7))
    assert torch.all(targets >= 0)
    assert torch.all((targets > 0).sum(-1) <= 2)
    # The non-zero weights sit on neighbouring buckets and their expectation is symlog(x).
    nz = [torch.nonzero(row).flatten() for row in targets]
    assert all(len(i) == 1 or (i[1] - i[0]) == 1 for i in nz)
    torch.testing.assert_close((targets * codec.bins).sum(-1), symlog(x), rtol=0, atol=1e-5)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_round_trip_inside_range(dtype: torch.dtype) -> None:
    codec = TwoHot(255, -20.0, 20.0)
    bins = codec.bins.to(dtype)
    centres = symexp(bins[[1, 50, 127, 128, 200]])  # values exactly on bucket centres
    edges = symexp(bins[[0, -1]])  # the two ends of the range
    mids = symexp((bins[10:12].mean()).reshape(1))  # halfway between two centres
    plain = torch.tensor([-123.4, -1.0, -0.05, 0.0, 0.05, 1.0, 2.0, 17.0, 5000.0], dtype=dtype)
    x = torch.cat([centres, edges, mids, plain]).to(dtype)
    decoded = codec.decode(torch.log(codec.encode(x)))  # log(0) = -inf -> probability 0
    assert decoded.dtype == dtype
    # Relative precision in symlog space is what the codec guarantees.
    atol = 1e-5 if dtype == torch.float32 else 1e-10
    torch.testing.assert_close(symlog(decoded), symlog(x), rtol=0, atol=atol)
    small = x.abs() < 100
    torch.testing.assert_close(decoded[small], x[small], rtol=1e-4, atol=1e-5)


def test_clamping_outside_range() -> None:
    codec = TwoHot(11, -2.0, 2.0)
    x = torch.tensor([-1e6, symexp(torch.tensor(-2.0)).item(), 1e6, symexp(torch.tensor(2.5)).item()])
    targets = codec.encode(x)
    assert targets[0, 0] == 1.0 and targets[1, 0] == pytest.approx(1.0)
    assert targets[2, -1] == 1.0 and targets[3, -1] == 1.0
    decoded = codec.decode(torch.log(targets))
    torch.testing.assert_close(decoded[[0, 2, 3]], symexp(torch.tensor([-2.0, 2.0, 2.0])))


def test_cross_entropy_minimised_by_targets() -> None:
    codec = TwoHot(21, -5.0, 5.0)
    x = torch.tensor([0.3, -2.0, 7.0])
    targets = codec.encode(x)
    log_targets = torch.log(targets.clamp_min(1e-30))
    best = codec.cross_entropy(log_targets, x)  # equals the target entropy
    entropy = -(targets * log_targets).sum(-1)
    torch.testing.assert_close(best, entropy)
    other = codec.cross_entropy(torch.zeros(3, 21), x)
    assert torch.all(other > best)
    with pytest.raises(ValueError, match="logits"):
        codec.cross_entropy(torch.zeros(3, 20), x)
    with pytest.raises(ValueError, match="targets"):
        soft_cross_entropy(torch.zeros(3, 21), torch.zeros(3, 20))


def test_bins_follow_module_but_not_state_dict() -> None:
    codec = TwoHot(255)
    assert "bins" not in codec.state_dict()
    assert codec.to(torch.float64).bins.dtype == torch.float64
    torch.testing.assert_close(codec.bins[1] - codec.bins[0], torch.tensor(40 / 254, dtype=torch.float64))
