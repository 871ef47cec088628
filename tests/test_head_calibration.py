"""The readout undoes the training's event weighting: at the optimum of the weighted CE, the calibrated heads
give the data's true reward mean and end probability, the raw ones inflated odds."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from deltasim.config import WorldModelConfig
from deltasim.models import reward_readout
from deltasim.models.two_hot import TwoHot, symexp, symlog


def _fit(loss_fn, classes: int, steps: int = 1500) -> torch.Tensor:
    logits = torch.zeros(classes, requires_grad=True)
    opt = torch.optim.Adam([logits], lr=0.05)
    for _ in range(steps):
        opt.zero_grad()
        loss_fn(logits).backward()
        opt.step()
    return logits.detach()


@pytest.mark.parametrize("head", ["two_hot", "sign"])
def test_reward_readout_at_the_weighted_optimum_is_the_true_mean(head: str) -> None:
    config = WorldModelConfig(reward_head=head, reward_event_weight=4.0)
    two_hot = TwoHot(config.reward_bins, *config.reward_range)
    classes = reward_readout.reward_head_size(config)
    rewards, probs = torch.tensor([0.0, 1.0, -1.0]), torch.tensor([0.85, 0.10, 0.05])  # mean 0.05
    # the two-hot readout is symexp of the mean in symlog space (the paper's), the sign one the plain mean
    truth = float(symexp((probs * symlog(rewards)).sum())) if head == "two_hot" else 0.05
    weights = torch.tensor([1.0, 4.0, 4.0])  # the training's weighting of nonzero rewards

    def weighted_ce(logits):  # the expected weighted CE over the reward distribution
        ce = reward_readout.reward_cross_entropy(config, two_hot, logits.expand(3, classes), rewards)
        return (probs * weights * ce).sum() / (probs * weights).sum()

    logits = _fit(weighted_ce, classes)
    calibrated = float(reward_readout.expected_rewards(config, two_hot, logits))
    assert calibrated == pytest.approx(truth, rel=0.1)
    raw = WorldModelConfig(reward_head=head)  # weight 1: no correction, the inflated odds show
    assert float(reward_readout.expected_rewards(raw, two_hot, logits)) > 2 * truth
    assert torch.equal(reward_readout.calibrated_reward_logits(raw, two_hot, logits), logits)  # a no-op at weight 1


def test_end_readout_at_the_weighted_optimum_is_the_true_probability() -> None:
    config = WorldModelConfig(end_event_weight=4.0)
    p_end = 0.02

    def weighted_ce(logits):
        log_p = F.log_softmax(logits, -1)
        return -((1 - p_end) * log_p[0] + 4.0 * p_end * log_p[1]) / (1 - p_end + 4.0 * p_end)

    logits = _fit(weighted_ce, 2)
    assert float(logits.softmax(-1)[1]) == pytest.approx(4 * p_end / (4 * p_end + 1 - p_end), abs=0.005)
    calibrated = reward_readout.calibrated_end_logits(config, logits).softmax(-1)[1]
    assert float(calibrated) == pytest.approx(p_end, abs=0.003)
    draws = reward_readout.imagined_terminations(config, logits.expand(20000, 2),
                                                 torch.Generator().manual_seed(0))
    assert draws.dtype == torch.bool and float(draws.float().mean()) == pytest.approx(p_end, abs=0.006)


def test_imagined_gain_floor_zeroes_unconfident_gains_only() -> None:
    """A positive imagined reward below the floor is paid as 0; confident gains and every loss are kept."""
    config = WorldModelConfig(imagined_gain_floor=0.3)
    two_hot = TwoHot(config.reward_bins, *config.reward_range)
    targets = torch.tensor([0.1, 0.25, 0.8, 1.0, -0.2, 0.0])
    logits = torch.log(two_hot.encode(targets) + 1e-9)  # each row's mass on its reward's two buckets
    means = reward_readout.expected_rewards(config, two_hot, logits)
    assert torch.allclose(means, targets, atol=1e-3)  # the constructed heads mean what they say
    paid = reward_readout.imagined_rewards(config, two_hot, logits)
    assert torch.equal(paid[:2], torch.zeros(2))
    assert torch.allclose(paid[2:], means[2:])
    config.imagined_gain_floor = 0.0  # the paper's readout: the mean, unchanged
    assert torch.allclose(reward_readout.imagined_rewards(config, two_hot, logits), means)
    sign = WorldModelConfig(reward_head="sign", imagined_gain_floor=0.5)  # sampled sign classes are +-1 or 0
    sampled = reward_readout.imagined_rewards(sign, two_hot, torch.tensor([[0.0, 0.0, 30.0], [30.0, 0.0, 0.0]]))
    assert sampled.tolist() == [1.0, -1.0]


def test_gain_floor_is_validated_and_overridable_in_the_dream(tiny_ckpt) -> None:
    from deltasim.dream.registration import make_dream_vector_env
    from deltasim.models.world_model import WorldModel

    with pytest.raises(ValueError, match="imagined_gain_floor"):
        WorldModel(WorldModelConfig(imagined_gain_floor=-0.1))
    env = make_dream_vector_env(tiny_ckpt, num_envs=1, gain_floor=0.4)
    assert env.dream.world_model.config.imagined_gain_floor == 0.4
    with pytest.raises(ValueError, match="imagined_gain_floor"):
        make_dream_vector_env(tiny_ckpt, num_envs=1, gain_floor=float("nan"))
