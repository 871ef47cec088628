"""REINFORCE with a target-critic baseline, a two-hot (or scalar) value loss and an entropy bonus, computed
from an imagined trajectory (facts sheet 4.2, step 7).

`actor_critic_losses` works on a finished trajectory; `rollout_loss` produces that trajectory by rolling the
online network (with gradient through time) and the target network (no gradient) through any batched,
tensor-based environment step -- in practice the dream env's tensor mode. No gradient flows through the
environment: frames, rewards and ends are detached.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F

from deltasim.models.actor_critic import ActorCritic, ActorCriticConfig, LSTMState
from deltasim.models.sampling import sample_categorical
from deltasim.models.two_hot import TwoHot
from deltasim.training.returns import lambda_returns, mask_through_first_end

StepFn = Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor, torch.Tensor]]
"""actions (B,) int64 -> (next_frames (B, 3, 64, 64) float in [0, 1], rewards (B,), ends (B,) bool)."""


@dataclass
class ActorCriticLosses:
    """Losses (scalars; `total` carries the gradient) and logged metrics of one actor-critic update."""

    total: torch.Tensor
    """policy + value + entropy."""
    policy: torch.Tensor
    """Mean over masked steps of -log pi(a_t) * (G_t - V_tgt(s_t))."""
    value: torch.Tensor
    """Mean over masked steps of CE(critic logits, two_hot(symlog G_t)), or (V(s_t) - G_t)^2 for `scalar`."""
    entropy: torch.Tensor
    """-entropy_weight * mean over masked steps of H[pi(. | s_t)]."""
    metrics: dict[str, float] = field(default_factory=dict)
    """Plain floats for logging (returns, advantages, entropy, imagined rewards, ...)."""


def _masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return (x * mask).sum() / mask.sum().clamp(min=1)


def actor_critic_losses(
    logits: torch.Tensor,
    actions: torch.Tensor,
    value_logits: torch.Tensor,
    target_values: torch.Tensor,
    rewards: torch.Tensor,
    ends: torch.Tensor,
    config: ActorCriticConfig,
    two_hot: TwoHot | None = None,
) -> ActorCriticLosses:
    """Losses of one imagined batch.

    logits (B, H, A) and value_logits (B, H, 255 | 1) from the online net (with gradient); actions (B, H) int;
    target_values (B, H + 1) decoded target-critic values of s_0..s_H (s_H is the bootstrap); rewards (B, H);
    ends (B, H) bool. Returns and advantages use the target values and carry no gradient.
    """
    if logits.ndim != 3:
        raise ValueError(f"actor_critic_losses: logits must be (B, H, A), got {tuple(logits.shape)}")
    b, h, _ = logits.shape
    for name, x in (("actions", actions), ("rewards", rewards), ("ends", ends)):
        if x.shape != (b, h):
            raise ValueError(f"actor_critic_losses: {name} must be (B, H) = ({b}, {h}), got {tuple(x.shape)}")
    out_dim = config.value_bins if config.critic == "two_hot" else 1
    if value_logits.shape != (b, h, out_dim):
        raise ValueError(
            f"actor_critic_losses: value_logits must be ({b}, {h}, {out_dim}) for critic={config.critic!r}, "
            f"got {tuple(value_logits.shape)}"
        )
    if target_values.shape != (b, h + 1):
        raise ValueError(
            f"actor_critic_losses: target_values must be (B, H + 1) = ({b}, {h + 1}), "
            f"got {tuple(target_values.shape)}"
        )
    with torch.no_grad():
        target_values = target_values.detach().float()
        rewards, ends = rewards.detach().float(), ends.detach().bool()
        returns = lambda_returns(rewards, ends, target_values, config.gamma, config.lam)  # (B, H)
        mask = mask_through_first_end(ends).float()  # (B, H)
        advantages = returns - target_values[:, :-1]  # (B, H)

    log_probs = F.log_softmax(logits.float(), dim=-1)  # (B, H, A)
    log_pi_a = log_probs.gather(-1, actions.long().unsqueeze(-1)).squeeze(-1)  # (B, H)
    entropy = -(log_probs.exp() * log_probs).sum(-1)  # (B, H)

    policy_loss = _masked_mean(-log_pi_a * advantages, mask)
    if config.critic == "two_hot":
        if two_hot is None:
            two_hot = TwoHot(config.value_bins, *config.value_range).to(logits.device)
        value_loss = _masked_mean(two_hot.cross_entropy(value_logits, returns), mask)
    else:
        value_loss = _masked_mean((value_logits.float().squeeze(-1) - returns) ** 2, mask)
    mean_entropy = _masked_mean(entropy, mask)
    entropy_loss = -config.entropy_weight * mean_entropy
    total = policy_loss + value_loss + entropy_loss

    with torch.no_grad():
        stats = {
            "loss_total": total,
            "loss_policy": policy_loss,
            "loss_value": value_loss,
            "loss_entropy": entropy_loss,
            "entropy": mean_entropy,
            "return_mean": _masked_mean(returns, mask),
            "advantage_mean": _masked_mean(advantages, mask),
            "advantage_abs_mean": _masked_mean(advantages.abs(), mask),
            "target_value_mean": _masked_mean(target_values[:, :-1], mask),
            "imagined_reward_per_step": _masked_mean(rewards, mask),
            "imagined_end_fraction": ends.any(dim=1).float().mean(),
            "imagined_steps_per_rollout": mask.sum(dim=1).mean(),
        }
        values = torch.stack([v.detach().float() for v in stats.values()]).tolist()  # one device sync
    return ActorCriticLosses(
        total, policy_loss, value_loss, entropy_loss, dict(zip(stats, values, strict=True))
    )


def rollout_loss(
    online: ActorCritic,
    target: ActorCritic,
    first_frames: torch.Tensor,
    step_fn: StepFn,
    horizon: int,
    config: ActorCriticConfig,
    online_state: LSTMState | None = None,
    target_state: LSTMState | None = None,
    generator: torch.Generator | None = None,
    unlocked_fn: Callable[[], torch.Tensor] | None = None,
) -> ActorCriticLosses:
    """Imagine `horizon` steps from first_frames (B, 3, 64, 64) and return the losses.

    `unlocked_fn()`, called before each read of a frame, gives the achievements (B, A) each row's episode has
    unlocked so far, for nets that read them (`ActorCriticConfig.unlocked_input`).

    At each step the online net (with gradient) reads the current frame and samples an action at temperature
    1; the target net (no gradient) reads the same frame for the baseline; `step_fn(actions)` gives the next
    frames, rewards and ends. The target then reads the final frame for the bootstrap value. The states are
    the burned-in LSTM states (zero when None). Call `polyak_update` and the optimizer step afterwards.
    """
    if horizon < 1:
        raise ValueError(f"rollout_loss: horizon must be >= 1, got {horizon}")
    b = first_frames.shape[0]
    online_state = online.initial_state(b) if online_state is None else online_state
    target_state = target.initial_state(b) if target_state is None else target_state
    frames = first_frames.detach()
    logits, value_logits, actions, rewards, ends, target_values = [], [], [], [], [], []
    def unlocked_now() -> torch.Tensor | None:
        return None if unlocked_fn is None else unlocked_fn().detach()

    for t in range(horizon):
        unlocked = unlocked_now()  # (B, A) | None
        out = online(frames, online_state, unlocked)
        online_state = out.state
        with torch.no_grad():
            tgt = target(frames, target_state, unlocked)
            target_state = tgt.state
        action = sample_categorical(out.logits, generator)  # (B,)
        next_frames, reward, end = step_fn(action)
        if next_frames.shape != first_frames.shape or reward.shape != (b,) or end.shape != (b,):
            raise ValueError(
                f"rollout_loss: step_fn at step {t} returned frames {tuple(next_frames.shape)}, rewards "
                f"{tuple(reward.shape)}, ends {tuple(end.shape)}; expected {tuple(first_frames.shape)}, ({b},), ({b},)"
            )
        logits.append(out.logits)
        value_logits.append(out.value_logits)
        actions.append(action)
        target_values.append(tgt.value)
        rewards.append(reward.detach().float().to(frames.device))
        ends.append(end.detach().bool().to(frames.device))
        frames = next_frames.detach()
    with torch.no_grad():
        target_values.append(target(frames, target_state, unlocked_now()).value)  # bootstrap V_tgt(s_H)
    return actor_critic_losses(
        torch.stack(logits, dim=1),  # (B, H, A)
        torch.stack(actions, dim=1),  # (B, H)
        torch.stack(value_logits, dim=1),  # (B, H, 255 | 1)
        torch.stack(target_values, dim=1),  # (B, H + 1)
        torch.stack(rewards, dim=1),  # (B, H)
        torch.stack(ends, dim=1),  # (B, H)
        config,
        two_hot=online.two_hot,
    )
