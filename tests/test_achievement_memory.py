"""Achievement memory: unlock steps recorded by the collector, the bits the sampler derives, the world model's
unlock head and input, and a dream that pays each unlock once per episode."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from deltasim.checkpoint import save_checkpoint
from deltasim.config import make_config
from deltasim.data.episode import Episode
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.data.unlocks import (
    ACHIEVEMENTS,
    NUM_ACHIEVEMENTS,
    health_changes,
    new_unlocks,
    require_unlock_steps,
    segment_bits,
)
from deltasim.dream.imagination import BatchedImagination
from deltasim.dream.starts import StartContexts
from deltasim.models.build import build_components
from deltasim.models.world_model import WorldModel
from deltasim.training.warm_start import load_weights

K = 4
A = NUM_ACHIEVEMENTS


def memory_config(num_achievements: int = A):
    config = make_config("tiny")
    config.world_model.num_achievements = num_achievements
    return config


def tiny_episode(n: int = 12, unlock_steps: dict[str, int] | None = None) -> Episode:
    rng = np.random.default_rng(0)
    rewards = np.zeros(n, np.float32)
    for step in (unlock_steps or {}).values():
        if step < n:
            rewards[step] += 1.0
    return Episode.from_arrays(rng.integers(0, 255, (n, 64, 64, 3)), rng.integers(0, 17, n), rewards,
                               unlock_steps=unlock_steps)


# ---------------------------------------------------------------------------------------- bits
def test_segment_bits_and_new_unlocks() -> None:
    steps = {"collect_wood": 2, "place_plant": 4}
    unlocked, unlocks = segment_bits(steps, start=1, length=5)  # episode steps 1..5
    wood, plant = ACHIEVEMENTS.index("collect_wood"), ACHIEVEMENTS.index("place_plant")
    assert unlocks[:, wood].tolist() == [False, True, False, False, False]  # unlocked by action 2
    assert unlocked[:, wood].tolist() == [False, False, True, True, True]  # known from frame 3 on
    assert unlocks[:, plant].tolist() == [False, False, False, True, False]
    assert unlocked.sum() == 3 + 1 and unlocks.sum() == 2
    before, after = np.zeros(A), np.zeros(A)
    after[wood], before[plant], after[plant] = 1, 1, 2
    assert new_unlocks(before, after) == ["collect_wood"]  # a second plant is no unlock


def test_health_changes_separate_unlocks_from_health() -> None:
    """r = unlocks + health change / 10: an unlock with a 7-point hit (r = 0.3) is not a 3-point gain."""
    rewards = np.array([0.0, -0.2, 1.0 - 0.7, 0.1, 2.0, 1.1], dtype=np.float32)
    steps = {"collect_wood": 2, "place_plant": 4, "wake_up": 4, "eat_cow": 5}
    assert health_changes(rewards, steps).tolist() == [0, -2, -7, 1, 0, 1]
    assert health_changes(rewards, {}).tolist() == [0, -2, 3, 1, 20, 11]  # without the steps it is ambiguous


def test_episode_unlock_steps_round_trip_and_validation(tmp_path) -> None:
    store = EpisodeStore.create(tmp_path / "s", env_id="crafter")
    new = store.put(tiny_episode(unlock_steps={"wake_up": 3}), split="train")
    old = store.put(tiny_episode(), split="train")  # as written before unlock steps existed
    reopened = EpisodeStore.open(tmp_path / "s")
    assert reopened.info(new).unlock_steps == {"wake_up": 3} and reopened.load(new).unlock_steps == {"wake_up": 3}
    assert reopened.info(old).unlock_steps is None
    with pytest.raises(ValueError, match="require|record no unlock"):
        require_unlock_steps(reopened, "train")
    with pytest.raises(ValueError, match="not a Crafter achievement"):
        tiny_episode(unlock_steps={"fly": 1})
    with pytest.raises(ValueError, match="not a step"):
        tiny_episode(n=5, unlock_steps={"wake_up": 5})
    assert tiny_episode(unlock_steps={"wake_up": 3}).slice(2, 6).unlock_steps is None  # no longer from step 0


def test_collector_records_each_first_unlock_on_real_crafter(crafter_store) -> None:
    """Every recorded unlock step carries a reward of about +1, every +1 reward is one, and the recorded set is
    the set of achievements with a nonzero final count."""
    store = EpisodeStore.open(crafter_store)
    require_unlock_steps(store, "train")
    seen = 0
    for i in store.episode_lengths("train")[0]:
        info, episode = store.info(int(i)), store.load(int(i))
        steps = info.unlock_steps
        unlock_rewards = np.zeros(len(episode))
        for step in steps.values():
            unlock_rewards[step] += 1
        # Crafter's reward = unlocks + 0.1 * health change (at most +0.1 a step)
        assert np.all(np.abs(episode.rewards - unlock_rewards) <= 0.9 + 1e-5)
        assert np.all(episode.rewards[unlock_rewards == 0] <= 0.1 + 1e-5)
        if info.complete:
            assert set(steps) == {a for a, c in info.achievements.items() if c > 0}
        seen += len(steps)
    assert seen > 0  # the random policy unlocks something (wake_up, collect_sapling, ...) in 240 steps


def test_sampler_bits_match_the_episode(tmp_path) -> None:
    store = EpisodeStore.create(tmp_path / "s", env_id="crafter")
    store.put(tiny_episode(n=30, unlock_steps={"collect_wood": 4, "wake_up": 20}), split="train")
    batch = SegmentSampler(store, "train", seed=0).sample("world_model", 16, 6)
    assert batch.unlocks_known.all()
    wood = ACHIEVEMENTS.index("collect_wood")
    for b in range(16):
        t = batch.starts[b].item() + np.arange(6)
        real = batch.mask[b].numpy()
        assert (batch.unlocks[b, :, wood].numpy() == ((t == 4) & real)).all()
        assert (batch.unlocked[b, real, wood].numpy() == (t[real] > 4)).all()
        assert (batch.rewards[b][batch.unlocks[b].any(-1)] == 1.0).all()


# ---------------------------------------------------------------------------------------- model
def random_inputs(b: int, t: int, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    return dict(frames=torch.rand(b, t, 3, 64, 64, generator=g), actions=torch.randint(0, 17, (b, t), generator=g),
                tokens=torch.randint(0, 64, (b, t, K), generator=g),
                unlocked=torch.rand(b, t, A, generator=g) < 0.3)


def test_unlocked_bits_feed_the_heads_and_cached_steps_match_full_forward() -> None:
    torch.manual_seed(0)
    model = WorldModel(memory_config().world_model).eval()
    torch.nn.init.normal_(model.unlocked_embedding.weight, std=0.5)
    x = random_inputs(2, 5, seed=1)
    close = dict(rtol=0, atol=1e-5)
    with torch.no_grad():
        full = model(x["frames"], x["actions"], x["tokens"], unlocked=x["unlocked"])
        plain = model(x["frames"], x["actions"], x["tokens"])
        assert full.logits_unlocks.shape == (2, 5, A)
        assert (full.logits_rewards - plain.logits_rewards).abs().max() > 1e-3  # the bits reach the heads
        n = 2
        cache = model.new_cache(2, "cpu")
        model.prime(cache, x["frames"][:, : n + 1], x["actions"][:, :n], x["tokens"][:, :n],
                    unlocked=x["unlocked"][:, :n])
        for t in range(n, 5):
            step = model.step_action(cache, x["actions"][:, t], frames=None if t == n else x["frames"][:, t],
                                     last_tokens=None if t == n else x["tokens"][:, t - 1, K - 1],
                                     unlocked=x["unlocked"][:, t])
            torch.testing.assert_close(step.logits_unlocks, full.logits_unlocks[:, t], **close)
            torch.testing.assert_close(step.logits_rewards, full.logits_rewards[:, t], **close)
            for k in range(1, K):
                model.step_token(cache, x["tokens"][:, t, k - 1])
    with pytest.raises(ValueError, match="unlocked must be"):
        model(x["frames"], x["actions"], x["tokens"], unlocked=x["unlocked"][..., :5])


def test_loss_targets_the_rest_of_the_reward_and_needs_the_bits() -> None:
    torch.manual_seed(0)
    model = WorldModel(memory_config().world_model).eval()  # no dropout: the two losses are comparable
    x = random_inputs(2, 6, seed=2)
    mask = torch.ones(2, 6, dtype=torch.bool)
    terminated = torch.zeros(2, 6, dtype=torch.bool)
    unlocks = torch.zeros(2, 6, A, dtype=torch.bool)
    unlocks[0, 3, 5] = True
    unlocked = torch.zeros(2, 6, A, dtype=torch.bool)
    unlocked[0, 4:, 5] = True
    rewards = unlocks.sum(-1).float()  # +1 from the unlock only: the reward head's target is 0 everywhere
    args = (x["frames"], x["actions"], rewards, terminated, mask, x["tokens"][:, :-1])
    with_unlock = model.compute_loss(*args, unlocked, unlocks)
    no_unlock = model.compute_loss(x["frames"], x["actions"], torch.zeros(2, 6), terminated, mask,
                                   x["tokens"][:, :-1], unlocked, torch.zeros_like(unlocks))
    torch.testing.assert_close(with_unlock.rewards, no_unlock.rewards)  # +1 of an unlock is not the head's
    assert with_unlock.unlocks is not None and with_unlock.unlocks > 0
    assert with_unlock.total > with_unlock.latents + with_unlock.rewards + with_unlock.ends
    with pytest.raises(ValueError, match="achievement memory"):
        model.compute_loss(*args)


def test_warm_start_from_a_model_without_memory_predicts_the_same(tmp_path) -> None:
    plain_config = make_config("tiny")
    torch.manual_seed(0)
    source = build_components(plain_config)
    path = save_checkpoint(tmp_path / "plain.safetensors", plain_config, source.modules())
    config = memory_config()
    target = build_components(config)
    assert load_weights(path, target.modules(), config, ["world_model"]) == ["world_model"]
    x = random_inputs(2, 3, seed=4)
    with torch.no_grad():
        a = source.world_model.eval()(x["frames"], x["actions"], x["tokens"])
        b = target.world_model.eval()(x["frames"], x["actions"], x["tokens"], unlocked=x["unlocked"])
    torch.testing.assert_close(a.logits_rewards, b.logits_rewards)
    torch.testing.assert_close(a.logits_tokens, b.logits_tokens)


# ---------------------------------------------------------------------------------------- dream
def certain_unlock_model(index: int):
    """A tiny model whose reward head pays exactly 0 and whose unlock head unlocks achievement `index` for sure
    (and nothing else)."""
    torch.manual_seed(0)
    components = build_components(memory_config())
    wm = components.world_model
    with torch.no_grad():
        for head in (wm.head_rewards, wm.head_unlocks):
            head[-1].weight.zero_()
            head[-1].bias.zero_()
        wm.head_unlocks[-1].bias.fill_(-40.0)
        wm.head_unlocks[-1].bias[index] = 40.0
        wm.head_ends[-1].weight.zero_()
        wm.head_ends[-1].bias.copy_(torch.tensor([40.0, -40.0]))  # never ends
    return components


def contexts(rows: int, unlocked_index: int | None = None) -> StartContexts:
    g = torch.Generator().manual_seed(0)
    frames = torch.randint(0, 255, (rows, 3, 64, 64, 3), generator=g, dtype=torch.uint8)
    unlocked = torch.zeros(rows, 3, A, dtype=torch.bool)
    if unlocked_index is not None:
        unlocked[:, :, unlocked_index] = True
    return StartContexts(frames, torch.zeros(rows, 2, dtype=torch.long), torch.ones(rows, 3, dtype=torch.bool),
                         unlocked)


def test_the_dream_pays_an_unlock_once_per_episode() -> None:
    index = ACHIEVEMENTS.index("place_plant")
    components = certain_unlock_model(index)
    dream = BatchedImagination(components.tokenizer, components.world_model, 3, torch.device("cpu"))
    g = torch.Generator().manual_seed(0)
    dream.start_rows(np.arange(3), contexts(3))
    paid = []
    for _ in range(12):  # past the tiny context: re-primes keep the bits
        rewards, _ = dream.step(torch.zeros(3, dtype=torch.long), g)
        paid.append(rewards)
    paid = torch.stack(paid)  # (12, 3)
    torch.testing.assert_close(paid[0], torch.ones(3))
    torch.testing.assert_close(paid[1:], torch.zeros(11, 3))
    assert dream.reprimes > 0 and dream.unlocked[:, index].all() and dream.unlocked.sum() == 3
    dream.start_rows(np.array([1]), contexts(1))  # a new episode in row 1 may unlock it again
    rewards, _ = dream.step(torch.zeros(3, dtype=torch.long), g)
    torch.testing.assert_close(rewards, torch.tensor([0.0, 1.0, 0.0]))
    dream.start_rows(np.arange(3), contexts(3, unlocked_index=index))  # unlocked in the real context already
    rewards, _ = dream.step(torch.zeros(3, dtype=torch.long), g)
    torch.testing.assert_close(rewards, torch.zeros(3))


def test_contexts_of_another_width_are_refused() -> None:
    components = certain_unlock_model(0)
    dream = BatchedImagination(components.tokenizer, components.world_model, 1, torch.device("cpu"))
    bad = dataclasses.replace(contexts(1), unlocked=torch.zeros(1, 3, 5, dtype=torch.bool))
    with pytest.raises(ValueError, match="tracks 22 achievements"):
        dream.start_rows(np.arange(1), bad)
    torch.manual_seed(0)
    plain = build_components(make_config("tiny"))  # no memory: contexts' bits are ignored
    dream = BatchedImagination(plain.tokenizer, plain.world_model, 1, torch.device("cpu"))
    dream.start_rows(np.arange(1), contexts(1, unlocked_index=3))
    assert dream.unlocked.shape == (1, 0)


# ---------------------------------------------------------------------------------------- end to end
def test_stage_with_memory_writes_a_checkpoint_whose_dream_tracks_unlocks(crafter_store, tmp_path) -> None:
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from deltasim.checkpoint import load_checkpoint
    from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model

    out = tmp_path / "memory.safetensors"
    stage = WorldModelStageConfig(data=crafter_store, out=out, preset="tiny", device="cpu", tokenizer_steps=2,
                                  world_model_steps=3, eval_every=100, eval_batches=1, eval_rollouts=2,
                                  progress=False, achievement_memory=True, event_fraction=0.5)
    train_world_model(stage)
    ckpt = load_checkpoint(out)
    assert ckpt.config.world_model.num_achievements == A
    assert ckpt.config.sampler.event_fraction == 0.5  # half of each batch centred on the store's unlocks / ends
    from deltasim.data.event_index import EventIndex

    ratios = EventIndex(EpisodeStore.open(crafter_store)).batch_rate_ratios(0.5, ckpt.config.world_model_optim.seq_len)
    shift = ckpt.config.world_model.unlock_prior_shift  # the readout undoes the batches' prior
    assert len(shift) == A and max(shift) > 0
    assert {a for a, v in zip(ACHIEVEMENTS, shift, strict=True) if v > 0} == set(ratios) - {"end"}
    assert ckpt.config.world_model.end_prior_shift == pytest.approx(math.log(ratios.get("end", 1.0)))
    assert ckpt.tensors["start_bank.unlocked"].shape[-1] == A  # the bank's real starts carry their unlocked sets
    env = gym.make("DeltaIris-Crafter-v0", ckpt=out, device="cpu")
    check_env(env.unwrapped)
    envs = gym.make_vec("DeltaIris-Crafter-v0", num_envs=3, ckpt=out, device="cpu")
    envs.reset(seed=0)
    dream = envs.unwrapped.dream
    assert dream.num_achievements == A and dream.unlocked.shape == (3, A)
    for _ in range(10):
        _, rewards, *_ = envs.step(envs.action_space.sample())
        assert np.isfinite(rewards).all()
    envs.close()


def test_stage_refuses_memory_on_a_store_without_unlock_steps(tmp_path) -> None:
    from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model

    store = EpisodeStore.create(tmp_path / "old", env_id="crafter")
    store.put(tiny_episode(n=30), split="train")
    stage = WorldModelStageConfig(data=tmp_path / "old", out=tmp_path / "x.safetensors", preset="tiny",
                                  device="cpu", progress=False, achievement_memory=True)
    with pytest.raises(ValueError, match="record no unlock steps"):
        train_world_model(stage)
