"""Translating between the gymnasium vector-env API and Stable-Baselines3's `VecEnv` conventions.

Gymnasium vector envs return batched values: observations `(num_envs, ...)` (numpy, or torch tensors from a
tensor-mode env), one info dict of batched arrays with `_key` masks, and take one `seed` / `options` for the
whole batch in `reset`. SB3 wants numpy, one info dict per env, and keeps per-env seeds and reset options.
`GymnasiumVecEnvAdapter` (`sb3_adapter.py`) is built from these helpers.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs


def to_numpy(value: Any) -> Any:
    """Torch tensors (any device) -> numpy; dicts per key and tuples per item; anything else unchanged."""
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().numpy()
    if isinstance(value, Mapping):
        return {key: to_numpy(item) for key, item in value.items()}
    if isinstance(value, tuple):
        return tuple(to_numpy(item) for item in value)
    return value


def batch_row(batch: Any, index: int) -> Any:
    """Row `index` of a batched observation/info leaf (ndarray, tensor, sequence, or a dict or tuple
    observation of them), copied."""
    if isinstance(batch, Mapping):
        return {key: batch_row(item, index) for key, item in batch.items()}
    if isinstance(batch, tuple):  # a Tuple space's observation: one batched array per item
        return tuple(batch_row(item, index) for item in batch)
    item = to_numpy(batch)[index]
    return to_numpy(item).copy() if isinstance(item, (np.ndarray, torch.Tensor)) else item


def _leaf_row(value: Any, index: int, num_envs: int) -> Any:
    """Env `index`'s entry of a batched info value; values not batched over envs are shared as they are."""
    value = to_numpy(value)
    if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == num_envs:
        item = value[index]
        return item.copy() if isinstance(item, np.ndarray) else item
    if isinstance(value, (list, tuple)) and len(value) == num_envs:
        return value[index]
    return value


def unbatch_info(info: Mapping[str, Any], num_envs: int) -> list[dict[str, Any]]:
    """A gymnasium vector info (dict of batched arrays with `_key` masks) -> one dict per env.

    Env `i`'s dict holds key `k` only where the mask `info["_k"][i]` is true (no mask: every env has it).
    Nested dicts (e.g. `final_info`) are converted recursively and kept when non-empty. A key `_k` is
    treated as a mask only when `k` is also present.
    """
    if not isinstance(info, Mapping):
        raise TypeError(f"vector env info must be a dict of batched values, got {type(info).__name__}")
    per_env: list[dict[str, Any]] = [{} for _ in range(num_envs)]
    for key, value in info.items():
        if key.startswith("_") and key[1:] in info:
            continue  # a mask, consumed with its key
        mask = info.get(f"_{key}")
        mask = None if mask is None else np.asarray(to_numpy(mask), dtype=bool).reshape(-1)  # (num_envs,)
        if mask is not None and mask.shape != (num_envs,):
            raise ValueError(f"info mask '_{key}' must have shape ({num_envs},), got {mask.shape}")
        nested = unbatch_info(value, num_envs) if isinstance(value, Mapping) else None
        for i in range(num_envs):
            if mask is not None and not mask[i]:
                continue
            if nested is None:
                per_env[i][key] = _leaf_row(value, i, num_envs)
            elif nested[i] or mask is not None:
                per_env[i][key] = nested[i]
    return per_env


def rows_equal(a: VecEnvObs, b: VecEnvObs, mask: np.ndarray) -> bool:
    """Whether the rows selected by the bool `mask` `(num_envs,)` are identical in `a` and `b` (per key of a
    dict observation, per item of a tuple one)."""
    if isinstance(a, Mapping):
        return all(rows_equal(a[key], b[key], mask) for key in a)
    if isinstance(a, tuple):
        return all(rows_equal(x, y, mask) for x, y in zip(a, b, strict=True))
    return bool(np.array_equal(np.asarray(a)[mask], np.asarray(b)[mask]))


def set_rows(dst: VecEnvObs, src: VecEnvObs, mask: np.ndarray) -> VecEnvObs:
    """`dst` with the rows in the bool `mask` `(num_envs,)` taken from `src` (`dst`'s arrays edited in place)."""
    if isinstance(dst, Mapping):
        return {key: set_rows(dst[key], src[key], mask) for key in dst}
    if isinstance(dst, tuple):
        return tuple(set_rows(x, y, mask) for x, y in zip(dst, src, strict=True))
    dst[mask] = np.asarray(src)[mask]
    return dst


def seed_argument(seeds: list[int | None]) -> int | list[int | None] | None:
    """SB3's per-env seeds as the wrapped reset's `seed`: None, the first of consecutive ints, or a list.

    Gymnasium vector envs expand an int seed `s` to `s, s+1, ...`, which is also how SB3's `seed(s)` fills
    its per-env seeds, so that case is passed as the int (vector envs that read only one seed need it).
    """
    if all(seed is None for seed in seeds):
        return None
    if all(seed is not None for seed in seeds) and list(seeds) == list(
        range(seeds[0], seeds[0] + len(seeds))
    ):
        return int(seeds[0])
    return list(seeds)


def options_argument(options: list[dict[str, Any]]) -> dict[str, Any] | None:
    """SB3's per-env reset options as one options dict (a vector env's reset takes one for all envs)."""
    if all(not option for option in options):
        return None
    if any(option != options[0] for option in options[1:]):
        raise ValueError(
            "per-env reset options differ, but a gymnasium vector env's reset(options=...) takes one dict "
            f"for all envs; got {options!r}"
        )
    return dict(options[0])


def read_autoreset_mode(vector_env: gymnasium.vector.VectorEnv) -> AutoresetMode:
    """The `AutoresetMode` a vector env declares in `metadata["autoreset_mode"]`; a clear error if none."""
    mode = (vector_env.metadata or {}).get("autoreset_mode")
    if mode is None:
        raise ValueError(
            f"{type(vector_env).__name__}.metadata lacks 'autoreset_mode': declare "
            "AutoresetMode.SAME_STEP (preferred) or NEXT_STEP so the adapter knows how episodes restart"
        )
    try:
        return AutoresetMode(mode)
    except ValueError:
        raise ValueError(
            f"{type(vector_env).__name__}.metadata['autoreset_mode'] = {mode!r} is not a gymnasium AutoresetMode"
        ) from None
