"""The unlocked achievements as part of the observation, for memoryless policies (SB3's `MultiInputPolicy`).

A dream with achievement memory pays each achievement once per episode, as the real game does, so a policy
that sees only the frame cannot tell whether a reward is still on offer. `UnlockedObservation` wraps a vector
env whose infos carry `achievements_vector` (`DreamVectorEnv` with achievement memory, real Crafter) and makes
each observation a dict: `{"image": the frame (uint8 (64, 64, 3)), "unlocked": float32 (A,) 0/1}`.
`with_unlocked` builds the same dict from a batch of frames and an info's `achievements_vector`, which is
how a trained policy acts in the real game (`SB3Policy.observe_infos`), so dream and game present one layout.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from deltasim.dream.sb3_conversions import to_numpy

IMAGE_KEY, UNLOCKED_KEY = "image", "unlocked"


def unlocked_space(image_space: spaces.Box, num_achievements: int) -> spaces.Dict:
    """The single-env observation space `{"image": image_space, "unlocked": Box(0, 1, (A,), float32)}`."""
    if num_achievements < 1:
        raise ValueError(f"an unlocked-achievements observation needs num_achievements >= 1, got {num_achievements}")
    unlocked = spaces.Box(0.0, 1.0, (num_achievements,), np.float32)
    return spaces.Dict({IMAGE_KEY: image_space, UNLOCKED_KEY: unlocked})


def with_unlocked(frames: Any, achievements_vector: Any) -> dict[str, np.ndarray]:
    """`{"image": frames (N, 64, 64, 3), "unlocked": (N, A) float32, 1 where the count is > 0}`.

    `achievements_vector` is an info's `(N, A)` achievement counts (or 0/1 flags); ValueError if its rows do
    not match the frames'."""
    frames, vector = np.asarray(to_numpy(frames)), np.asarray(to_numpy(achievements_vector))
    if vector.ndim != 2 or vector.shape[0] != frames.shape[0]:
        raise ValueError(f"achievements_vector must be (N, A) for {frames.shape[0]} frames, got shape {vector.shape}")
    return {IMAGE_KEY: frames, UNLOCKED_KEY: (vector > 0).astype(np.float32)}


def _vector_of(info: dict[str, Any], where: str) -> Any:
    vector = info.get("achievements_vector")
    if vector is None:
        raise ValueError(f"UnlockedObservation: the wrapped env's {where} info has no 'achievements_vector' (a dream "
                         "needs a world model with achievement memory; the real env must be Crafter)")
    return vector


class UnlockedObservation(gymnasium.vector.VectorWrapper):
    """A vector env whose observations are `{"image": frame, "unlocked": (A,) 0/1}` (see the module docstring).

    With SAME_STEP autoreset, `info["final_obs"]` (the batched last frames of the envs that ended) becomes the
    same dict, read from `info["final_info"]["achievements_vector"]`."""

    def __init__(self, env: gymnasium.vector.VectorEnv, num_achievements: int) -> None:
        super().__init__(env)
        image = env.single_observation_space
        if not isinstance(image, spaces.Box):
            raise TypeError(f"UnlockedObservation wraps an env with Box (image) observations, got {image}")
        self.num_achievements = num_achievements
        self.single_observation_space = unlocked_space(image, num_achievements)
        self.observation_space = batch_space(self.single_observation_space, env.num_envs)

    def _observe(self, frames: Any, info: dict[str, Any], where: str) -> dict[str, np.ndarray]:
        obs = with_unlocked(frames, _vector_of(info, where))
        if obs[UNLOCKED_KEY].shape[1] != self.num_achievements:
            raise ValueError(f"UnlockedObservation expects {self.num_achievements} achievements, the env's {where} "
                             f"info has {obs[UNLOCKED_KEY].shape[1]}")
        return obs

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        """The wrapped env's reset, with dict observations."""
        frames, info = self.env.reset(seed=seed, options=options)
        return self._observe(frames, info, "reset"), info

    def step(self, actions):
        """The wrapped env's step, with dict observations (and dict `final_obs`)."""
        frames, rewards, terminated, truncated, info = self.env.step(actions)
        if "final_obs" in info:
            info = {**info, "final_obs": self._observe(info["final_obs"], info.get("final_info", {}), "final")}
        return self._observe(frames, info, "step"), rewards, terminated, truncated, info
