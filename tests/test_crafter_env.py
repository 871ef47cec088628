"""The real Crafter env wrapper, the env factory and real vector envs."""

from __future__ import annotations

import warnings

import crafter
import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

from deltasim.envs import known_env_names, make_real_env, make_real_vector_env, spawn_env_seeds
from deltasim.envs.crafter import ACHIEVEMENTS, NUM_ACTIONS, CrafterEnv, numba_active
from deltasim.eval import crafter_score

NOOP = 0


def test_numba_compiles_terrain_noise():
    assert numba_active()


def test_gymnasium_env_checker_passes():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(CrafterEnv(render_mode="rgb_array"), skip_render_check=False)


def test_sb3_env_checker_passes():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sb3_check_env(CrafterEnv(), warn=True)


def test_spaces_obs_and_info():
    env = CrafterEnv(seed=0)
    assert env.observation_space == gymnasium.spaces.Box(0, 255, (64, 64, 3), np.uint8)
    assert env.action_space == gymnasium.spaces.Discrete(17) and NUM_ACTIONS == 17
    obs, info = env.reset()
    assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8
    obs, reward, terminated, truncated, info = env.step(NOOP)
    assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
    assert set(info) >= {"achievements", "inventory", "achievements_vector", "discount"}
    assert set(info["achievements"]) == set(ACHIEVEMENTS)
    assert info["inventory"]["health"] == 9
    vector = info["achievements_vector"]
    assert vector.shape == (22,) and vector.dtype == np.int64
    assert list(vector) == [info["achievements"][a] for a in ACHIEVEMENTS]


def test_achievement_order_is_sorted_and_matches_the_score():
    assert ACHIEVEMENTS == tuple(sorted(crafter.constants.achievements))
    assert len(ACHIEVEMENTS) == 22
    assert ACHIEVEMENTS == crafter_score.ACHIEVEMENTS


def test_length_limit_truncates_alive():
    env = CrafterEnv(length=20, seed=1)
    env.reset()
    for t in range(20):
        _, _, terminated, truncated, info = env.step(NOOP)
        assert not terminated
        assert truncated == (t == 19)
    assert info["discount"] == 1.0


def test_death_terminates():
    env = CrafterEnv(seed=2)
    env.reset()
    env.crafter_env._player.health = 0
    _, reward, terminated, truncated, info = env.step(NOOP)
    assert terminated and not truncated
    assert info["discount"] == 0.0
    assert info["inventory"]["health"] == 0
    assert reward < 0  # lost 9 health points: -0.9


def test_same_seed_same_world_different_seed_different_world():
    # crafter rebalances creatures every 10 steps, picking from `set`s ordered by id(): trajectories may
    # diverge from step 10 on, so only the reset frame and the first 9 steps are compared exactly.
    actions = np.random.default_rng(0).integers(0, NUM_ACTIONS, size=9)

    def rollout(env: CrafterEnv, seed: int | None) -> np.ndarray:
        frames = [env.reset(seed=seed)[0]]
        frames += [env.step(int(a))[0] for a in actions]
        return np.stack(frames)

    a, b = rollout(CrafterEnv(), 7), rollout(CrafterEnv(), 7)
    np.testing.assert_array_equal(a, b)
    c = rollout(CrafterEnv(), 8)
    assert not np.array_equal(a[0], c[0])
    # a constructor seed is the same as seeding the first reset
    np.testing.assert_array_equal(CrafterEnv(seed=7).reset()[0], a[0])


def _world_map(env: CrafterEnv) -> np.ndarray:
    # The whole 64x64 terrain: the first frame alone (9x9 tiles of mostly grass around the spawn) can repeat.
    return env.crafter_env._world._mat_map.copy()


def test_unseeded_and_successive_resets_give_fresh_worlds():
    env = CrafterEnv(seed=3)
    env.reset()
    first = _world_map(env)
    env.reset()
    assert not np.array_equal(first, _world_map(env))
    a, b = CrafterEnv(), CrafterEnv()
    a.reset()
    b.reset()
    assert not np.array_equal(_world_map(a), _world_map(b))


def test_render():
    env = CrafterEnv(render_mode="rgb_array", seed=0)
    obs, _ = env.reset()
    np.testing.assert_array_equal(env.render(), obs)
    big = CrafterEnv(render_mode="rgb_array", render_size=128, seed=0)
    big.reset()
    frame = big.render()
    assert frame.shape == (128, 128, 3) and frame.dtype == np.uint8
    assert CrafterEnv().render() is None


def test_bad_use_is_a_clear_error():
    env = CrafterEnv()
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(NOOP)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(17)
    with pytest.raises(ValueError, match="render_mode"):
        CrafterEnv(render_mode="human")


def test_make_real_env_names():
    env = make_real_env("crafter", length=5, seed=0)
    assert isinstance(env, CrafterEnv) and env.length == 5
    with pytest.raises(ValueError, match="unknown env name 'pong'.*crafter"):
        make_real_env("pong")
    with pytest.raises(ValueError, match="variant"):
        make_real_env("atari:")
    assert "crafter" in known_env_names() and "atari:<Game>" in known_env_names()


def test_spawned_env_seeds_are_distinct():
    seeds = spawn_env_seeds(0, 16)
    assert len(set(seeds)) == 16
    assert spawn_env_seeds(0, 16) == seeds
    assert not set(spawn_env_seeds(1, 16)) & set(seeds)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_env_workers_get_distinct_worlds(mode):
    envs = make_real_vector_env("crafter", 3, seed=0, vectorization_mode=mode, length=5)
    try:
        assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
        obs, info = envs.reset()
        assert obs.shape == (3, 64, 64, 3) and obs.dtype == np.uint8
        assert info["achievements_vector"].shape == (3, 22)
        flat = obs.reshape(3, -1)
        assert not np.array_equal(flat[0], flat[1]) and not np.array_equal(flat[1], flat[2])
        for _ in range(5):
            obs, _, terminated, truncated, info = envs.step(np.zeros(3, dtype=np.int64))
        assert truncated.all() and not terminated.any()  # length 5 reached, then reset in the same step
        assert info["final_info"]["achievements_vector"].shape == (3, 22)
    finally:
        envs.close()
    # the same vector seed rebuilds the same first worlds
    again = make_real_vector_env("crafter", 3, seed=0, vectorization_mode="sync")
    try:
        np.testing.assert_array_equal(again.reset()[0][0], flat[0].reshape(64, 64, 3))
    finally:
        again.close()


def test_vector_env_rejects_bad_arguments():
    with pytest.raises(ValueError, match="vectorization_mode"):
        make_real_vector_env("crafter", 2, vectorization_mode="threads")
    with pytest.raises(ValueError, match="num_envs"):
        make_real_vector_env("crafter", 0)
