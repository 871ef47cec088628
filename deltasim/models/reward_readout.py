"""How the world model's reward head is read, for both kinds of head (`WorldModelConfig.reward_head`).

`two_hot` (Crafter): `reward_bins` logits, a categorical over buckets evenly spaced in symlog(reward)
(`two_hot.TwoHot`); trained with two-hot soft targets, and an imagined reward is the distribution's mean.
`sign` (Atari, rewards clipped to their sign): 3 logits for the classes sign(r) + 1 = 0, 1, 2; trained
with a hard-label CE, and an imagined reward is a class sampled from the head minus 1, in {-1, 0, 1}.
The `WorldModel` methods of the same names delegate here.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from einops import rearrange

from deltasim.config import WorldModelConfig
from deltasim.models.sampling import sample_categorical
from deltasim.models.two_hot import TwoHot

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


def expected_rewards(config: WorldModelConfig, two_hot: TwoHot, logits: torch.Tensor) -> torch.Tensor:
    """The mean reward under the head, logits (..., C) -> (...): symexp of the two-hot mean (two_hot), or
    E[class] - 1 (sign)."""
    if config.reward_head == "two_hot":
        return two_hot.decode(logits.float())
    values = torch.tensor(SIGN_VALUES, device=logits.device)  # (3,)
    return (F.softmax(logits.float(), dim=-1) * values).sum(-1)


def imagined_rewards(
    config: WorldModelConfig,
    two_hot: TwoHot,
    logits: torch.Tensor,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Rewards of imagined steps, logits (..., C) -> (...) float: the two-hot mean (two_hot), or a class
    sampled from the head (with `generator`) minus 1 (sign)."""
    if config.reward_head == "two_hot":
        return expected_rewards(config, two_hot, logits)
    return sample_categorical(logits, generator).float() - 1.0
