"""Crafter (Hafner, 2021) as a Gymnasium env: uint8 (64, 64, 3) frames, 17 actions, reward from achievements.

crafter 1.8.3 speaks the old gym API (`reset() -> obs`, `step -> (obs, reward, done, info)`, where `done`
covers both death and the length limit). This wrapper splits `done` into `terminated` (death,
`info["discount"] == 0`) and `truncated` (length limit reached alive), and seeds every world explicitly:
`crafter.Env(seed=None)` draws its seed from numpy's global RNG, so forked vector-env workers would
otherwise all generate the same worlds. Each `reset()` draws a fresh world seed from the env's
`np_random`, so `reset(seed=s)` reproduces the same sequence of worlds and unseeded envs differ.

Crafter is not bit-reproducible for a fixed seed and fixed actions (its objects live in `set`s ordered by
memory address, so creatures move in an order the seed does not fix): two envs seeded alike in one process
and given the same random actions diverged in 20 of 32 seeds, after 11 to 181 steps (median 64); the other 12
stayed identical until the episode ended or for 400 steps (`benchmarks/crafter_reproducibility.py`). The
first frames of a seeded episode are reproducible, long trajectories are not. The dream is: same seed,
actions and thread count give bit-identical dreams (tested).
"""

from __future__ import annotations

import warnings
from typing import Any

import crafter
import gymnasium
import numpy as np
from gymnasium import spaces

ACHIEVEMENTS: tuple[str, ...] = tuple(sorted(crafter.constants.achievements))
"""The 22 Crafter achievements, sorted by name: the order of `info["achievements_vector"]`."""

NUM_ACTIONS = len(crafter.constants.actions)
"""17 discrete actions."""

ACTION_NAMES: tuple[str, ...] = tuple(crafter.constants.actions)
"""Action index -> crafter's action name (0 is `noop`)."""

_MAX_WORLD_SEED = 2**31 - 1


def adjacent_zombie_direction(env: crafter.Env) -> np.ndarray:
    """int64 `(2,)` step from the player to a zombie at Manhattan distance 1 (the one that can hit it, and the
    tile a move toward it faces; the smallest such step if several are), `(0, 0)` when none is."""
    player = env._player
    steps = sorted(tuple(int(v) for v in np.asarray(obj.pos) - np.asarray(player.pos)) for obj in env._world.objects
                   if isinstance(obj, crafter.objects.Zombie) and obj.distance(player) == 1)  # sorted: one answer
    return np.array(steps[0] if steps else (0, 0), dtype=np.int64)


def table_nearby(env: crafter.Env) -> bool:
    """Whether a table stands in the 3x3 tiles around the player: the game's own test for making a tool there
    (`crafter.objects.Player._make`, `world.nearby(pos, 1)`)."""
    materials, _ = env._world.nearby(env._player.pos, 1)
    return "table" in materials


def facing_material(env: crafter.Env) -> str:
    """The material of the tile the player faces (`"tree"`, `"grass"`, ...; `"none"` past the world's edge)."""
    player = env._player
    material, _ = env._world[np.asarray(player.pos) + np.asarray(player.facing)]
    return material or "none"


def numba_active() -> bool:
    """Whether crafter's terrain noise (opensimplex) runs numba-compiled (reset ~0.05 s, not ~0.8 s)."""
    from opensimplex import internals

    return internals.prange is not range


class CrafterEnv(gymnasium.Env):
    """Gymnasium wrapper of `crafter.Env` with explicit seeding and terminated/truncated kept distinct.

    Observations are uint8 `(size, size, 3)` frames, actions `Discrete(17)`. `info` carries
    `achievements` (name -> cumulative count this episode), `inventory` (name -> count),
    `achievements_vector` (int64 `(22,)` counts in the order of `ACHIEVEMENTS`), `discount`
    (0.0 after death, else 1.0), `player_pos`, `adjacent_zombie` (`adjacent_zombie_direction`), `table_nearby`
    (`table_nearby`) and `facing_material` (`facing_material`): privileged state for data-collection tools such as
    `deltasim.data.zombie_fights` and `deltasim.data.tool_crafts`, never an agent's input.

    Args:
        size: observation side length in pixels (crafter's `size`).
        length: episode length limit in steps (`None` or 0: no limit); reaching it alive truncates.
        reward: if False, every reward is 0.0 (achievements are still tracked).
        area: world size in cells.
        view: local view in cells.
        seed: seeds the env's `np_random` at construction, so the first `reset()` without a seed is
            reproducible; `reset(seed=...)` reseeds.
        render_mode: `None` or `"rgb_array"`.
        render_size: side length of `render()` frames; `None` returns the observation itself.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        size: int = 64,
        length: int | None = 10_000,
        reward: bool = True,
        area: tuple[int, int] = (64, 64),
        view: tuple[int, int] = (9, 9),
        seed: int | None = None,
        render_mode: str | None = None,
        render_size: int | None = None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"CrafterEnv: render_mode must be None or 'rgb_array', got {render_mode!r}")
        if size <= 0 or (render_size is not None and render_size <= 0):
            raise ValueError(f"CrafterEnv: size and render_size must be positive, got {size}, {render_size}")
        if length is not None and length < 0:
            raise ValueError(f"CrafterEnv: length must be >= 0 or None, got {length}")
        if not numba_active():
            warnings.warn(
                "numba is not importable: crafter's world generation runs in pure Python (~0.8 s per reset)",
                stacklevel=2,
            )
        self._env = crafter.Env(
            area=tuple(area), view=tuple(view), size=(size, size), reward=reward, length=length or None
        )
        self.observation_space = spaces.Box(0, 255, (size, size, 3), np.uint8)
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        self.render_mode = render_mode
        self.render_size = render_size
        self.length = length
        self._obs: np.ndarray | None = None
        if seed is not None:
            self._np_random, self._np_random_seed = gymnasium.utils.seeding.np_random(seed)

    @property
    def crafter_env(self) -> crafter.Env:
        """The wrapped `crafter.Env` (its `_player`, `_world` are reachable for tests and tools)."""
        return self._env

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start a new episode in a fresh world whose seed is drawn from `np_random` (reseeded by `seed`)."""
        super().reset(seed=seed)
        world_seed = int(self.np_random.integers(0, _MAX_WORLD_SEED))
        # crafter seeds the world from (_seed, _episode): pin both so the world depends on world_seed only.
        self._env._seed = world_seed
        self._env._episode = 0
        self._obs = self._env.reset()
        return self._obs, self._info(discount=1.0)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Take one action; returns `(obs, reward, terminated, truncated, info)` with Python scalars."""
        if self._obs is None:
            raise RuntimeError("CrafterEnv.step called before reset()")
        if not self.action_space.contains(action):
            raise ValueError(f"CrafterEnv: action must be an int in [0, {NUM_ACTIONS}), got {action!r}")
        obs, reward, done, crafter_info = self._env.step(int(action))
        discount = float(crafter_info["discount"])
        terminated = bool(done and discount == 0.0)
        truncated = bool(done and not terminated)
        self._obs = obs
        return obs, float(reward), terminated, truncated, self._info(discount=discount)

    def render(self) -> np.ndarray | None:
        """The current frame as uint8 `(render_size, render_size, 3)` (the observation if no render_size)."""
        if self.render_mode is None:
            return None
        if self._obs is None:
            raise RuntimeError("CrafterEnv.render called before reset()")
        if self.render_size is None or self.render_size == self.observation_space.shape[0]:
            return self._obs.copy()
        return self._env.render((self.render_size, self.render_size))

    def _info(self, discount: float) -> dict[str, Any]:
        player = self._env._player
        achievements = dict(player.achievements)
        return {
            "achievements": achievements,
            "inventory": dict(player.inventory),
            "achievements_vector": np.array([achievements[a] for a in ACHIEVEMENTS], dtype=np.int64),
            "discount": discount,
            "player_pos": np.array(player.pos, dtype=np.int64),
            "adjacent_zombie": adjacent_zombie_direction(self._env),
            "table_nearby": table_nearby(self._env),
            "facing_material": facing_material(self._env),
        }
