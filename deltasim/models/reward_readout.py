"""How the world model's reward and termination heads are read (reward head: `WorldModelConfig.reward_head`).

`two_hot` (Crafter): `reward_bins` logits, a categorical over buckets evenly spaced in symlog(reward)
(`two_hot.TwoHot`); trained with two-hot soft targets, and an imagined reward is the distribution's mean.
`sign` (Atari, rewards clipped to their sign): 3 logits for the classes sign(r) + 1 = 0, 1, 2; trained
with a hard-label CE, and an imagined reward is a class sampled from the head minus 1, in {-1, 0, 1}.
The `WorldModel` methods of the same names delegate here.

Prior correction. Training weighs the CE `reward_event_weight` times at nonzero rewards and `end_event_weight`
times at episode ends (class balance for rare events). The weighted optimum multiplies those classes' odds by
the weight, so the heads over-predict: on held-out Crafter (session-6 world model, real frames,
`benchmarks/head_diagnostics.py`) the raw heads' positive rewards summed to 1.3x the real ones, the negative
ones to 1.5x and P(end) to 2.2x the deaths. Every readout here first subtracts log(weight) from the event
classes' logits (the reward buckets other than the one at 0, the sign classes -1 and +1, the end class),
which restores calibrated odds (there: 0.84x, 0.89x and 1.19x) and is a no-op for the paper's weights of 1.
Event-balanced batches (`SamplerConfig.event_fraction`) shift the odds of the unlock and end heads the same way,
by how much more often they show each kind (`WorldModelConfig.unlock_prior_shift`, `end_prior_shift`, written by
`deltasim.training.event_prior`); the readouts subtract those shifts too.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from einops import rearrange

from deltasim.config import WorldModelConfig
from deltasim.models.pay_input import REST_THRESHOLD
from deltasim.models.sampling import sample_categorical
from deltasim.models.two_hot import TwoHot, symexp

SIGN_VALUES = (-1.0, 0.0, 1.0)
"""Reward of each class of the `sign` head."""


def reward_head_size(config: WorldModelConfig) -> int:
    """Number of logits of the reward head: `reward_bins` (two_hot) or 3 (sign)."""
    return config.reward_bins if config.reward_head == "two_hot" else len(SIGN_VALUES)


def reward_cross_entropy(
    config: WorldModelConfig, two_hot: TwoHot, logits: torch.Tensor, rewards: torch.Tensor
) -> torch.Tensor:
    """Per-position CE of the reward head: logits (..., C), rewards (...) -> (...).

    two_hot: soft two-hot targets of the rewards; sign: the class sign(r) + 1.
    """
    if config.reward_head == "two_hot":
        return two_hot.cross_entropy(logits, rewards.float())
    classes = (torch.sign(rewards) + 1).long()  # (...)
    ce = F.cross_entropy(rearrange(logits.float(), "... c -> (...) c"), classes.flatten(), reduction="none")
    return ce.reshape(rewards.shape)


def calibrated_reward_logits(config: WorldModelConfig, two_hot: TwoHot, logits: torch.Tensor) -> torch.Tensor:
    """Reward logits (..., C) with the training's event weighting undone: log(reward_event_weight) subtracted
    from every class but the zero-reward one (the two-hot bucket nearest 0, class 1 of the sign head)."""
    logits = logits.float()
    if config.reward_event_weight == 1.0:
        return logits
    zero = int(two_hot.bins.abs().argmin()) if config.reward_head == "two_hot" else 1
    shift = torch.full((logits.shape[-1],), math.log(config.reward_event_weight), device=logits.device)
    shift[zero] = 0.0
    return logits - shift


def calibrated_end_logits(config: WorldModelConfig, logits: torch.Tensor) -> torch.Tensor:
    """Termination logits (..., 2) with the training's `end_event_weight` and `end_prior_shift` undone (both off
    the end class)."""
    logits = logits.float()
    shift = math.log(config.end_event_weight) + config.end_prior_shift
    if shift == 0.0:
        return logits
    return logits - torch.tensor([0.0, shift], device=logits.device)


def calibrated_unlock_logits(config: WorldModelConfig, logits: torch.Tensor) -> torch.Tensor:
    """Unlock logits (..., A) with the event-balanced batches' prior undone (`unlock_prior_shift` subtracted)."""
    logits = logits.float()
    if not config.unlock_prior_shift:
        return logits
    if len(config.unlock_prior_shift) != logits.shape[-1]:
        raise ValueError(f"unlock_prior_shift has {len(config.unlock_prior_shift)} values, the unlock head "
                         f"{logits.shape[-1]} logits")
    return logits - torch.tensor(config.unlock_prior_shift, dtype=logits.dtype, device=logits.device)


def expected_rewards(config: WorldModelConfig, two_hot: TwoHot, logits: torch.Tensor) -> torch.Tensor:
    """The mean reward under the (calibrated) head, logits (..., C) -> (...): symexp of the two-hot mean
    (two_hot), or E[class] - 1 (sign)."""
    logits = calibrated_reward_logits(config, two_hot, logits)
    if config.reward_head == "two_hot":
        return two_hot.decode(logits)
    values = torch.tensor(SIGN_VALUES, device=logits.device)  # (3,)
    return (F.softmax(logits, dim=-1) * values).sum(-1)


def imagined_rewards(
    config: WorldModelConfig,
    two_hot: TwoHot,
    logits: torch.Tensor,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Rewards of imagined steps, logits (..., C) -> (...) float: the two-hot mean (two_hot), or a class
    sampled from the head (with `generator`) minus 1 (sign); positive ones below `imagined_gain_floor` -> 0."""
    if config.reward_head == "two_hot":
        rewards = expected_rewards(config, two_hot, logits)
    else:
        rewards = sample_categorical(calibrated_reward_logits(config, two_hot, logits), generator).float() - 1.0
    return gain_floored(config, rewards)


def gain_floored(config: WorldModelConfig, rewards: torch.Tensor) -> torch.Tensor:
    """`rewards` with the positive ones below `imagined_gain_floor` paid as 0."""
    floor = config.imagined_gain_floor
    if floor > 0:
        rewards = rewards.masked_fill((rewards > 0) & (rewards < floor), 0.0)
    return rewards


def imagined_rest_signs(
    config: WorldModelConfig,
    two_hot: TwoHot,
    logits: torch.Tensor,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Rewards of imagined steps drawn by sign (`frames_given_pay` models, whose Δ-tokens are drawn given the sign):
    logits (..., C) -> (rewards (...) float, signs (...) int64 in {-1, 0, 1}).

    two_hot: the head's calibrated buckets are split by value (below -0.05, within, above +0.05); a group is drawn
    by its probability and the reward is symexp of the group's mean bucket (0 for the middle group, which is the
    bucket at 0 alone at the default spacing), so its expectation is about the head's mean. sign: the class sampled
    as `imagined_rewards` does. Positive rewards below `imagined_gain_floor` -> 0 (their sign kept)."""
    logits = calibrated_reward_logits(config, two_hot, logits)
    if config.reward_head == "sign":
        signs = sample_categorical(logits, generator) - 1
        rewards = signs.float()
    else:
        bins = two_hot.bins.to(logits.device)  # (C,)
        values = symexp(bins)
        group = (values > REST_THRESHOLD).long() - (values < -REST_THRESHOLD).long()  # (C,) in {-1, 0, 1}
        probs = F.softmax(logits, dim=-1)  # (..., C)
        members = F.one_hot(group + 1, 3).to(probs.dtype)  # (C, 3)
        mass = probs @ members  # (..., 3)
        signs = sample_categorical(mass.clamp_min(1e-30).log(), generator) - 1  # (...)
        weight = probs * (group == signs.unsqueeze(-1)).to(probs.dtype)  # (..., C): the drawn group's buckets
        mean_bin = (weight * bins).sum(-1) / weight.sum(-1).clamp_min(1e-30)
        rewards = torch.where(signs == 0, torch.zeros_like(mean_bin), symexp(mean_bin))
    return gain_floored(config, rewards), signs


def imagined_terminations(config: WorldModelConfig, logits: torch.Tensor,
                          generator: torch.Generator | None = None) -> torch.Tensor:
    """Terminations of imagined steps, logits (..., 2) -> (...) bool, sampled from the calibrated head."""
    return sample_categorical(calibrated_end_logits(config, logits), generator).bool()


def imagined_events(config: WorldModelConfig, logits: torch.Tensor, draws: torch.Tensor) -> torch.Tensor:
    """What the unlock head says the imagined step did, before the episode's unlocked set masks it: each
    achievement with probability sigmoid(calibrated logit), compared with the uniforms `draws` (..., A) -> (..., A)
    bool (with `unlock_targets="every"`, a raise of its count; `imagined_unlocks` pays those still locked)."""
    return draws < torch.sigmoid(calibrated_unlock_logits(config, logits))


def imagined_unlocks(config: WorldModelConfig, logits: torch.Tensor, unlocked: torch.Tensor,
                     generator: torch.Generator | None = None, draws: torch.Tensor | None = None) -> torch.Tensor:
    """Unlocks of imagined steps (achievement memory): each achievement not in `unlocked` (..., A) bool is
    unlocked with probability sigmoid(calibrated logit) (..., A); one already unlocked never is. -> (..., A)
    bool. `draws`: the uniforms (..., A) to compare with, drawn earlier (else drawn here from `generator`)."""
    if draws is None:
        draws = torch.rand(logits.shape, generator=generator, device=logits.device)
    return imagined_events(config, logits, draws) & ~unlocked
