"""lambda-returns against hand-computed values and their lambda = 1 / lambda = 0 limits; first-end masks."""

from __future__ import annotations

import pytest
import torch

from deltasim.training.returns import lambda_returns, mask_through_first_end


def test_hand_computed_with_termination_in_the_middle() -> None:
    gamma, lam = 0.9, 0.8
    rewards = torch.tensor([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    ends = torch.tensor([[False, True, False], [False, False, False]])
    values = torch.tensor([[0.5, 1.0, 2.0, 4.0], [0.5, 1.0, 2.0, 4.0]])
    # Row 0: G2 = 3 + .9 * (.2 * 4 + .8 * 4) = 6.6; G1 = 2 (ends); G0 = 1 + .9 * (.2 * 1 + .8 * 2) = 2.62.
    # Row 1: G2 = 6.6; G1 = 2 + .9 * (.2 * 2 + .8 * 6.6) = 7.112; G0 = 1 + .9 * (.2 * 1 + .8 * 7.112) = 6.30064.
    expected = torch.tensor([[2.62, 2.0, 6.6], [6.30064, 7.112, 6.6]])
    torch.testing.assert_close(lambda_returns(rewards, ends, values, gamma, lam), expected)


def _random_case(seed: int, b: int = 6, h: int = 7) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    rewards = torch.randn(b, h, generator=g, dtype=torch.float64)
    ends = torch.rand(b, h, generator=g) < 0.2
    values = torch.randn(b, h + 1, generator=g, dtype=torch.float64)
    return rewards, ends, values


def test_lambda_one_is_monte_carlo() -> None:
    rewards, ends, values = _random_case(0)
    gamma = 0.95
    b, h = rewards.shape
    expected = torch.zeros(b, h, dtype=torch.float64)
    for i in range(b):
        for t in range(h):
            total, discount = 0.0, 1.0
            for k in range(t, h):
                total += discount * rewards[i, k].item()
                if ends[i, k]:
                    break
                discount *= gamma
            else:
                total += discount * values[i, h].item()  # bootstrap only when no end was hit
            expected[i, t] = total
    got = lambda_returns(rewards, ends, values, gamma, 1.0)
    torch.testing.assert_close(got, expected.float(), rtol=1e-5, atol=1e-5)


def test_lambda_zero_is_td0() -> None:
    rewards, ends, values = _random_case(1)
    gamma = 0.9
    expected = rewards + gamma * (~ends).double() * values[:, 1:]
    got = lambda_returns(rewards, ends, values, gamma, 0.0)
    torch.testing.assert_close(got, expected.float(), rtol=1e-5, atol=1e-5)


def test_last_step_bootstraps_on_final_value() -> None:
    rewards = torch.zeros(1, 1)
    values = torch.tensor([[0.0, 10.0]])
    got = lambda_returns(rewards, torch.zeros(1, 1, dtype=torch.bool), values, 0.5, 0.3)
    assert got.item() == pytest.approx(5.0)  # (1 - lam) * V + lam * G_H, both the bootstrap
    got_end = lambda_returns(rewards + 1, torch.ones(1, 1, dtype=torch.bool), values, 0.5, 0.3)
    assert got_end.item() == pytest.approx(1.0)


def test_returns_reject_bad_shapes() -> None:
    rewards, ends, values = _random_case(2, b=2, h=3)
    with pytest.raises(ValueError, match="values must be"):
        lambda_returns(rewards, ends, values[:, :-1], 0.9, 0.9)
    with pytest.raises(ValueError, match="ends must be"):
        lambda_returns(rewards, ends[:, :2], values, 0.9, 0.9)
    with pytest.raises(ValueError, match="gamma"):
        lambda_returns(rewards, ends, values, 1.5, 0.9)


def test_mask_through_first_end() -> None:
    ends = torch.tensor(
        [
            [0, 0, 0, 0, 0],  # no end: all steps
            [1, 0, 0, 0, 0],  # end at 0: only step 0
            [0, 0, 1, 0, 0],  # end in the middle: through it
            [0, 1, 0, 1, 0],  # two ends: through the first
            [0, 0, 0, 0, 1],  # end at the last step
        ],
        dtype=torch.bool,
    )
    expected = torch.tensor(
        [
            [1, 1, 1, 1, 1],
            [1, 0, 0, 0, 0],
            [1, 1, 1, 0, 0],
            [1, 1, 0, 0, 0],
            [1, 1, 1, 1, 1],
        ],
        dtype=torch.bool,
    )
    mask = mask_through_first_end(ends)
    assert mask.dtype == torch.bool
    assert torch.equal(mask, expected)
    with pytest.raises(ValueError, match="ends must be"):
        mask_through_first_end(ends[0])
