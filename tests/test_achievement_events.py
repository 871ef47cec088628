"""Every achievement event, not only the first unlock: the collector records each step whose action raised an
achievement's count, the store keeps it, the sampler derives `events`, and an unlock head with
`unlock_targets="every"` learns them (the dream still pays only achievements not yet unlocked)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from deltasim.data.episode import Episode
from deltasim.data.event_index import EventIndex
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.data.unlocks import (
    ACHIEVEMENTS,
    NUM_ACHIEVEMENTS,
    counted_events,
    require_event_steps,
    segment_events,
)
from deltasim.models.world_model import WorldModel
from deltasim.training.event_prior import event_prior_shift

A = NUM_ACHIEVEMENTS
WOOD, DRINK = ACHIEVEMENTS.index("collect_wood"), ACHIEVEMENTS.index("collect_drink")


def episode(n: int = 30, events: dict[str, list[int]] | None = None, record: bool = True) -> Episode:
    rng = np.random.default_rng(0)
    events = events or {}
    unlocks = {name: steps[0] for name, steps in events.items()}
    rewards = np.zeros(n, np.float32)
    for step in unlocks.values():
        rewards[step] += 1.0
    return Episode.from_arrays(rng.integers(0, 255, (n, 64, 64, 3)), rng.integers(0, 17, n), rewards,
                               unlock_steps=unlocks if record else None, event_steps=events if record else None)


def test_counted_events_and_segment_events() -> None:
    before, after = np.zeros(A, np.int64), np.zeros(A, np.int64)
    before[DRINK], after[DRINK], after[WOOD] = 3, 4, 1
    assert counted_events(before, after) == ["collect_drink", "collect_wood"]  # a repeat counts, like a first
    events = segment_events({"collect_drink": [2, 5, 9], "collect_wood": [4]}, start=3, length=5)  # steps 3..7
    assert events[:, DRINK].tolist() == [False, False, True, False, False]
    assert events[:, WOOD].tolist() == [False, True, False, False, False]
    assert events.sum() == 2


def test_event_steps_round_trip_and_validation(tmp_path) -> None:
    store = EpisodeStore.create(tmp_path / "s", env_id="crafter")
    new = store.put(episode(events={"collect_drink": [2, 5, 9]}), split="train")
    old = store.put(episode(record=False), split="train")  # as written before event steps existed
    reopened = EpisodeStore.open(tmp_path / "s")
    assert reopened.info(new).event_steps == {"collect_drink": [2, 5, 9]}
    assert reopened.load(new).event_steps == {"collect_drink": [2, 5, 9]}
    assert reopened.info(old).event_steps is None
    with pytest.raises(ValueError, match="record no event steps"):
        require_event_steps(reopened, "train")
    assert episode(events={"collect_drink": [2, 5, 9]}).slice(0, 6).event_steps == {"collect_drink": [2, 5]}
    assert episode(events={"collect_drink": [2, 5, 9]}).slice(1, 6).event_steps is None
    rng = np.random.default_rng(0)
    frames, actions, rewards = rng.integers(0, 255, (10, 64, 64, 3)), np.zeros(10), np.zeros(10)
    for events, unlocks, match in (({"collect_drink": [5, 2]}, {"collect_drink": 5}, "increasing"),
                                   ({"collect_drink": [2, 12]}, {"collect_drink": 2}, "increasing"),
                                   ({"collect_drink": [3, 5]}, {"collect_drink": 2}, "unlock step"),
                                   ({}, {"collect_drink": 2}, "without events"),
                                   ({"fly": [1]}, None, "not a Crafter achievement")):
        with pytest.raises(ValueError, match=match):
            Episode.from_arrays(frames, actions, rewards, unlock_steps=unlocks, event_steps=events)


def test_collector_records_every_event_on_real_crafter(tmp_path) -> None:
    """Each achievement's recorded steps start at its unlock step, and a complete episode records as many steps
    as its final count (Crafter raises a count by one per action). A player that only presses `do` repeats
    whatever its facing tile gives (saplings from grass, wood, drinks) and wakes up more than once."""
    from deltasim.data.collector import Collector
    from deltasim.envs import make_real_vector_env

    store = EpisodeStore.create(tmp_path / "do", env_id="crafter")
    env = make_real_vector_env("crafter", 3, seed=5, length=150)
    Collector(env, store, split="train").collect(lambda obs: np.full(len(obs), 5), num_steps=3 * 160,
                                                 progress=False)  # action 5: do
    env.close()
    require_event_steps(store, "train")
    repeats = 0
    for i in store.episode_lengths("train")[0]:
        info = store.info(int(i))
        assert {name: steps[0] for name, steps in info.event_steps.items()} == info.unlock_steps
        if info.complete:
            assert {n: len(s) for n, s in info.event_steps.items()} == {
                n: c for n, c in info.achievements.items() if c > 0}
        repeats += sum(len(s) - 1 for s in info.event_steps.values())
    assert repeats > 0


def test_sampler_events_match_the_episode(tmp_path) -> None:
    store = EpisodeStore.create(tmp_path / "s", env_id="crafter")
    store.put(episode(events={"collect_drink": [4, 7, 20]}), split="train")
    batch = SegmentSampler(store, "train", seed=0).sample("world_model", 16, 6)
    assert batch.events_known.all()
    for b in range(16):
        t = batch.starts[b].item() + np.arange(6)
        real = batch.mask[b].numpy()
        assert (batch.events[b, :, DRINK].numpy() == (np.isin(t, [4, 7, 20]) & real)).all()
        assert (batch.unlocks[b, :, DRINK].numpy() == ((t == 4) & real)).all()  # the first one only
    assert batch.events.sum() > batch.unlocks.sum()


def unlock_loss(targets: str, events: torch.Tensor | None, unlocks: torch.Tensor, unlocked: torch.Tensor):
    from deltasim.config import make_config

    config = make_config("tiny").world_model
    config.num_achievements, config.unlock_targets = A, targets
    torch.manual_seed(0)
    model = WorldModel(config).eval()
    g = torch.Generator().manual_seed(3)
    b, t = unlocks.shape[:2]
    frames, actions = torch.rand(b, t, 3, 64, 64, generator=g), torch.randint(0, 17, (b, t), generator=g)
    tokens = torch.randint(0, 64, (b, t - 1, 4), generator=g)
    mask, terminated = torch.ones(b, t, dtype=torch.bool), torch.zeros(b, t, dtype=torch.bool)
    rewards = unlocks.sum(-1).float()
    return model.compute_loss(frames, actions, rewards, terminated, mask, tokens, unlocked, unlocks, events).unlocks.item()


def test_every_targets_learn_repeats_where_first_targets_ignore_them() -> None:
    unlocks = torch.zeros(1, 6, A, dtype=torch.bool)
    unlocks[0, 1, DRINK] = True
    unlocked = torch.zeros(1, 6, A, dtype=torch.bool)
    unlocked[0, 2:, DRINK] = True
    events = unlocks.clone()
    with_repeat = events.clone()
    with_repeat[0, 4, DRINK] = True  # a second drink, after the unlock
    first = unlock_loss("first", None, unlocks, unlocked)
    assert unlock_loss("every", events, unlocks, unlocked) != pytest.approx(first)  # more targets count
    # the first-unlock head never sees the repeat; the every-event head does
    assert unlock_loss("first", with_repeat, unlocks, unlocked) == pytest.approx(first)
    assert unlock_loss("every", with_repeat, unlocks, unlocked) != pytest.approx(
        unlock_loss("every", events, unlocks, unlocked))
    with pytest.raises(ValueError, match="needs events"):
        unlock_loss("every", None, unlocks, unlocked)


def test_prior_shift_of_every_targets_counts_the_repeats(tmp_path) -> None:
    store = EpisodeStore.create(tmp_path / "s", env_id="crafter")
    for _ in range(4):
        store.put(episode(n=40, events={"collect_drink": [3, 10, 20, 30], "collect_wood": [5]}), split="train")
    index = EventIndex(store)
    first, every = index.batch_rate_ratios(0.5, 8), index.batch_rate_ratios(0.5, 8, every=True)
    # drink happens 4x as often as it unlocks: r - 1 falls 4x; wood never repeats: the same ratio
    assert every["collect_drink"] - 1 == pytest.approx((first["collect_drink"] - 1) / 4)
    assert every["collect_wood"] == pytest.approx(first["collect_wood"])
    shift, _ = event_prior_shift(index, 0.5, 8, A, every=True)
    assert shift[DRINK] == pytest.approx(math.log(every["collect_drink"]))


def test_stage_with_every_targets_trains_and_refuses_stores_without_events(crafter_store, tmp_path) -> None:
    from deltasim.checkpoint import load_checkpoint
    from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model

    out = tmp_path / "every.safetensors"
    common = dict(preset="tiny", device="cpu", tokenizer_steps=2, world_model_steps=3, eval_every=100,
                  eval_batches=1, eval_rollouts=0, progress=False, achievement_memory=True, unlock_targets="every")
    train_world_model(WorldModelStageConfig(data=crafter_store, out=out, event_fraction=0.5, **common))
    ckpt = load_checkpoint(out)
    assert ckpt.config.world_model.unlock_targets == "every"
    ratios = EventIndex(EpisodeStore.open(crafter_store)).batch_rate_ratios(
        0.5, ckpt.config.world_model_optim.seq_len, every=True)
    wake = ACHIEVEMENTS.index("wake_up")
    assert ckpt.config.world_model.unlock_prior_shift[wake] == pytest.approx(math.log(ratios["wake_up"]))
    old = EpisodeStore.create(tmp_path / "old", env_id="crafter")  # unlock steps, as collected before session 19
    for split in ("train", "test"):
        unlock_only = episode(events={"wake_up": [3, 9]})
        unlock_only.event_steps = None
        old.put(unlock_only, split=split)
    with pytest.raises(ValueError, match="record no event steps"):
        train_world_model(WorldModelStageConfig(data=tmp_path / "old", out=tmp_path / "x.safetensors", **common))
    with pytest.raises(ValueError, match="achievement memory"):
        train_world_model(WorldModelStageConfig(data=crafter_store, out=tmp_path / "y.safetensors",
                                                **{**common, "achievement_memory": False}))
