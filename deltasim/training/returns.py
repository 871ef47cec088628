"""lambda-returns and the first-termination mask of imagined trajectories (facts sheet 4.2, steps 5-6).

Conventions for a rollout of H steps from states s_0..s_H: `rewards[:, t]` and `ends[:, t]` are the reward
and termination of the transition s_t -a_t-> s_{t+1}; `values[:, t]` estimates V(s_t), and `values[:, H]`
is the bootstrap value of the state after the last step.
"""

from __future__ import annotations

import torch


def _check_bh(name: str, x: torch.Tensor, b: int, h: int) -> None:
    if x.shape != (b, h):
        raise ValueError(f"{name} must be (B, H) = ({b}, {h}), got {tuple(x.shape)}")


@torch.no_grad()
def lambda_returns(
    rewards: torch.Tensor, ends: torch.Tensor, values: torch.Tensor, gamma: float, lam: float
) -> torch.Tensor:
    """G_t = r_t + (1 - d_t) * gamma * [(1 - lam) * V(s_{t+1}) + lam * G_{t+1}], with G_H = V(s_H).

    rewards (B, H), ends (B, H) bool, values (B, H + 1) -> returns (B, H). No gradient.
    Computed in float32. lam = 1 gives discounted Monte-Carlo returns bootstrapped at s_H; lam = 0 gives
    one-step TD targets.
    """
    if rewards.ndim != 2:
        raise ValueError(f"lambda_returns: rewards must be (B, H), got {tuple(rewards.shape)}")
    b, h = rewards.shape
    _check_bh("lambda_returns: ends", ends, b, h)
    if values.shape != (b, h + 1):
        raise ValueError(
            f"lambda_returns: values must be (B, H + 1) = ({b}, {h + 1}), got {tuple(values.shape)}"
        )
    if not (0.0 <= gamma <= 1.0 and 0.0 <= lam <= 1.0):
        raise ValueError(f"lambda_returns: gamma and lam must be in [0, 1], got gamma={gamma}, lam={lam}")
    rewards, values = rewards.float(), values.float()
    discounts = gamma * (1.0 - ends.float())  # (B, H)
    returns = torch.empty_like(rewards)  # (B, H)
    next_return = values[:, h]  # G_H = V(s_H)
    for t in reversed(range(h)):
        next_return = rewards[:, t] + discounts[:, t] * ((1.0 - lam) * values[:, t + 1] + lam * next_return)
        returns[:, t] = next_return
    return returns


def mask_through_first_end(ends: torch.Tensor) -> torch.Tensor:
    """(B, H) bool: True for the steps up to and including each row's first end; all True without an end."""
    if ends.ndim != 2:
        raise ValueError(f"mask_through_first_end: ends must be (B, H), got {tuple(ends.shape)}")
    ends = ends.long()
    ends_before = ends.cumsum(dim=1) - ends  # (B, H): ends strictly before step t
    return ends_before == 0
