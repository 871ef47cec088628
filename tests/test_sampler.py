"""SegmentSampler on a real store: count-based priorities, padding, content, state restore."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from deltasim.data.episode import Episode
from deltasim.data.sampler import COMPONENTS, SegmentSampler
from deltasim.data.store import EpisodeStore, StoreError

SMALL = (4, 4, 3)  # small frames keep the tests fast; the sampler works for any store frame shape


def make_episode(episode_id: int, length: int, ended: bool = True) -> Episode:
    """Frame t of episode e is filled with 50 e + t + 1 (never 0), so content identifies (e, t)."""
    t = np.arange(length)
    frames = np.broadcast_to(
        (50 * episode_id + t + 1).astype(np.uint8)[:, None, None, None], (length, *SMALL)
    )
    terminated = np.zeros(length, bool)
    terminated[-1] = ended
    return Episode.from_arrays(frames.copy(), t % 5 + 1, t + 1.0, terminated)


def make_store(root: Path, lengths, split: str = "train") -> EpisodeStore:
    store = EpisodeStore.create(root, env_id="crafter", frame_shape=SMALL)
    for i, n in enumerate(lengths):
        assert store.put(make_episode(i, n), split=split) == i
    return store


def check_segments(store: EpisodeStore, batch) -> tuple[np.ndarray, np.ndarray]:
    """Assert that real steps equal the stored data and padding is zero; return (left, right) padding."""
    B, T = batch.mask.shape
    assert batch.frames.shape == (B, T, SMALL[2], SMALL[0], SMALL[1]) and batch.frames.dtype == torch.uint8
    assert batch.actions.dtype == torch.int64 and batch.rewards.dtype == torch.float32
    assert batch.terminated.dtype == torch.bool and batch.mask.dtype == torch.bool
    left, right = np.zeros(B, int), np.zeros(B, int)
    for b in range(B):
        mask = batch.mask[b].numpy()
        real = np.flatnonzero(mask)
        assert len(real) > 0 and np.all(np.diff(real) == 1), "real steps must be one contiguous run"
        left[b], right[b] = real[0], T - 1 - real[-1]
        pad = ~mask
        assert not batch.frames[b, pad].any() and not batch.actions[b, pad].any()
        assert not batch.rewards[b, pad].any() and not batch.terminated[b, pad].any()
        assert not batch.truncated[b, pad].any()
        episode_id = int(batch.episode_ids[b])
        start = (
            int(batch.frames[b, real[0], 0, 0, 0]) - 1 - 50 * episode_id
        )  # timestep of the first real step
        stored = store.read(episode_id, start, start + len(real))
        np.testing.assert_array_equal(batch.frames[b, real].numpy(), stored["frames"].transpose(0, 3, 1, 2))
        for name in ("actions", "rewards", "terminated", "truncated"):
            np.testing.assert_array_equal(getattr(batch, name)[b, real].numpy(), stored[name])
        if left[b] > 0:
            assert start == 0, "left padding only before the first step of the episode"
        if right[b] > 0:
            assert start + len(real) == store.info(episode_id).length, "right padding only after the end"
    return left, right


def test_probabilities_follow_counts(tmp_path: Path):
    store = make_store(tmp_path / "s", [3, 10, 30, 8])
    sampler = SegmentSampler(store, alpha=5.0, seed=1)
    ids, probs = sampler.probabilities("tokenizer")
    np.testing.assert_allclose(probs, 0.25)
    for _ in range(3):
        sampler.sample("tokenizer", batch_size=5, seq_len=4)
    counts = sampler.counts("tokenizer")
    assert sum(counts.values()) == 15 and set(counts) == {0, 1, 2, 3}
    ids, probs = sampler.probabilities("tokenizer")
    n = np.array([counts[int(i)] for i in ids], dtype=float)
    expected = (1 / (1 + n)) ** 5
    np.testing.assert_allclose(probs, expected / expected.sum(), rtol=1e-12)

    state = sampler.state_dict()
    state["counts"]["world_model"] = {"0": 0, "1": 1, "2": 3, "3": 1000}
    sampler.load_state_dict(state)
    expected = np.array([1, 2**-5, 4**-5, 1001**-5])
    np.testing.assert_allclose(sampler.probabilities("world_model")[1], expected / expected.sum(), rtol=1e-12)


def test_counts_increase_per_batch_and_per_component(tmp_path: Path):
    store = make_store(tmp_path / "s", [3, 10, 30])
    sampler = SegmentSampler(store, alpha=5.0)
    batch = sampler.sample("world_model", batch_size=7, seq_len=4)
    counts = sampler.counts("world_model")
    assert sum(counts.values()) == 7
    for episode_id in set(batch.episode_ids.tolist()):
        assert counts[episode_id] == batch.episode_ids.tolist().count(episode_id)
    assert (
        sum(sampler.counts("tokenizer").values()) == 0 and sum(sampler.counts("actor_critic").values()) == 0
    )
    sampler.sample("world_model", batch_size=7, seq_len=4, update_counts=False)
    assert sampler.counts("world_model") == counts
    for _ in range(20):  # alpha = 5 keeps visits balanced across episodes
        sampler.sample("world_model", batch_size=3, seq_len=4)
    visits = list(sampler.counts("world_model").values())
    assert sum(visits) == 67 and max(visits) - min(visits) <= 4


def test_alpha_zero_is_uniform_over_episodes_not_steps(tmp_path: Path):
    store = make_store(tmp_path / "s", [2, 5, 40, 150])  # steps-uniform would give 150/197 = 76% to the last
    sampler = SegmentSampler(store, alpha=0.0, seed=3)
    ids = np.concatenate([sampler.sample("tokenizer", 200, 1).episode_ids.numpy() for _ in range(20)])
    freq = np.bincount(ids, minlength=4) / len(ids)
    np.testing.assert_allclose(freq, 0.25, atol=0.04)


def test_newest_restricts_draws_to_the_latest_episodes(tmp_path: Path):
    """`newest=2` draws only episodes 2 and 3 (the highest ids), in the count-based proportions among them."""
    from deltasim.dream.starts import StoreStarts

    store = make_store(tmp_path / "s", [8, 8, 8, 8])
    sampler = SegmentSampler(store, alpha=0.0, seed=1)
    ids = np.concatenate([sampler.sample("actor_critic", 100, 3, newest=2).episode_ids.numpy() for _ in range(4)])
    assert set(ids.tolist()) == {2, 3} and 0.4 < float(np.mean(ids == 3)) < 0.6
    assert set(sampler.sample("actor_critic", 50, 3, newest=10).episode_ids.tolist()) == {0, 1, 2, 3}  # N > all
    contexts = StoreStarts(sampler, burn_in=2, newest=1).sample(6, np.random.default_rng(0))
    assert bool((contexts.frames[:, -1] // 50 == 3).all())  # frame t of episode e holds 50 e + t + 1 (t < 8)
    with pytest.raises(ValueError, match="newest"):
        sampler.sample("actor_critic", 1, 3, newest=-1)


def test_min_step_draws_segments_ending_late_in_long_episodes(tmp_path: Path):
    """`min_step=10` with left padding: every segment ends at an episode step >= 10, so episode 0 (4 steps) is
    never drawn, and the late steps of the long episodes are all reached; `StoreStarts.late_fraction` puts that
    share of a batch there (the late ones first) and falls back to anywhere while no episode is long enough."""
    from deltasim.dream.starts import StoreStarts

    store = make_store(tmp_path / "s", [4, 12, 20])
    sampler = SegmentSampler(store, alpha=0.0, seed=2)
    batch = sampler.sample("actor_critic", 400, 3, pad="left", min_step=10)
    check_segments(store, batch)
    episode = batch.episode_ids.numpy()
    last = batch.frames[:, -1, 0, 0, 0].numpy().astype(int) - 1 - 50 * episode  # episode step of the last frame
    assert set(episode.tolist()) == {1, 2} and bool((last >= 10).all())
    assert set(last[episode == 2].tolist()) == set(range(10, 20)) and set(last[episode == 1].tolist()) == {10, 11}
    with pytest.raises(StoreError, match="longer than 20"):
        sampler.sample("actor_critic", 1, 3, min_step=20)
    with pytest.raises(ValueError, match="min_step"):
        sampler.sample("actor_critic", 1, 3, min_step=5, event_fraction=0.5)
    contexts = StoreStarts(sampler, burn_in=2, late_fraction=0.25, late_from=15).sample(400, np.random.default_rng(0))
    steps = contexts.frames[:, -1, 0, 0, 0].numpy().astype(int) - 1
    assert bool((steps[:100] % 50 >= 15).all()) and float(np.mean(steps[100:] % 50 >= 15)) < 0.5
    fallback = StoreStarts(sampler, burn_in=2, late_fraction=1.0, late_from=20).sample(8, np.random.default_rng(0))
    assert len(fallback) == 8
    with pytest.raises(ValueError, match="late_fraction"):
        StoreStarts(sampler, late_fraction=1.5)


@pytest.mark.parametrize("pad", ["both", "left"])
def test_padding_and_content(tmp_path: Path, pad: str):
    store = make_store(tmp_path / "s", [3, 1, 40])
    sampler = SegmentSampler(store, alpha=1.0, seed=5)
    lefts, rights = [], []
    for _ in range(30):
        batch = sampler.sample("world_model", batch_size=16, seq_len=8, pad=pad)
        left, right = check_segments(store, batch)
        lefts.append(left)
        rights.append(right)
        lengths = np.array([store.info(int(i)).length for i in batch.episode_ids])
        assert np.all(batch.mask.sum(1).numpy() <= np.minimum(lengths, 8))
    left, right = np.concatenate(lefts), np.concatenate(rights)
    assert (left > 0).any()
    if pad == "left":
        assert (right == 0).all(), "'left' padding must end on a real frame"
    else:
        assert (right > 0).any() and ((left > 0) & (right > 0)).any(), "'both' pads at either end"
        assert ((left == 0) & (right == 0)).any()


def test_default_pad_mode_per_component(tmp_path: Path):
    store = make_store(tmp_path / "s", [2])
    sampler = SegmentSampler(store, seed=0)
    ac = sampler.sample("actor_critic", batch_size=64, seq_len=6)
    assert ac.mask[:, -1].all()
    tok = sampler.sample("tokenizer", batch_size=64, seq_len=6)
    assert not tok.mask[:, -1].all()


def test_state_save_restore_draws_the_same_batch(tmp_path: Path):
    store = make_store(tmp_path / "s", [3, 10, 30, 8, 17])
    a = SegmentSampler(store, alpha=5.0, seed=11)
    for component in COMPONENTS:
        a.sample(component, batch_size=4, seq_len=5)
    path = tmp_path / "run" / "sampler.json"
    path.parent.mkdir()
    a.save(path)
    json.loads(path.read_text())  # plain JSON
    b = SegmentSampler(EpisodeStore.open(tmp_path / "s"), alpha=5.0, seed=999)
    b.load(path)
    for component in COMPONENTS:
        assert a.counts(component) == b.counts(component)
        x, y = a.sample(component, 6, 5), b.sample(component, 6, 5)
        for name in ("frames", "actions", "rewards", "mask", "episode_ids"):
            assert torch.equal(getattr(x, name), getattr(y, name)), name
    with pytest.raises(ValueError, match="not a sampler state"):
        b.load_state_dict({"counts": {}})
    path.write_text("{broken")
    with pytest.raises(ValueError, match=str(path)):
        b.load(path)


def test_new_and_growing_episodes_are_picked_up(tmp_path: Path):
    store = make_store(tmp_path / "s", [5])
    sampler = SegmentSampler(store, alpha=5.0, seed=2)
    sampler.sample("tokenizer", batch_size=4, seq_len=3)
    full = make_episode(1, 60, ended=False)
    new_id = store.put(full.slice(0, 4), complete=False)
    ids, probs = sampler.probabilities("tokenizer")
    assert list(ids) == [0, 1] and probs[1] > 0.99  # unvisited in-progress episode is preferred
    store.put(full, episode_id=new_id, complete=False)
    last_steps = []
    for _ in range(10):
        batch = sampler.sample("tokenizer", batch_size=8, seq_len=3)
        check_segments(store, batch)
        sel = batch.episode_ids == new_id
        last_steps += (batch.frames[sel, -1, 0, 0, 0].long() - 51).tolist()  # timestep (or -51 if padding)
    assert max(last_steps) >= 4, "the grown part of the episode is sampled"


def test_batch_helpers_and_errors(tmp_path: Path):
    store = make_store(tmp_path / "s", [6, 9], split="test")
    with pytest.raises(StoreError, match="no episodes in split 'train'"):
        SegmentSampler(store).sample("tokenizer", 2, 4)
    sampler = SegmentSampler(store, split="test")
    batch = sampler.sample("tokenizer", 2, 4)
    frames = batch.float_frames()
    assert frames.dtype == torch.float32 and 0 < frames.max() <= 1 and frames.shape == batch.frames.shape
    assert torch.equal(batch.to("cpu").actions, batch.actions)
    with pytest.raises(ValueError, match="unknown component"):
        sampler.sample("policy", 2, 4)
    with pytest.raises(ValueError, match="unknown pad mode"):
        sampler.sample("tokenizer", 2, 4, pad="right")
    with pytest.raises(ValueError, match="split"):
        SegmentSampler(store, split="valid")
    with pytest.raises(ValueError, match="alpha"):
        SegmentSampler(store, alpha=-1.0)
