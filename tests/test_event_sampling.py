"""Event-balanced segment sampling: the event index of a real store, and batches centred on rare events."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deltasim.data.episode import Episode
from deltasim.data.event_index import END_KIND, EventIndex
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.data.unlocks import ACHIEVEMENTS

SMALL = (4, 4, 3)


def episode(length: int, unlocks: dict[str, int], ended: bool) -> Episode:
    rewards = np.zeros(length, np.float32)
    for step in unlocks.values():
        rewards[step] += 1.0
    terminated = np.zeros(length, bool)
    terminated[-1] = ended
    frames = np.full((length, *SMALL), 7, np.uint8)
    return Episode.from_arrays(frames, np.arange(length) % 17, rewards, terminated, unlock_steps=unlocks)


def store_with(tmp_path, episodes) -> EpisodeStore:
    store = EpisodeStore.create(tmp_path / "store", env_id="crafter", frame_shape=SMALL)
    for ep in episodes:
        store.put(ep, split="train")
    return store


def test_index_lists_unlocks_and_ends_and_balances_kinds_by_sqrt_count(tmp_path) -> None:
    store = store_with(tmp_path, [episode(30, {"place_table": 7, "wake_up": 3}, ended=True),
                                  episode(40, {"wake_up": 20}, ended=False),
                                  episode(25, {}, ended=True)])
    index = EventIndex(store)
    table, wake = ACHIEVEMENTS.index("place_table"), ACHIEVEMENTS.index("wake_up")
    rows = {tuple(r) for r in index.events.tolist()}
    assert rows == {(0, 7, table), (0, 3, wake), (0, 29, END_KIND), (1, 20, wake), (2, 24, END_KIND)}
    assert index.kind_counts() == {"place_table": 1, "wake_up": 2, "end": 2}
    probs = index.probabilities()
    by_kind = {k: probs[index.events[:, 2] == k].sum() for k in (table, wake, END_KIND)}
    z = 1 + 2 * math.sqrt(2)  # kind masses 1, sqrt 2, sqrt 2
    assert by_kind[table] == pytest.approx(1 / z) and by_kind[wake] == pytest.approx(math.sqrt(2) / z)
    assert probs.sum() == pytest.approx(1.0)
    store.put(episode(12, {"place_table": 2}, ended=False), split="train")
    index.refresh()
    assert index.kind_counts()["place_table"] == 2 and len(index) == 6


def test_event_rows_hold_their_event_and_a_rare_kind_is_drawn_often(tmp_path) -> None:
    # 16 episodes with a sapling each, one with a table: uniform over events would give the table 1/17 of
    # event rows, sqrt balancing 1 / (1 + 4) = 0.2.
    episodes = [episode(60, {"collect_sapling": 10 + i}, ended=False) for i in range(16)]
    episodes.append(episode(60, {"place_table": 33}, ended=False))
    sampler = SegmentSampler(store_with(tmp_path, episodes), seed=3)
    table = ACHIEVEMENTS.index("place_table")
    event_rows = table_rows = 0
    for _ in range(200):
        batch = sampler.sample("world_model", 8, 10, event_fraction=0.5, update_counts=False)
        has_event = batch.unlocks.any(dim=(1, 2))  # (B,)
        assert int(has_event.sum()) >= 4  # the 4 event rows (uniform rows may hold one too)
        event_rows += 4
        table_rows += int(batch.unlocks[:, :, table].any(dim=1).sum())
    assert 0.12 < table_rows / event_rows < 0.3
    uniform = sum(int(sampler.sample("world_model", 8, 10, update_counts=False).unlocks[:, :, table].any(dim=1).sum())
                  for _ in range(200))
    assert uniform < table_rows / 3


def test_event_fraction_zero_is_the_plain_sampler_and_bad_values_fail(tmp_path) -> None:
    episodes = [episode(50, {"wake_up": 5}, ended=True) for _ in range(4)]
    store = store_with(tmp_path, episodes)
    a, b = SegmentSampler(store, seed=1), SegmentSampler(store, seed=1)
    for _ in range(5):
        x, y = a.sample("world_model", 6, 9), b.sample("world_model", 6, 9, event_fraction=0.0)
        assert x.starts.tolist() == y.starts.tolist() and x.episode_ids.tolist() == y.episode_ids.tolist()
    with pytest.raises(ValueError, match="event_fraction"):
        a.sample("world_model", 6, 9, event_fraction=1.5)


def test_without_events_or_outside_newest_batches_stay_uniform(tmp_path) -> None:
    store = store_with(tmp_path, [episode(40, {}, ended=False) for _ in range(3)])
    batch = SegmentSampler(store, seed=0).sample("world_model", 8, 6, event_fraction=1.0)
    assert batch.mask.any(dim=1).all() and not batch.unlocks.any()
    store.put(episode(40, {"eat_cow": 15}, ended=False), split="train")  # id 3: the only event
    sampler = SegmentSampler(store, seed=0)
    assert sampler.sample("world_model", 8, 6, event_fraction=1.0).unlocks.any(dim=(1, 2)).all()
    old = sampler.sample("world_model", 8, 6, event_fraction=1.0, newest=1)  # only episode 3 may be drawn
    assert set(old.episode_ids.tolist()) == {3}
    store.put(episode(40, {}, ended=False), split="train")  # id 4: newest, no events
    newest = sampler.sample("world_model", 8, 6, event_fraction=1.0, newest=1)
    assert set(newest.episode_ids.tolist()) == {4} and not newest.unlocks.any()


def test_batch_rate_ratios_match_what_the_sampler_draws(tmp_path) -> None:
    # 6 episodes of 80 steps, one wake-up in each of two, every episode ended: q_wake = 1 / (1 + sqrt 3) of the
    # draws (kind masses sqrt 2 and sqrt 6), p_wake = 2 / 480 per step.
    episodes = [episode(80, {"wake_up": 30} if i < 2 else {}, ended=True) for i in range(6)]
    store = store_with(tmp_path, episodes)
    ratios = EventIndex(store).batch_rate_ratios(0.5, 10)
    q_wake = math.sqrt(2) / (math.sqrt(2) + math.sqrt(6))
    assert ratios["wake_up"] == pytest.approx(1 + 0.5 * q_wake / (10 * 2 / 480))
    assert ratios["end"] == pytest.approx(1 + 0.5 * (1 - q_wake) / (10 * 6 / 480))
    wake = ACHIEVEMENTS.index("wake_up")
    counts = {}
    for fraction in (0.0, 0.5):
        sampler = SegmentSampler(store, seed=5)
        counts[fraction] = sum(int(sampler.sample("world_model", 16, 10, event_fraction=fraction,
                                                  update_counts=False).unlocks[:, :, wake].sum())
                               for _ in range(1500))
    assert counts[0.5] / counts[0.0] == pytest.approx(ratios["wake_up"], rel=0.15)


def test_event_prior_shift_is_the_log_rate_ratio_and_the_readout_undoes_it(tmp_path) -> None:
    import torch

    from deltasim.config import DeltaIrisConfig, make_config
    from deltasim.models.reward_readout import (
        calibrated_end_logits,
        calibrated_unlock_logits,
        imagined_unlocks,
    )
    from deltasim.training.event_prior import set_event_prior_shift

    store = store_with(tmp_path, [episode(30, {"place_table": 7, "wake_up": 3}, ended=True),
                                  episode(40, {"wake_up": 20}, ended=False)])
    config = make_config("tiny")
    config.world_model.num_achievements = len(ACHIEVEMENTS)
    config.sampler.event_fraction = 0.25
    index = EventIndex(store)
    set_event_prior_shift(config, index)
    ratios = index.batch_rate_ratios(0.25, config.world_model_optim.seq_len)
    wm = config.world_model
    table, wake = ACHIEVEMENTS.index("place_table"), ACHIEVEMENTS.index("wake_up")
    assert wm.unlock_prior_shift[table] == pytest.approx(math.log(ratios["place_table"]))
    assert wm.unlock_prior_shift[wake] == pytest.approx(math.log(ratios["wake_up"]))
    assert wm.unlock_prior_shift[table] > wm.unlock_prior_shift[wake] > 0  # the rarer kind is shown more often
    assert sum(v != 0 for v in wm.unlock_prior_shift) == 2  # kinds without events: no shift
    assert wm.end_prior_shift == pytest.approx(math.log(ratios["end"])) and wm.end_prior_shift > 0
    assert DeltaIrisConfig.from_json(config.to_json()).world_model.unlock_prior_shift == wm.unlock_prior_shift

    logits = torch.zeros(20_000, len(ACHIEVEMENTS))  # raw P(unlock) = 0.5 everywhere
    calibrated = calibrated_unlock_logits(wm, logits)
    assert torch.allclose(calibrated[0], -torch.tensor(wm.unlock_prior_shift))
    unlocked = torch.zeros_like(logits, dtype=torch.bool)
    drawn = imagined_unlocks(wm, logits, unlocked, torch.Generator().manual_seed(0)).float().mean(0)
    odds = 1.0 / ratios["place_table"]  # odds 1 divided by r
    assert drawn[table].item() == pytest.approx(odds / (1 + odds), abs=0.015)
    assert drawn[ACHIEVEMENTS.index("collect_coal")].item() == pytest.approx(0.5, abs=0.015)
    end = calibrated_end_logits(wm, torch.zeros(2))
    assert end[1].item() == pytest.approx(-math.log(wm.end_event_weight) - wm.end_prior_shift)

    config.sampler.event_fraction = 0.0  # uniform batches (e.g. fine-tuning an event-trained model): no shift
    set_event_prior_shift(config, index)
    assert wm.unlock_prior_shift == () and wm.end_prior_shift == 0.0
    assert torch.equal(calibrated_unlock_logits(wm, logits), logits)
    wm.unlock_prior_shift = (0.1, 0.2)
    with pytest.raises(ValueError, match="unlock_prior_shift has 2 values"):
        calibrated_unlock_logits(wm, logits)
