"""Stable-Baselines3 `VecEnv` over any gymnasium `VectorEnv` (SB3 2.9 refuses gymnasium vector envs).

SB3 expects numpy arrays, same-step autoreset (a finished env's row already shows its reset observation),
`dones = terminated | truncated`, and one info dict per env carrying `terminal_observation` and
`TimeLimit.truncated` for finished envs. The adapter produces exactly that from each autoreset mode of the
wrapped env, read from `metadata["autoreset_mode"]`:

- `SAME_STEP`: the wrapped env already resets in the step that ends an episode; the terminal observation
  and info are read from `info["final_obs"]` / `info["final_info"]`. Cheapest; prefer it.
- `NEXT_STEP` / `DISABLED`: after a step in which some envs finished, the adapter immediately resets only
  those envs with gymnasium's partial-reset protocol, `reset(options={"reset_mask": mask})` (a bool
  `(num_envs,)` array; gymnasium >= 1.1 `SyncVectorEnv`/`AsyncVectorEnv` implement it), so the wrapped env
  never takes its own reset step and SB3 sees same-step semantics (a DISABLED `DreamVectorEnv`'s finished
  rows are thus restarted at once instead of dreaming on). A wrapped env that refuses the option, or
  that ignores it and resets envs outside the mask (detected: their observations change), raises a
  `RuntimeError` asking for `SAME_STEP`.

For episode statistics (`info["episode"]`, SB3's `ep_rew_mean`), wrap the adapter in SB3's `VecMonitor`.
The conversions between the two APIs (infos, observation rows, seeds, options) are in `sb3_conversions.py`.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.env_util import is_wrapped
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from deltasim.dream.sb3_conversions import (
    batch_row,
    options_argument,
    read_autoreset_mode,
    rows_equal,
    seed_argument,
    set_rows,
    to_numpy,
    unbatch_info,
)

__all__ = ["GymnasiumVecEnvAdapter", "SB3VecEnv", "unbatch_info"]  # unbatch_info: re-exported, as before

_FINAL_KEYS = ("final_obs", "final_info")


class GymnasiumVecEnvAdapter(VecEnv):
    """SB3 `VecEnv` view of a gymnasium `VectorEnv` (e.g. `DreamVectorEnv`, `make_real_vector_env(...)`).

    Spaces are the wrapped env's single-env spaces; image observations such as uint8 `(64, 64, 3)` work
    with `CnnPolicy` (SB3 adds `VecTransposeImage`). Observations, rewards (float32) and dones are numpy;
    torch tensors from a tensor-mode env are moved to CPU. Infos: see `step_wait`.

    `seed(s)` then `reset()` passes seeds to the wrapped `reset(seed=...)`: as the int `s` when the seeds
    are SB3's consecutive `s, s+1, ...` (gymnasium vector envs expand an int the same way), else as a list.
    Reset options set by `set_options` go to `reset(options=...)` and must be equal for all envs.

    `get_attr`/`set_attr`/`env_method` act on the wrapped vector env itself, which all envs share:
    `get_attr` returns its attribute once per requested index; `set_attr` sets it (indices must cover
    every env); `env_method` calls the method once, whatever the indices, and repeats the result per index.
    For per-sub-env access use `adapter.vector_env` directly. `env_is_wrapped` is true for all envs when a
    vector wrapper of that class is in the wrapped chain; otherwise, for vector envs holding their
    sub-envs in `.envs` (gymnasium `SyncVectorEnv`), it checks each sub-env; else it is false.
    """

    def __init__(self, vector_env: gymnasium.vector.VectorEnv) -> None:
        if not isinstance(vector_env, gymnasium.vector.VectorEnv):
            raise TypeError(
                f"GymnasiumVecEnvAdapter wraps a gymnasium.vector.VectorEnv, got {type(vector_env).__name__}; "
                "for single gymnasium envs use stable_baselines3's DummyVecEnv"
            )
        self._vector_env = vector_env
        self._autoreset_mode = read_autoreset_mode(vector_env)
        self._actions: Any = None
        super().__init__(
            vector_env.num_envs, vector_env.single_observation_space, vector_env.single_action_space
        )

    @property
    def vector_env(self) -> gymnasium.vector.VectorEnv:
        """The wrapped gymnasium vector env."""
        return self._vector_env

    @property
    def autoreset_mode(self) -> AutoresetMode:
        """The wrapped env's autoreset mode (the adapter presents same-step autoreset whatever it is)."""
        return self._autoreset_mode

    def reset(self) -> VecEnvObs:
        """Reset every env (with the seeds from `seed()` and options from `set_options()`, used once)."""
        seed = seed_argument(self._seeds)
        options = options_argument(self._options)
        obs, info = self._vector_env.reset(seed=seed, options=options)
        self.reset_infos = unbatch_info(info, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        self._actions = None
        return self._check_obs(obs, "reset")

    def step_async(self, actions: np.ndarray) -> None:
        """Validate and store the actions `(num_envs, *action_shape)` for `step_wait`."""
        self._actions = self._check_actions(actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Step every env; returns `(obs, rewards, dones, infos)` with SB3's same-step autoreset.

        A finished env's row of `obs` is its reset observation; its info is the terminal step's info
        (`final_info` in SAME_STEP mode, plus top-level keys it lacks, e.g. `episode` from a vector
        `RecordEpisodeStatistics`) with `terminal_observation`; its reset info goes to `reset_infos[i]`.
        Every info has `TimeLimit.truncated` = truncated and not terminated.
        """
        if self._actions is None:
            raise RuntimeError("GymnasiumVecEnvAdapter.step_wait called without step_async(actions) first")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, info = self._vector_env.step(actions)
        obs = self._check_obs(obs, "step")
        rewards = self._check_flags(rewards, "rewards").astype(np.float32)
        terminated = self._check_flags(terminated, "terminated").astype(bool)
        truncated = self._check_flags(truncated, "truncated").astype(bool)
        dones = terminated | truncated
        infos = unbatch_info(info, self.num_envs)
        for env_info in infos:
            for key in _FINAL_KEYS:
                env_info.pop(key, None)
        finished = np.flatnonzero(dones)
        if self._autoreset_mode == AutoresetMode.SAME_STEP:
            final_obs = info.get("final_obs")
            final_mask = info.get("_final_obs")
            final_infos = unbatch_info(info.get("final_info", {}), self.num_envs)
            for i in finished:
                if final_obs is None or (final_mask is not None and not to_numpy(final_mask)[i]):
                    raise RuntimeError(
                        f"{type(self._vector_env).__name__} declares SAME_STEP autoreset but env {i} finished "
                        "without info['final_obs']"
                    )
                self.reset_infos[i] = infos[i]
                infos[i] = {**infos[i], **final_infos[i], "terminal_observation": batch_row(final_obs, i)}
        elif finished.size:
            for i in finished:
                infos[i]["terminal_observation"] = batch_row(obs, i)
            obs = self._reset_finished(obs, dones)
        for i in range(self.num_envs):
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards, dones, infos

    def _reset_finished(self, obs: VecEnvObs, dones: np.ndarray) -> VecEnvObs:
        """NEXT_STEP/DISABLED: reset the finished envs now (partial reset), return obs with their reset rows."""
        name = type(self._vector_env).__name__
        mode = self._autoreset_mode.name
        try:
            reset_obs, reset_info = self._vector_env.reset(options={"reset_mask": dones.copy()})
        except (TypeError, ValueError, KeyError, NotImplementedError) as error:
            raise RuntimeError(
                f"{name} has {mode} autoreset, so the adapter resets finished envs with "
                f"reset(options={{'reset_mask': mask}}), which it refused ({error!r}); "
                "build the vector env with autoreset_mode=AutoresetMode.SAME_STEP"
            ) from error
        reset_obs = self._check_obs(reset_obs, "reset(options={'reset_mask': ...})")
        keep = ~dones
        if keep.any() and not rows_equal(reset_obs, obs, keep):
            raise RuntimeError(
                f"{name} has {mode} autoreset and ignored reset(options={{'reset_mask': mask}}): envs outside "
                "the mask changed their observation; build the vector env with autoreset_mode=SAME_STEP"
            )
        reset_infos = unbatch_info(reset_info, self.num_envs)
        for i in np.flatnonzero(dones):
            self.reset_infos[i] = reset_infos[i]
        return set_rows(obs, reset_obs, dones)

    def _check_obs(self, obs: Any, where: str) -> VecEnvObs:
        """Batched observations as (copied) numpy, shape-checked against the single observation space."""
        obs = to_numpy(obs)
        space = self.observation_space
        if isinstance(space, spaces.Dict):
            return {
                key: self._check_box(np.array(obs[key]), sub, f"{where} obs[{key!r}]")
                for key, sub in space.items()
            }
        if isinstance(space, spaces.Tuple):
            if not isinstance(obs, tuple) or len(obs) != len(space):
                raise ValueError(f"{type(self._vector_env).__name__} returned {where} obs that is not a "
                                 f"{len(space)}-tuple for its Tuple observation space: {type(obs).__name__}")
            return tuple(
                self._check_box(np.array(item), sub, f"{where} obs[{i}]")
                for i, (item, sub) in enumerate(zip(obs, space, strict=True))
            )
        return self._check_box(np.array(obs), space, f"{where} obs")

    def _check_box(self, array: np.ndarray, space: spaces.Space, what: str) -> np.ndarray:
        expected = (self.num_envs, *space.shape) if space.shape is not None else None
        if expected is not None and array.shape != expected:
            raise ValueError(
                f"{type(self._vector_env).__name__} returned {what} of shape {array.shape}, expected {expected}"
            )
        return array

    def _check_flags(self, values: Any, what: str) -> np.ndarray:
        array = np.asarray(to_numpy(values))
        if array.shape != (self.num_envs,):
            raise ValueError(
                f"{type(self._vector_env).__name__}.step returned {what} of shape {array.shape}, "
                f"expected ({self.num_envs},)"
            )
        return array

    def _check_actions(self, actions: Any) -> Any:
        """Actions as numpy `(num_envs, *action_shape)`; Discrete actions must be integers in range."""
        space = self.action_space
        if isinstance(space, (spaces.Dict, spaces.Tuple)) or space.shape is None:
            return actions
        actions = np.asarray(to_numpy(actions))
        expected = (self.num_envs, *space.shape)
        if actions.shape != expected:
            raise ValueError(
                f"actions must have shape {expected} (num_envs={self.num_envs}, action space {space}), "
                f"got shape {actions.shape}"
            )
        if isinstance(space, spaces.Discrete):
            if not np.issubdtype(actions.dtype, np.integer):
                raise ValueError(f"actions for {space} must be integers, got dtype {actions.dtype}")
            low, high = int(space.start), int(space.start + space.n)
            if actions.size and (actions.min() < low or actions.max() >= high):
                raise ValueError(f"actions for {space} must lie in [{low}, {high}), got {actions.tolist()}")
        return actions

    def close(self) -> None:
        """Close the wrapped vector env."""
        self._vector_env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One rgb frame per env from the wrapped env's `render()` (needs render_mode 'rgb_array')."""
        if self.render_mode != "rgb_array":
            warnings.warn(f"render mode is {self.render_mode!r}; get_images needs 'rgb_array'", stacklevel=2)
            return [None] * self.num_envs
        # DreamVectorEnv.render() tiles the batch into one picture; its render_frames() gives one per env.
        render_frames = getattr(self._vector_env.unwrapped, "render_frames", None)
        frames = to_numpy(render_frames() if callable(render_frames) else self._vector_env.render())
        if frames is None:
            return [None] * self.num_envs
        if isinstance(frames, np.ndarray) and frames.ndim == 4 and frames.shape[0] == self.num_envs:
            return list(frames)
        if isinstance(frames, (list, tuple)) and len(frames) == self.num_envs:
            return [None if frame is None else np.asarray(to_numpy(frame)) for frame in frames]
        raise ValueError(
            f"{type(self._vector_env).__name__}.render() must return one frame per env "
            f"({self.num_envs}), got {type(frames).__name__}"
        )

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The wrapped vector env's attribute, once per requested index (all envs share it)."""
        value = getattr(self._vector_env, attr_name)  # AttributeError as SB3's has_attr expects
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the wrapped vector env; `indices` must cover every env (it is shared)."""
        if sorted(set(self._get_indices(indices))) != list(range(self.num_envs)):
            raise ValueError(
                f"set_attr({attr_name!r}) sets an attribute of the wrapped vector env, shared by all "
                f"{self.num_envs} envs, so indices must be None or all envs, got {indices!r}"
            )
        setattr(self._vector_env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call the wrapped vector env's method once; its result is repeated per requested index."""
        result = getattr(self._vector_env, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gymnasium.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """Whether each env is wrapped in `wrapper_class` (see the class docstring for how it is decided)."""
        targets = list(self._get_indices(indices))
        env: Any = self._vector_env
        while isinstance(env, gymnasium.vector.VectorWrapper):
            if isinstance(env, wrapper_class):
                return [True] * len(targets)
            env = env.env
        sub_envs = getattr(env, "envs", None)
        if isinstance(sub_envs, Sequence) and len(sub_envs) == self.num_envs:
            return [
                isinstance(sub_envs[i], gymnasium.Env) and is_wrapped(sub_envs[i], wrapper_class)
                for i in targets
            ]
        return [False] * len(targets)


SB3VecEnv = GymnasiumVecEnvAdapter
"""Short alias of `GymnasiumVecEnvAdapter`."""
