"""Real environments as Gymnasium envs, built by name: `make_real_env("crafter")`, `make_real_vector_env`.

Names are looked up in two registries: exact names (`"crafter"`) and prefixed families
(`"atari:<Game>"`, e.g. `"atari:Breakout"`), so a new env is one entry in a dict.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium

from deltasim.envs.vector import make_real_vector_env, spawn_env_seeds


def _make_crafter(**kwargs: Any) -> gymnasium.Env:
    from deltasim.envs.crafter import CrafterEnv

    return CrafterEnv(**kwargs)


def _make_atari(game: str, **kwargs: Any) -> gymnasium.Env:
    from deltasim.envs.atari import make_atari_env

    return make_atari_env(game, **kwargs)


REAL_ENVS: dict[str, Callable[..., gymnasium.Env]] = {"crafter": _make_crafter}
"""Exact env name -> factory taking the env's keyword arguments."""

REAL_ENV_FAMILIES: dict[str, Callable[..., gymnasium.Env]] = {"atari": _make_atari}
"""Prefix of `"<prefix>:<variant>"` names -> factory taking the variant then keyword arguments."""


def known_env_names() -> list[str]:
    """The accepted names: exact names and `<family>:<Variant>` patterns."""
    return sorted(REAL_ENVS) + [f"{family}:<Game>" for family in sorted(REAL_ENV_FAMILIES)]


def make_real_env(name: str, **kwargs: Any) -> gymnasium.Env:
    """Build one real environment by name (`"crafter"`, `"atari:Breakout"`); kwargs go to the env.

    Atari kwargs: `mode` ("train" | "test"), `seed`, `size`, `max_raw_frames`, `render_mode`
    (see `deltasim.envs.atari.make_atari_env`)."""
    if name in REAL_ENVS:
        return REAL_ENVS[name](**kwargs)
    family, sep, variant = name.partition(":")
    if sep and family in REAL_ENV_FAMILIES:
        if not variant:
            raise ValueError(f"env name {name!r} lacks the variant after ':' (e.g. 'atari:Breakout')")
        return REAL_ENV_FAMILIES[family](variant, **kwargs)
    raise ValueError(f"unknown env name {name!r}; known names: {', '.join(known_env_names())}")


def split_env_kwargs(name: str, split: str, length: int | None = None) -> dict[str, Any]:
    """Env keyword arguments for the train or test split: Crafter takes an episode `length`; Atari takes
    `mode` (train: noop 1-30, episodic life, 20k raw frames; test: 1 noop, full games, 108k) and a
    `max_raw_frames` override."""
    if split not in ("train", "test"):
        raise ValueError(f"split must be 'train' or 'test', got {split!r}")
    if name.startswith("atari:"):
        return {"mode": split, **({} if length is None else {"max_raw_frames": length})}
    return {} if length is None else {"length": length}


__all__ = [
    "split_env_kwargs",
    "REAL_ENVS",
    "REAL_ENV_FAMILIES",
    "known_env_names",
    "make_real_env",
    "make_real_vector_env",
    "spawn_env_seeds",
]
