"""The real Atari env: each wrapper of the paper's protocol against the raw ALE env, checkers, names."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from deltasim.envs import make_real_env, make_real_vector_env
from deltasim.envs.atari import (
    ATARI_100K_GAMES,
    FRAME_SKIP,
    NOOP_MAX,
    EpisodicLife,
    MaxAndSkip,
    NoopReset,
    RawFrameLimit,
    ResizeFrame,
    make_atari_env,
    resize_frame,
)

NOOP, FIRE = 0, 1  # Breakout's minimal action set: NOOP, FIRE, RIGHT, LEFT


def raw_ale(game: str) -> gymnasium.Env:
    """The unwrapped-protocol reference: raw frames, no sticky actions, no frame limit."""
    return gymnasium.make(
        f"ALE/{game}-v5",
        frameskip=1,
        repeat_action_probability=0.0,
        full_action_space=False,
        max_num_frames_per_episode=None,
    )


def play_until(env, stop, rng, max_steps=3000):
    """Random Breakout play (FIRE-heavy, so the ball is launched) until `stop(terminated, info)`."""
    for step in range(max_steps):
        action = int(rng.choice(4, p=[0.1, 0.5, 0.2, 0.2]))
        obs, reward, terminated, truncated, info = env.step(action)
        assert not truncated
        if stop(terminated, info):
            return step, terminated, info
    raise AssertionError(f"stop condition not reached in {max_steps} steps")


def test_frame_skip_and_max_pool_match_the_raw_env():
    env = make_atari_env("Breakout", mode="test")
    ref = raw_ale("Breakout")
    obs, info = env.reset(seed=3)
    ref.reset(seed=3)
    frame, *_ = ref.step(NOOP)  # test mode: exactly one no-op
    np.testing.assert_array_equal(obs, resize_frame(frame, 64))
    assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8
    rng = np.random.default_rng(0)
    total, pooled_differs = 0.0, 0
    for _ in range(150):
        action = int(rng.choice(4, p=[0.1, 0.5, 0.2, 0.2]))
        frames, ref_reward = [], 0.0
        for _ in range(4):
            frame, r, *_ = ref.step(action)
            frames.append(resize_frame(frame, 64))
            ref_reward += r
        expected = np.maximum(frames[-2], frames[-1])
        obs, reward, terminated, truncated, info = env.step(action)
        np.testing.assert_array_equal(obs, expected)
        assert reward == ref_reward and type(reward) is float
        assert not (terminated or truncated)
        total += reward
        pooled_differs += int(not np.array_equal(expected, frames[-1]))
    assert total > 0  # rewards were summed, not just zeros
    assert pooled_differs > 0  # the max over two frames is not just the last frame
    assert info["raw_frames"] == 1 + 4 * 150 == info["episode_frame_number"]


def resize_every_frame_stack(game, mode, seed, max_raw_frames):
    """The previous wrapper stack: every raw frame resized (`ResizeFrame` innermost), the max over two
    resized frames in a `MaxAndSkip` that does not resize."""
    env = raw_ale(game)
    env.unwrapped.seed_game(seed)
    env.unwrapped.load_game()
    env = NoopReset(RawFrameLimit(ResizeFrame(env, 64), max_raw_frames), NOOP_MAX if mode == "train" else 1)
    env = MaxAndSkip(env, FRAME_SKIP)
    return EpisodicLife(env) if mode == "train" else env


@pytest.mark.parametrize("mode", ["train", "test"])
def test_resizing_only_the_pooled_frames_matches_resizing_every_frame(mode):
    new = make_atari_env("Breakout", mode=mode, seed=5, max_raw_frames=400)
    old = resize_every_frame_stack("Breakout", mode, seed=5, max_raw_frames=400)
    assert new.observation_space == old.observation_space
    rng = np.random.default_rng(3)
    (obs_new, info_new), (obs_old, info_old) = new.reset(), old.reset()
    ends = {"terminated": 0, "truncated": 0}
    for _ in range(700):
        assert info_new == info_old
        np.testing.assert_array_equal(obs_new, obs_old)
        assert obs_new.shape == (64, 64, 3) and obs_new.dtype == np.uint8
        action = int(rng.choice(4, p=[0.1, 0.5, 0.2, 0.2]))
        obs_new, r_new, term_new, trunc_new, info_new = new.step(action)
        obs_old, r_old, term_old, trunc_old, info_old = old.step(action)
        assert (r_new, term_new, trunc_new) == (r_old, term_old, trunc_old)
        if term_new or trunc_new:
            ends["terminated" if term_new else "truncated"] += 1
            np.testing.assert_array_equal(obs_new, obs_old)
            (obs_new, info_new), (obs_old, info_old) = new.reset(), old.reset()
    # the comparison went through episode ends and resets, not just one stretch of play
    assert ends["terminated"] + ends["truncated"] >= 2 and ends["truncated"] >= 1
    if mode == "train":
        assert ends["terminated"] >= 2  # lives lost: episodes continued the game with a no-op step


def test_life_loss_ends_train_episodes_and_continues_the_game():
    env = make_atari_env("Breakout", mode="train", seed=0)
    _, info = env.reset()
    assert info["lives"] == 5
    rng = np.random.default_rng(1)
    _, terminated, info = play_until(env, lambda term, info: term, rng)
    assert info["lives"] == 4
    frames_at_loss = info["raw_frames"]
    _, info = env.reset()  # same game, one no-op agent step later
    assert info["lives"] == 4 and info["noops"] == 0 and info["raw_frames"] == frames_at_loss + 4
    lives_seen = [4]
    while info["lives"] > 0:
        _, terminated, info = play_until(env, lambda term, info: term, rng)
        lives_seen.append(info["lives"])
        if info["lives"] > 0:
            env.reset()
    assert lives_seen == [4, 3, 2, 1, 0]  # one episode per life
    _, info = env.reset()  # a real game over: the game restarts
    assert info["lives"] == 5 and info["raw_frames"] == info["noops"] >= 1


def test_test_mode_plays_full_games():
    env = make_atari_env("Breakout", mode="test", seed=0)
    env.reset()
    rng = np.random.default_rng(2)
    _, terminated, info = play_until(env, lambda term, info: term or info["lives"] < 5, rng)
    assert info["lives"] == 4 and not terminated
    _, terminated, info = play_until(env, lambda term, info: term, rng)
    assert info["lives"] == 0  # only the real game over terminates
    assert not any(isinstance(w, EpisodicLife) for w in _wrappers(env))


def test_noop_reset_counts():
    train = make_atari_env("Breakout", mode="train")
    counts = []
    for seed in range(6):
        _, info = train.reset(seed=seed)
        assert 1 <= info["noops"] <= 30
        assert info["raw_frames"] == info["noops"] == info["episode_frame_number"]
        counts.append(info["noops"])
    assert len(set(counts)) > 2
    test = make_atari_env("Breakout", mode="test")
    for seed in range(3):
        _, info = test.reset(seed=seed)
        assert info["noops"] == 1 and info["raw_frames"] == 1
    assert NoopReset in {type(w) for w in _wrappers(train)}


def test_time_limits_truncate_on_raw_frames_and_really_reset():
    env = make_atari_env("Breakout", mode="train", seed=4, max_raw_frames=61)
    _, info = env.reset()
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(NOOP)  # the ball is never launched: no life lost
        steps += 1
        if truncated:
            break
        assert info["raw_frames"] < 61
    assert not terminated and info["raw_frames"] == 61 and info["lives"] == 5
    _, info = env.reset()  # the truncated game is really reset, not continued
    assert info["raw_frames"] == info["noops"]
    defaults = {mode: make_atari_env("Pong", mode=mode) for mode in ("train", "test")}
    assert defaults["train"].get_wrapper_attr("max_raw_frames") == 20_000
    assert defaults["test"].get_wrapper_attr("max_raw_frames") == 108_000
    assert RawFrameLimit in {type(w) for w in _wrappers(defaults["test"])}


def test_seeding_reproduces_games():
    a, b = (make_atari_env("Breakout", seed=7) for _ in range(2))
    (obs_a, info_a), (obs_b, info_b) = a.reset(), b.reset()
    assert info_a["noops"] == info_b["noops"]
    np.testing.assert_array_equal(obs_a, obs_b)
    for action in (FIRE, 2, 2, 3, FIRE):
        np.testing.assert_array_equal(a.step(action)[0], b.step(action)[0])
    noops = {make_atari_env("Breakout", seed=s).reset()[1]["noops"] for s in range(4)}
    assert len(noops) > 1  # different construction seeds: different starts


def test_env_checkers_pass():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(make_real_env("atari:Breakout", render_mode="rgb_array"), skip_render_check=False)
        check_env(make_real_env("atari:Pong", mode="test"))
        sb3_check_env(make_real_env("atari:Breakout"), warn=True)
    unexpected = [str(w.message) for w in caught if "different from the unwrapped" not in str(w.message)]
    assert not unexpected


def test_spaces_and_render():
    env = make_real_env("atari:MsPacman", render_mode="rgb_array")
    assert env.observation_space == gymnasium.spaces.Box(0, 255, (64, 64, 3), np.uint8)
    assert env.action_space == gymnasium.spaces.Discrete(9)
    env.reset(seed=0)
    assert env.render().shape == (210, 160, 3)
    small = make_atari_env("Pong", size=32)
    assert small.reset(seed=0)[0].shape == (32, 32, 3)


def test_names_and_errors():
    assert len(ATARI_100K_GAMES) == 26
    for game in ATARI_100K_GAMES:
        gymnasium.spec(f"ALE/{game}-v5")  # every game is an ALE env
    assert make_real_env("atari:breakout").action_space.n == 4  # case-insensitive
    with pytest.raises(ValueError, match="unknown Atari 100k game 'Tetris'.*Alien.*UpNDown"):
        make_real_env("atari:Tetris")
    with pytest.raises(ValueError, match="mode"):
        make_real_env("atari:Pong", mode="eval")
    with pytest.raises(ValueError, match="render_mode"):
        make_real_env("atari:Pong", render_mode="human")
    with pytest.raises(ValueError, match="variant"):
        make_real_env("atari:")
    with pytest.raises(ValueError, match="max_raw_frames must exceed the 30"):
        make_real_env("atari:Pong", max_raw_frames=30)


def test_vector_env():
    env = make_real_vector_env("atari:Breakout", 2, seed=0)
    obs, info = env.reset()
    assert obs.shape == (2, 64, 64, 3) and obs.dtype == np.uint8
    noops = list(info["noops"])
    assert list(info["raw_frames"]) == noops and noops[0] != noops[1]  # distinct per-env seeds
    obs, reward, terminated, truncated, info = env.step(np.array([FIRE, FIRE]))
    assert obs.shape == (2, 64, 64, 3) and reward.shape == (2,)
    assert list(info["raw_frames"]) == [n + 4 for n in noops]
    env.close()


def _wrappers(env):
    while isinstance(env, gymnasium.Wrapper):
        yield env
        env = env.env
