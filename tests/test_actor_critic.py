"""The LSTM actor-critic: heads and init, explicit state, masked burn-in, Polyak target, the REINFORCE loss,
and learning a rewarded action through `rollout_loss` on a scripted tensor env."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from deltasim.config import ConvNetConfig
from deltasim.models.actor_critic import (
    ActorCritic,
    ActorCriticConfig,
    actor_critic_preset,
    frames_from_uint8,
    make_target_network,
    polyak_update,
)
from deltasim.models.conv import FrameEncoder
from deltasim.training.actor_critic_loss import actor_critic_losses, rollout_loss
from deltasim.training.returns import lambda_returns


def _tiny(**overrides: object) -> ActorCriticConfig:
    base = ActorCriticConfig(
        encoder=ConvNetConfig(channels=4, norm_groups=4), encoder_latent_dim=2, lstm_dim=32
    )
    return dataclasses.replace(base, **overrides)


def _frames(b: int, seed: int = 0) -> torch.Tensor:
    return torch.rand(b, 3, 64, 64, generator=torch.Generator().manual_seed(seed))


def test_paper_network_shapes_and_sizes() -> None:
    config = actor_critic_preset("paper")
    net = ActorCritic(config)
    assert net.feature_dim == 1024 and net.lstm.hidden_size == 512
    assert net.actor.out_features == 17 and net.critic.out_features == 255
    cnn = sum(p.numel() for p in FrameEncoder(3, 16, ConvNetConfig(channels=32)).parameters())
    assert sum(p.numel() for p in net.encoder.parameters()) == cnn
    assert sum(p.numel() for p in net.lstm.parameters()) == 4 * 512 * (1024 + 512 + 2)
    cpu = ActorCritic(actor_critic_preset("cpu"))
    assert cpu.feature_dim == 1024 and cpu.lstm.hidden_size == 256


def test_forward_zero_init_critic_gives_zero_values() -> None:
    torch.manual_seed(0)
    net = ActorCritic(_tiny())
    out = net(_frames(5), net.initial_state(5))
    assert out.logits.shape == (5, 17) and out.value_logits.shape == (5, 255) and out.value.shape == (5,)
    assert out.state.hx.shape == (5, 32) and out.state.cx.shape == (5, 32)
    assert torch.all(out.value_logits == 0)
    torch.testing.assert_close(out.value, torch.zeros(5))
    probs = torch.softmax(out.value_logits, -1)
    torch.testing.assert_close(probs, torch.full_like(probs, 1 / 255))
    assert out.logits.std() > 0  # the actor is not zero-initialised
    scalar = ActorCritic(_tiny(critic="scalar"))
    out = scalar(_frames(2), scalar.initial_state(2))
    assert out.value_logits.shape == (2, 1) and torch.all(out.value == 0)


def test_bad_inputs_are_rejected() -> None:
    net = ActorCritic(_tiny())
    with pytest.raises(ValueError, match="frames_from_uint8"):
        net(torch.zeros(2, 3, 64, 64, dtype=torch.uint8), net.initial_state(2))
    with pytest.raises(ValueError, match=r"\(B, 3, 64, 64\)"):
        net(torch.zeros(2, 64, 64, 3), net.initial_state(2))
    with pytest.raises(ValueError, match="state has 3 rows"):
        net(_frames(2), net.initial_state(3))
    with pytest.raises(ValueError, match="critic"):
        ActorCritic(_tiny(critic="mse"))
    obs = np.random.default_rng(0).integers(0, 256, (2, 64, 64, 3), dtype=np.uint8)
    frames = frames_from_uint8(obs)
    assert frames.shape == (2, 3, 64, 64) and frames.max() <= 1.0
    assert frames[1, 2, 5, 7].item() == pytest.approx(obs[1, 5, 7, 2] / 255)


def test_state_carries_memory_and_reset_rows() -> None:
    torch.manual_seed(0)
    net = ActorCritic(_tiny())
    frames = _frames(3)
    s1 = net(frames, net.initial_state(3)).state
    fresh = net(frames, net.initial_state(3)).logits
    remembered = net(frames, s1).logits
    assert not torch.allclose(fresh, remembered)  # the LSTM state changes the output
    reset = net.reset_rows(s1, torch.tensor([False, True, False]))
    assert torch.all(reset.hx[1] == 0) and torch.all(reset.cx[1] == 0)
    assert torch.equal(reset.hx[[0, 2]], s1.hx[[0, 2]]) and torch.equal(reset.cx[[0, 2]], s1.cx[[0, 2]])
    torch.testing.assert_close(net(frames, reset).logits[1], fresh[1])


def test_burn_in_ignores_padded_frames() -> None:
    torch.manual_seed(0)
    net = ActorCritic(_tiny())
    real = _frames(4, seed=1).reshape(2, 2, 3, 64, 64)  # (B=2, n=2) real frames
    # Row 0 is left-padded with one zero frame (mask False); row 1 has a masked frame in the middle.
    frames = torch.stack(
        [
            torch.stack([torch.zeros(3, 64, 64), real[0, 0], real[0, 1]]),
            torch.stack([real[1, 0], real[0, 0], real[1, 1]]),
        ]
    )  # (2, 3, 3, 64, 64)
    mask = torch.tensor([[False, True, True], [True, False, True]])
    state = net.burn_in(frames, mask, net.initial_state(2))
    expected = net.burn_in(real, None, net.initial_state(2))
    torch.testing.assert_close(state.hx, expected.hx, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(state.cx, expected.cx, rtol=1e-5, atol=1e-6)
    # Unmasked zero frames do change the state (what the reference does by feeding padding unmasked).
    unmasked = net.burn_in(frames, None, net.initial_state(2))
    assert not torch.allclose(unmasked.hx, expected.hx)
    # Burn-in equals stepping forward frame by frame, and carries no gradient.
    step = net.initial_state(2)
    for i in range(2):
        step = net(real[:, i], step).state
    torch.testing.assert_close(expected.hx, step.hx, rtol=1e-5, atol=1e-6)
    assert not expected.hx.requires_grad
    # A fully masked row keeps its incoming state.
    start = net(real[:, 0], net.initial_state(2)).state.detach()
    kept = net.burn_in(frames, torch.tensor([[False] * 3, [True] * 3]), start)
    assert torch.equal(kept.hx[0], start.hx[0]) and not torch.equal(kept.hx[1], start.hx[1])


def test_target_network_and_polyak_numerics() -> None:
    torch.manual_seed(0)
    online = ActorCritic(_tiny())
    target = make_target_network(online)
    assert all(not p.requires_grad for p in target.parameters())
    assert all(p.requires_grad for p in online.parameters())
    before = [p.clone() for p in target.parameters()]
    with torch.no_grad():
        for p in online.parameters():
            p.add_(torch.randn_like(p))  # the copy is independent of the online net
    assert all(torch.equal(b, p) for b, p in zip(before, target.parameters(), strict=True))
    polyak_update(target, online, tau=0.995)
    for b, t, o in zip(before, target.parameters(), online.parameters(), strict=True):
        torch.testing.assert_close(t, 0.995 * b + 0.005 * o, rtol=1e-6, atol=1e-7)
    polyak_update(target, online, tau=0.0)
    assert all(torch.equal(t, o) for t, o in zip(target.parameters(), online.parameters(), strict=True))
    with pytest.raises(ValueError, match="tau"):
        polyak_update(target, online, tau=1.5)


def test_act_greedy_sampled_and_epsilon() -> None:
    torch.manual_seed(0)
    net = ActorCritic(_tiny())
    with torch.no_grad():
        net.actor.bias.zero_()
        net.actor.bias[5] = 50.0  # makes action 5 overwhelmingly likely
    frames, state = _frames(64), net.initial_state(64)
    greedy, new_state = net.act(frames, state, greedy=True)
    assert greedy.dtype == torch.int64 and torch.all(greedy == 5) and new_state.hx.shape == (64, 32)
    sampled, _ = net.act(frames, state, generator=torch.Generator().manual_seed(0))
    assert torch.all(sampled == 5)
    hot, _ = net.act(frames, state, temperature=1e4, generator=torch.Generator().manual_seed(0))
    assert len(hot.unique()) > 8  # high temperature flattens the policy
    explore, _ = net.act(frames, state, epsilon=1.0, greedy=True, generator=torch.Generator().manual_seed(0))
    assert len(explore.unique()) > 8 and explore.min() >= 0 and explore.max() < 17
    with pytest.raises(ValueError, match="epsilon"):
        net.act(frames, state, epsilon=2.0)


def test_losses_match_hand_computation_and_ignore_masked_steps() -> None:
    config = _tiny(gamma=0.9, lam=0.8, entropy_weight=0.1)
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(2, 3, 17, generator=g, requires_grad=True)
    value_logits = torch.randn(2, 3, 255, generator=g, requires_grad=True)
    actions = torch.tensor([[3, 1, 0], [2, 2, 16]])
    rewards = torch.tensor([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    ends = torch.tensor([[False, True, False], [False, False, False]])
    target_values = torch.tensor([[0.5, 1.0, 2.0, 4.0], [0.5, 1.0, 2.0, 4.0]])
    losses = actor_critic_losses(logits, actions, value_logits, target_values, rewards, ends, config)

    returns = torch.tensor([[2.62, 2.0, 6.6], [6.30064, 7.112, 6.6]])  # see test_returns
    mask = torch.tensor([[1.0, 1.0, 0.0], [1.0, 1.0, 1.0]])
    logp = torch.log_softmax(logits.detach(), -1)
    adv = returns - target_values[:, :-1]
    policy = (-(logp.gather(-1, actions[..., None])[..., 0]) * adv * mask).sum() / 5
    codec = ActorCritic(config).two_hot
    ce = -(codec.encode(returns) * torch.log_softmax(value_logits.detach(), -1)).sum(-1)
    entropy = (-(logp.exp() * logp).sum(-1) * mask).sum() / 5
    torch.testing.assert_close(losses.policy, policy, rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(losses.value, (ce * mask).sum() / 5, rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(losses.entropy, -0.1 * entropy, rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(losses.total, losses.policy + losses.value + losses.entropy)
    assert losses.metrics["return_mean"] == pytest.approx((returns * mask).sum().item() / 5, rel=1e-4)
    assert losses.metrics["imagined_steps_per_rollout"] == pytest.approx(2.5)
    assert losses.metrics["imagined_end_fraction"] == pytest.approx(0.5)

    losses.total.backward()
    assert torch.all(logits.grad[0, 2] == 0) and torch.all(value_logits.grad[0, 2] == 0)  # after the end
    assert logits.grad[1, 2].abs().sum() > 0
    # The advantage is detached: the policy gradient on the taken action has the advantage's sign.
    assert logits.grad[1, 0, 2] < 0 and adv[1, 0] > 0


def test_zero_init_critic_value_loss_is_log_bins() -> None:
    net = ActorCritic(_tiny())
    b, h = 3, 4
    out = net(_frames(b), net.initial_state(b))
    value_logits = out.value_logits[:, None].expand(b, h, 255)  # all zeros: uniform
    losses = actor_critic_losses(
        out.logits[:, None].expand(b, h, 17),
        torch.zeros(b, h, dtype=torch.long),
        value_logits,
        torch.randn(b, h + 1),
        torch.randn(b, h),
        torch.zeros(b, h, dtype=torch.bool),
        net.config,
    )
    assert losses.value.item() == pytest.approx(math.log(255), rel=1e-5)
    scalar = _tiny(critic="scalar", gamma=0.5, lam=1.0)
    rewards = torch.tensor([[1.0, 1.0]])
    lo = actor_critic_losses(
        torch.zeros(1, 2, 17),
        torch.zeros(1, 2, dtype=torch.long),
        torch.zeros(1, 2, 1),
        torch.zeros(1, 3),
        rewards,
        torch.zeros(1, 2, dtype=torch.bool),
        scalar,
    )
    g = lambda_returns(rewards, torch.zeros(1, 2, dtype=torch.bool), torch.zeros(1, 3), 0.5, 1.0)
    assert lo.value.item() == pytest.approx((g**2).mean().item())  # MSE against G = [1.5, 1]
    with pytest.raises(ValueError, match="value_logits must be"):
        actor_critic_losses(
            torch.zeros(1, 2, 17),
            torch.zeros(1, 2, dtype=torch.long),
            torch.zeros(1, 2, 255),
            torch.zeros(1, 3),
            rewards,
            torch.zeros(1, 2, dtype=torch.bool),
            scalar,
        )


class _ScriptedEnv:
    """Reward 1 for action 3, else 0; frames brighten with the step; even rows end at step 2."""

    def __init__(self, batch_size: int) -> None:
        self.batch_size = batch_size
        self.base = _frames(1, seed=7).expand(batch_size, -1, -1, -1)
        self.t = 0

    def reset(self) -> torch.Tensor:
        self.t = 0
        return self.base * 0.5

    def step(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        assert actions.shape == (self.batch_size,) and actions.dtype == torch.int64
        self.t += 1
        ends = torch.zeros(self.batch_size, dtype=torch.bool)
        if self.t == 3:
            ends[::2] = True
        return (self.base * (0.5 + 0.1 * self.t)).clamp(0, 1), (actions == 3).float(), ends


def test_rollout_loss_gradients_flow_through_time_only_into_online() -> None:
    torch.manual_seed(0)
    net = ActorCritic(_tiny())
    target = make_target_network(net)
    env = _ScriptedEnv(4)
    losses = rollout_loss(
        net, target, env.reset(), env.step, 4, net.config, generator=torch.Generator().manual_seed(1)
    )
    assert losses.total.requires_grad and env.t == 4
    assert set(losses.metrics) >= {"return_mean", "advantage_mean", "entropy", "imagined_reward_per_step"}
    assert all(math.isfinite(v) for v in losses.metrics.values())
    assert losses.metrics["imagined_end_fraction"] == pytest.approx(0.5)
    losses.total.backward()
    assert net.encoder.net[0].weight.grad.abs().sum() > 0
    assert net.lstm.weight_hh.grad.abs().sum() > 0  # recurrent weights: gradient through time
    assert net.critic.weight.grad.abs().sum() > 0
    assert all(p.grad is None for p in target.parameters())
    with pytest.raises(ValueError, match="step_fn at step 0"):
        rollout_loss(net, target, env.reset(), lambda a: (env.base[:2], a.float(), a > 0), 2, net.config)


def test_learns_the_rewarded_action() -> None:
    torch.manual_seed(0)
    config = _tiny(lr=1e-3)
    net = ActorCritic(config)
    target = make_target_network(net)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.lr)
    env = _ScriptedEnv(8)
    generator = torch.Generator().manual_seed(0)

    def prob_of_action_3() -> float:
        with torch.no_grad():
            return torch.softmax(net(env.reset(), net.initial_state(8)).logits, -1)[:, 3].mean().item()

    assert prob_of_action_3() < 0.15
    for _ in range(120):
        losses = rollout_loss(net, target, env.reset(), env.step, 4, config, generator=generator)
        optimizer.zero_grad(set_to_none=True)
        losses.total.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), config.grad_clip)
        polyak_update(target, net, config.tau)
        optimizer.step()
    assert prob_of_action_3() > 0.5  # random is 1/17
    assert losses.metrics["imagined_reward_per_step"] > 0.4
