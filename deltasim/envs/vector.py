"""Vector envs of real environments with explicit, distinct per-env seeds and same-step autoreset.

Autoreset mode is SAME_STEP: when an env's episode ends, the step that ended it already returns the
first observation of the next episode, and the last step's observation and info are in
`info["final_obs"]` / `info["final_info"]`. Every `step()` is then a real transition for every env
(NEXT_STEP would insert a dummy reset step that a collector must skip), which keeps the collector simple.
"""

from __future__ import annotations

import functools
from typing import Any, Literal

import gymnasium
import numpy as np
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv


def spawn_env_seeds(seed: int, num_envs: int) -> list[int]:
    """`num_envs` distinct seeds derived from `seed` (via `SeedSequence.spawn`, so runs with nearby seeds
    do not share envs, unlike `seed + i`)."""
    if num_envs <= 0:
        raise ValueError(f"num_envs must be positive, got {num_envs}")
    children = np.random.SeedSequence(seed).spawn(num_envs)
    return [int(child.generate_state(1, dtype=np.uint32)[0]) for child in children]


def make_real_vector_env(
    name: str,
    num_envs: int,
    seed: int = 0,
    vectorization_mode: Literal["sync", "async"] = "sync",
    **kwargs: Any,
) -> gymnasium.vector.VectorEnv:
    """`num_envs` copies of `make_real_env(name, **kwargs)`, env i seeded with `spawn_env_seeds(seed, n)[i]`.

    `"sync"` steps the envs in this process; `"async"` runs one worker process per env. The first
    `reset()` needs no seed (each env was seeded at construction); later episodes draw new worlds
    from each env's own RNG. Autoreset mode: SAME_STEP (see the module docstring).
    """
    from deltasim.envs import make_real_env

    env_fns = [
        functools.partial(make_real_env, name, seed=s, **kwargs) for s in spawn_env_seeds(seed, num_envs)
    ]
    if vectorization_mode == "sync":
        return SyncVectorEnv(env_fns, autoreset_mode=AutoresetMode.SAME_STEP)
    if vectorization_mode == "async":
        return AsyncVectorEnv(env_fns, autoreset_mode=AutoresetMode.SAME_STEP)
    raise ValueError(f"vectorization_mode must be 'sync' or 'async', got {vectorization_mode!r}")
