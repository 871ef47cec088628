"""`DreamEnv`: the single-env view of a one-row `DreamVectorEnv`, for `gym.make`.

Same spaces as the real env (uint8 (64, 64, 3), Discrete(A)); Python `float` rewards and `bool` flags.
After `terminated` or `truncated`, call `reset()` as with any gymnasium env.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from deltasim.dream.dream_env import DreamVectorEnv


class DreamEnv(gymnasium.Env):
    """One imagined episode at a time."""

    def __init__(self, vector_env: DreamVectorEnv) -> None:
        if vector_env.num_envs != 1 or vector_env.tensor_mode:
            raise ValueError("DreamEnv wraps a numpy-mode DreamVectorEnv with num_envs=1")
        self.vector_env = vector_env
        self.observation_space = vector_env.single_observation_space
        self.action_space = vector_env.single_action_space
        self.metadata = {"render_modes": ["rgb_array"], "render_fps": 15}
        self.render_mode = vector_env.render_mode

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start a new dream from a real context; `seed` makes it reproducible."""
        super().reset(seed=seed)
        obs, info = self.vector_env.reset(seed=seed, options=options)
        return obs[0], {k: v[0] for k, v in info.items() if not k.startswith("_")}

    def step(self, action):
        """One imagined step."""
        if isinstance(action, np.ndarray) and action.shape == ():
            action = action.item()
        if isinstance(action, bool) or not isinstance(action, int | np.integer):
            raise TypeError(f"action must be an int in [0, {self.action_space.n}), got {action!r}")
        obs, rewards, terminated, truncated, info = self.vector_env.step(np.array([action], dtype=np.int64))
        info = {k: v[0] for k, v in info.items() if not k.startswith("_") and not k.startswith("final")}
        return obs[0], float(rewards[0]), bool(terminated[0]), bool(truncated[0]), info

    def render(self):
        """The current frame, (64, 64, 3) uint8."""
        return self.vector_env.render()
