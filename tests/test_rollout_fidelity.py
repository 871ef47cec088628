"""Open-loop rollout fidelity: detection scores, bootstrap, baselines on a constructed case, a real tiny dream."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.data.store import EpisodeStore
from deltasim.dream.registration import load_components
from deltasim.eval.rollout_fidelity import (
    RealSegments,
    bootstrap,
    mean_frame,
    reward_detection,
    rollout_fidelity,
    sample_segments,
    save_strips,
    termination_detection,
    true_token_rollout,
)


def test_reward_detection_by_sign() -> None:
    real = np.array([[1.0, 0.0, -0.1, 0.0], [0.0, 1.0, 0.0, 0.0]])
    dream = np.array([[0.8, 0.3, 0.0, -0.2], [0.02, -0.5, 0.0, 0.0]])
    valid = np.ones_like(real, dtype=bool)
    out = reward_detection(dream, real, valid)
    assert out["positive_real"] == 2 and out["positive_imagined"] == 2 and out["positive_hits"] == 1
    assert out["positive_recall"] == 0.5 and out["positive_precision"] == 0.5
    assert out["negative_real"] == 1 and out["negative_imagined"] == 2 and out["negative_hits"] == 0
    assert out["recall"] == pytest.approx(1 / 3) and out["precision"] == pytest.approx(1 / 4)
    assert out["positive_real_h1"] == 1 and out["positive_recall_h1"] == 1.0  # row 0's +1 at step 0 is found
    assert out["negative_real_h1"] == 0 and np.isnan(out["negative_recall_h1"])
    # unlocks: real +1 at (0, 0) and (1, 1); imagined above 0.5 only at (0, 0)
    assert out["achievement_real"] == 2 and out["achievement_imagined"] == 1 and out["achievement_recall"] == 0.5
    assert out["return_real"] == pytest.approx((0.9 + 1.0) / 2)
    assert out["return_imagined"] == pytest.approx((0.8 + 0.3 - 0.2 + 0.02 - 0.5) / 2)
    valid[0, 0] = False  # an invalid step counts for nothing
    assert reward_detection(dream, real, valid)["positive_real"] == 1


def test_termination_detection_within_one_step() -> None:
    real = np.zeros((4, 6), dtype=bool)
    real[0, 3] = real[1, 3] = real[2, 1] = True
    dream = np.zeros((4, 6), dtype=bool)
    dream[0, 4] = True  # one step late: found
    dream[1, 0] = True  # three steps early: missed (and a false alarm)
    dream[3, 2] = True  # no real end: false alarm
    out = termination_detection(dream, real, np.ones_like(real))
    assert out == {"real": 3.0, "imagined": 3.0, "hits": 1.0, "recall": pytest.approx(1 / 3),
                   "precision": pytest.approx(1 / 3)}


def test_bootstrap_interval_brackets_the_mean() -> None:
    rng = np.random.default_rng(0)
    values = rng.normal(1.0, 0.5, size=400)
    mean, low, high = bootstrap(values, rng)
    assert low < mean < high and high - low < 0.2 and mean == pytest.approx(values.mean())
    assert np.isnan(bootstrap(np.array([]), rng)[0])


def constant_segments(num: int, burn_in: int, horizon: int) -> RealSegments:
    """Segment s: every frame's pixels equal (10 * (t + 1) + s) / 255; episode 1 ends after 2 future steps."""
    t_total = burn_in + 1 + horizon
    levels = torch.arange(t_total)[None, :] * 10 + 10 + torch.arange(num)[:, None]  # (S, T)
    frames = levels[:, :, None, None, None].expand(num, t_total, 64, 64, 3).to(torch.uint8).clone()
    valid = torch.ones(num, t_total, dtype=torch.bool)
    valid[1, burn_in + 3:] = False
    terminated = torch.zeros(num, t_total - 1, dtype=torch.bool)
    terminated[1, burn_in + 1] = True
    return RealSegments(frames, torch.zeros(num, t_total - 1, dtype=torch.long), torch.zeros(num, t_total - 1),
                        terminated, valid, burn_in)


def test_baselines_on_a_constructed_case(tiny_ckpt, tmp_path) -> None:
    """Copying the last context frame is off by 10 grey levels per step of horizon; the mean frame by a
    known amount; the ended segment's steps past its end do not count."""
    components = load_components(load_checkpoint(tiny_ckpt), "cpu")
    burn_in, horizon = 2, 4
    segments = constant_segments(3, burn_in, horizon)
    mean = torch.full((64, 64, 3), 50 / 255.0)
    fid = rollout_fidelity(components.tokenizer, components.world_model, segments, mean, horizons=(1, 2, 4))
    for h in (1, 2, 4):
        expected_copy = (10 * h / 255.0) ** 2
        assert fid.frame_mse["copy_last_frame"][h][0] == pytest.approx(expected_copy, rel=1e-4)
        rows = [0, 2] if h > 2 else [0, 1, 2]  # segment 1 has only 2 real future frames
        levels = np.array([10 * (burn_in + h) + 10 + s for s in rows])
        expected_mean = float((((levels - 50) / 255.0) ** 2).mean())
        assert fid.frame_mse["mean_frame"][h][0] == pytest.approx(expected_mean, rel=1e-4)
    assert fid.dream_frames.shape == (3, horizon, 64, 64, 3) and fid.dream_frames.dtype == torch.uint8
    assert fid.terminations["real"] == 1.0
    summary = fid.summary()
    assert summary["mse_h1/copy_last_frame"] == pytest.approx((10 / 255.0) ** 2, rel=1e-4)
    save_strips(segments, fid, tmp_path / "strips.png")
    assert (tmp_path / "strips.png").stat().st_size > 0


def test_real_segments_from_a_store_and_a_real_tiny_dream(crafter_store, tiny_ckpt) -> None:
    store = EpisodeStore.open(crafter_store)
    segments = sample_segments(store, "test", num=6, burn_in=2, horizon=5, seed=0)
    assert segments.frames.shape == (6, 8, 64, 64, 3) and segments.horizon == 5
    assert bool(segments.valid[:, :3].all())  # the burn-in and the last context frame are always real
    again = sample_segments(store, "test", num=6, burn_in=2, horizon=5, seed=0)
    assert torch.equal(again.frames, segments.frames)  # reproducible for a seed
    for s, (episode_id, first) in enumerate(zip(segments.episode_ids, segments.first_steps, strict=True)):
        data = store.read(int(episode_id), int(first), int(first) + 3)  # where each segment came from
        assert np.array_equal(data["frames"], segments.frames[s, :3].numpy())
    picked = segments.select(np.array([4, 1]))
    assert torch.equal(picked.frames, segments.frames[[4, 1]]) and torch.equal(picked.valid, segments.valid[[4, 1]])
    assert picked.episode_ids.tolist() == segments.episode_ids[[4, 1]].tolist() and picked.burn_in == 2
    assert picked.first_steps.tolist() == segments.first_steps[[4, 1]].tolist()
    mean = mean_frame(store, "train", num=50)
    assert mean.shape == (64, 64, 3) and 0.0 < float(mean.mean()) < 1.0
    components = load_components(load_checkpoint(tiny_ckpt), "cpu")
    fid = rollout_fidelity(components.tokenizer, components.world_model, segments, mean, horizons=(1, 5))
    assert set(fid.frame_mse) == {"dream", "copy_last_frame", "mean_frame", "tokenizer_open_loop"}
    assert all(np.isfinite(fid.frame_mse["dream"][1]))
    with pytest.raises(ValueError, match="exceed"):
        rollout_fidelity(components.tokenizer, components.world_model, segments, mean, horizons=(1, 6))


def test_mean_frame_of_an_empty_split_says_so(tmp_path) -> None:
    store = EpisodeStore.create(tmp_path / "empty", env_id="crafter")
    with pytest.raises(ValueError, match="no 'train' episodes"):
        mean_frame(store, "train")


@torch.no_grad()
def test_true_token_rollout_is_the_tokenizer_chained_on_its_own_frames(crafter_store, tiny_ckpt) -> None:
    """Step 1 is the plain reconstruction from the real last context frame; step 2 decodes from step 1's output."""
    segments = sample_segments(EpisodeStore.open(crafter_store), "test", num=3, burn_in=2, horizon=3, seed=1)
    tok = load_components(load_checkpoint(tiny_ckpt), "cpu").tokenizer.eval()
    rolled = true_token_rollout(tok, segments)
    assert rolled.shape == (3, 3, 64, 64, 3)
    real = segments.frames.permute(0, 1, 4, 2, 3).float() / 255.0  # (S, T, 3, 64, 64)
    a1, a2 = segments.actions[:, 2], segments.actions[:, 3]
    first = tok.decode(real[:, 2], a1, tok.encode(real[:, 2], a1, real[:, 3]).q, clamp=True)
    torch.testing.assert_close(rolled[:, 0], first.permute(0, 2, 3, 1), atol=1e-5, rtol=0)
    second = tok.decode(first, a2, tok.encode(real[:, 3], a2, real[:, 4]).q, clamp=True)
    torch.testing.assert_close(rolled[:, 1], second.permute(0, 2, 3, 1), atol=1e-5, rtol=0)
    teacher = tok.decode(real[:, 3], a2, tok.encode(real[:, 3], a2, real[:, 4]).q, clamp=True)
    assert not torch.allclose(second, teacher, atol=1e-3)  # it is not the one-step reconstruction
