"""Property-based tests of the dream env's API: whatever a caller passes (actions of any dtype and shape,
seeds, reset masks), the answer is a valid step or a clear TypeError / ValueError, never a crash inside torch."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import deltasim  # noqa: F401  (registers the dream envs)

N = 3
SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
DTYPES = st.sampled_from([np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16, np.uint32, np.uint64,
                          np.float16, np.float32, np.float64, np.bool_, np.complex64])
SHAPES = st.one_of(st.just(()), st.just((N,)), st.just((0,)), st.just((N, 1)), st.just((1, N)),
                   hnp.array_shapes(max_dims=3, max_side=4))


@functools.cache
def _env(ckpt: str):
    env = gym.make_vec("DeltaIris-Crafter-v0", num_envs=N, ckpt=ckpt, device="cpu", horizon=50)
    env.reset(seed=0)
    return env


def _valid(actions: np.ndarray) -> bool:
    return (actions.shape == (N,) and np.issubdtype(actions.dtype, np.integer)
            and bool(((actions >= 0) & (actions < 17)).all()))


@SETTINGS
@given(actions=hnp.arrays(DTYPES, SHAPES))
def test_any_action_array_steps_or_is_refused_clearly(tiny_ckpt, actions) -> None:
    env = _env(str(tiny_ckpt))
    if _valid(actions):
        obs, rewards, terminated, truncated, _ = env.step(actions)
        assert obs.shape == (N, 64, 64, 3) and rewards.shape == terminated.shape == truncated.shape == (N,)
    else:
        with pytest.raises((TypeError, ValueError)):
            env.step(actions)


@SETTINGS
@given(actions=st.one_of(st.lists(st.integers(-2**70, 2**70), max_size=5), st.integers(-5, 40),
                         st.lists(st.floats(allow_nan=True), max_size=4), st.text(max_size=3), st.none()))
def test_python_objects_as_actions(tiny_ckpt, actions) -> None:
    env = _env(str(tiny_ckpt))
    valid = isinstance(actions, list) and len(actions) == N and all(isinstance(a, int) and 0 <= a < 17
                                                                    for a in actions)
    if valid:
        env.step(actions)
    else:
        with pytest.raises((TypeError, ValueError)):
            env.step(actions)


@SETTINGS
@given(seed=st.one_of(st.none(), st.integers(-2**80, 2**80), st.floats(), st.text(max_size=3)))
def test_any_seed_resets_or_is_refused_clearly(tiny_ckpt, seed) -> None:
    env = _env(str(tiny_ckpt))
    if seed is None or (isinstance(seed, int) and seed >= 0):
        obs, _ = env.reset(seed=seed)
        assert obs.shape == (N, 64, 64, 3)
    else:
        with pytest.raises((TypeError, ValueError)):
            env.reset(seed=seed)


@SETTINGS
@given(mask=hnp.arrays(st.sampled_from([np.bool_, np.int64, np.float32]), SHAPES))
def test_any_reset_mask_resets_those_rows_or_is_refused_clearly(tiny_ckpt, mask) -> None:
    env = _env(str(tiny_ckpt))
    if mask.dtype == np.bool_ and mask.shape == (N,):
        obs, info = env.reset(options={"reset_mask": mask})
        assert np.all(info["episode_step"][mask] == 0)
    else:
        with pytest.raises((TypeError, ValueError)):
            env.reset(options={"reset_mask": mask})
