"""`deltasim.eval.live_states` on real Crafter worlds and a real tiny checkpoint: copied states hold the context
that leads to them, the reference future's rewards are its unlocks plus health steps, a replay starts from the
copied state (and leaves it untouched), and the dream's replay pays nothing after its own end."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.envs.crafter import ACTION_NAMES
from deltasim.eval.live_states import (
    play_to_snapshots,
    reference_futures,
    replay_in_dream,
    replay_in_game,
    snapshot_contexts,
)
from deltasim.models.actor_critic import ActorCritic
from deltasim.models.build import build_components

STEPS = [8, 16, 24]


@pytest.fixture(scope="module")
def agent_ckpt(crafter_store, tmp_path_factory):
    """A tiny checkpoint with achievement memory (its dream unlocks) and a fresh actor-critic beside it."""
    from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model

    root = tmp_path_factory.mktemp("live")
    wm = train_world_model(WorldModelStageConfig(
        data=crafter_store, out=root / "wm.safetensors", preset="tiny", device="cpu", tokenizer_steps=2,
        world_model_steps=2, eval_every=100, eval_batches=1, eval_rollouts=0, progress=False,
        achievement_memory=True))
    base = load_checkpoint(wm)
    components = build_components(base.config)
    base.load_into("tokenizer", components.tokenizer)
    base.load_into("world_model", components.world_model)
    torch.manual_seed(0)
    modules = {**components.modules(), "actor_critic": ActorCritic(base.config.actor_critic)}
    bank = {k: v for k, v in base.tensors.items() if k.startswith("start_bank.")}
    return load_checkpoint(save_checkpoint(root / "agent.safetensors", base.config, modules, extra_tensors=bank))


@pytest.fixture(scope="module")
def snaps(agent_ckpt):
    return play_to_snapshots(agent_ckpt, 4, STEPS, agent_ckpt.config.actor_critic.burn_in, seed=70_000)


def test_snapshots_hold_the_context_that_leads_to_them(agent_ckpt, snaps) -> None:
    burn_in = agent_ckpt.config.actor_critic.burn_in
    assert len(snaps) == 4 * len(STEPS)  # nobody dies in 24 steps: every world is copied at every step
    assert sorted(s.step for s in snaps) == sorted(STEPS * 4)
    for s in snaps:
        assert s.frames.shape == (burn_in + 1, 64, 64, 3) and s.actions.shape == (burn_in,)
        assert s.unlocked.shape == (burn_in + 1, 22)
        assert np.array_equal(s.env._obs, s.frames[-1])  # the copy is at the context's last frame
        assert np.array_equal(s.unlocked[-1], s.env._info(discount=1.0)["achievements_vector"] > 0)
        assert s.inventory == dict(s.env.crafter_env._player.inventory)
        assert s.rewards.shape == (burn_in,) and s.events.shape == (burn_in, 22)
        first = s.unlocked[1:] & ~s.unlocked[:-1]  # (n, 22) first unlocks inside the context
        assert not (first & ~s.events).any()  # a first unlock is an event
        health = s.rewards - first.sum(-1)  # the rest: multiples of 0.1 (health changes)
        assert np.allclose(np.round(health * 10), health * 10, atol=1e-4)
    assert sum(s.events.sum() for s in snaps) > 0  # the agent does raise counts in 24 steps
    contexts = snapshot_contexts(snaps)
    assert torch.equal(contexts.rewards, torch.as_tensor(np.stack([s.rewards for s in snaps])))
    assert tuple(contexts.frames.shape) == (len(snaps), burn_in + 1, 64, 64, 3)
    short = snapshot_contexts(snaps, last=2)  # the same states from their last 2 transitions
    assert tuple(short.frames.shape) == (len(snaps), 3, 64, 64, 3) and tuple(short.actions.shape) == (len(snaps), 2)
    assert torch.equal(short.frames, contexts.frames[:, -3:]) and torch.equal(short.actions, contexts.actions[:, -2:])
    assert torch.equal(short.unlocked, contexts.unlocked[:, -3:]) and bool(short.mask.all())
    assert torch.equal(short.rewards, contexts.rewards[:, -2:]) and torch.equal(short.events, contexts.events[:, -2:])
    with pytest.raises(ValueError, match="last must be"):
        snapshot_contexts(snaps, last=burn_in + 1)
    limited = play_to_snapshots(agent_ckpt, 2, [10], burn_in, 1, should_copy=lambda k, env, t: t >= 6, limit=3)
    assert len(limited) == 3 and [s.step for s in limited] == [6, 6, 7]


def test_reference_rewards_are_unlocks_plus_health_steps(agent_ckpt, snaps) -> None:
    ref = reference_futures(agent_ckpt, snaps, horizon=10, seed=3)
    assert ref["valid"][:, 0].all()
    health = (ref["rewards"] - ref["unlocks"].sum(-1)) * 10  # Crafter pays +1 per unlock and health change / 10
    assert np.allclose(health, np.round(health), atol=1e-4) and np.abs(health).max() <= 9
    assert (ref["unlocks"].sum(axis=1) <= 1).all()  # an achievement unlocks once per episode
    already = np.stack([s.unlocked[-1] for s in snaps])
    assert not (ref["unlocks"].any(axis=1) & already).any()


def test_a_replay_starts_from_the_copied_state_and_leaves_it_untouched(snaps) -> None:
    # `do` over and over: facing grass, each step finds a sapling with probability 0.1 drawn from the world's
    # generator, so the same draws repeat the unlock steps of a hand-played copy and fresh draws move them.
    actions = np.full((len(snaps), 20), ACTION_NAMES.index("do"))
    played = np.zeros((len(snaps), 20), np.float32)
    for k, snap in enumerate(snaps):
        env = copy.deepcopy(snap.env)
        for t in range(20):
            played[k, t] = env.step(int(actions[k, t]))[1]
    rewards, ends, unlocks = replay_in_game(snaps, actions, None)
    assert sum(np.array_equal(rewards[k], played[k]) for k in range(len(snaps))) >= len(snaps) - 1
    assert (rewards >= 1).any() and np.array_equal(rewards >= 1, unlocks.any(-1))
    assert all(np.array_equal(s.env._obs, s.frames[-1]) for s in snaps)  # the snapshots are not stepped
    again = replay_in_game(snaps, actions, None)
    assert sum(np.array_equal(rewards[k], again[0][k]) for k in range(len(snaps))) >= len(snaps) - 1
    fresh, _, _ = replay_in_game(snaps, actions, reseed=123)
    assert not np.array_equal(fresh, rewards)


def test_the_dream_replay_pays_nothing_after_its_own_end(agent_ckpt, snaps) -> None:
    actions = np.random.default_rng(1).integers(0, 17, size=(len(snaps), 12))
    rewards, ends, unlocks = replay_in_dream(agent_ckpt, snaps, actions, seed=5, batch=5)
    assert rewards.shape == ends.shape == (len(snaps), 12) and unlocks.shape == (len(snaps), 12, 22)
    assert np.isfinite(rewards).all()
    assert (ends.sum(axis=1) <= 1).all() and ends.any() and unlocks.any()
    for k in np.flatnonzero(ends.any(axis=1)):
        end = int(np.argmax(ends[k]))
        assert not rewards[k, end + 1:].any() and not unlocks[k, end + 1:].any()
    full = replay_in_dream(agent_ckpt, snaps, actions, seed=5, batch=5, context=agent_ckpt.config.actor_critic.burn_in)
    assert all(np.array_equal(a, b) for a, b in zip(full, (rewards, ends, unlocks), strict=True))


def test_the_step_hooks_see_every_step_and_its_frame(agent_ckpt, snaps) -> None:
    seen: dict[tuple[int, int], np.ndarray] = {}
    ref = reference_futures(agent_ckpt, snaps, horizon=6, seed=3, on_step=lambda k, t, env, o: seen.update({(k, t): o}))
    assert len(seen) == len(snaps) * 6  # nobody dies within 30 steps of a fresh world
    for o in seen.values():
        assert o.shape == (64, 64, 3) and o.dtype == np.uint8
    # the game replayed with the same draws shows the same frames as the reference for (almost) every state
    game: dict[tuple[int, int], np.ndarray] = {}
    replay_in_game(snaps, ref["actions"], None, on_step=lambda k, t, env, o: game.update({(k, t): env._obs.copy()}))
    assert sum(all(np.array_equal(game[k, t], seen[k, t]) for t in range(6)) for k in range(len(snaps))) >= len(snaps) - 1
    dreamt = np.zeros((len(snaps), 6, 64, 64, 3), np.uint8)

    def keep(rows, t, obs):
        dreamt[rows, t] = obs

    replay_in_dream(agent_ckpt, snaps, ref["actions"], seed=5, batch=5, on_step=keep)
    assert dreamt.reshape(len(snaps), 6, -1).std(-1).min() > 0  # every step of every dream was written
