"""`DreamVectorEnv`: a trained world model as a `gymnasium.vector.VectorEnv` of N batched dreams.

One tokenizer and one world model step all N envs per call (see `imagination.py`): rewards from the
reward head, `terminated` sampled from the termination head, `truncated` at `horizon` steps. Finished rows
are reset from real starting contexts, SAME_STEP or NEXT_STEP as declared in `metadata["autoreset_mode"]`;
with DISABLED nothing restarts by itself (`reset(options={"reset_mask": ...})` does) and a finished row
keeps dreaming past its end: what a trainer that masks everything after the first end wants, since it
saves re-encoding and re-priming the rows that end early (most of them, with an untrained end head).
Observations are uint8 (N, 64, 64, 3): numpy by default, or torch tensors on the model's device in tensor
mode (rewards and flags too), which is how the native actor-critic drives it without host copies.

On CPU the frame CNNs run with channels_last weights (switched on for each reset/step and restored after,
unless they already are: a dream that owns its models converts them once) in chunks of 32 rows, with each
GroupNorm + SiLU pair as one fused kernel (`deltasim.models.fused_norm`, built on first use; PyTorch's ops
where it cannot be built); all three are measured in `benchmarks/imagination.py` and can be turned off
(`channels_last=False`, `cnn_chunk=0`, `fused_norm=False`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import gymnasium
import numpy as np
import torch
from einops import rearrange
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from deltasim.dream.imagination import BatchedImagination
from deltasim.dream.starts import StartContexts, StartSource
from deltasim.models.cnn_inference import channels_last_convs
from deltasim.models.fused_norm import fused_group_norm_silu


def parse_autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """An `AutoresetMode` from itself or any spelling of its name or value, case-insensitively
    (`AutoresetMode.SAME_STEP`, "SAME_STEP", "same_step", "SameStep", "same-step")."""
    if isinstance(mode, AutoresetMode):
        return mode
    if isinstance(mode, str):
        key = mode.replace("_", "").replace("-", "").lower()
        for member in AutoresetMode:
            if key in (member.name.replace("_", "").lower(), member.value.lower()):
                return member
    names = ", ".join(m.name for m in AutoresetMode)
    raise ValueError(f"autoreset_mode must be one of {names} (any case), got {mode!r}")


CPU_CNN_CHUNK = 32
"""Default rows per CNN call on CPU (activations of 32 frames stay in cache; fastest measured here)."""


class DreamVectorEnv(gymnasium.vector.VectorEnv):
    """N imagined episodes stepped together by one world model."""

    def __init__(
        self,
        tokenizer,
        world_model,
        starts: StartSource,
        num_envs: int = 1,
        device: str | torch.device = "cpu",
        horizon: int = 1000,
        temperature: float = 1.0,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        tensor_mode: bool = False,
        window_keep: int | None = None,
        render_mode: str | None = "rgb_array",
        env_id: str = "crafter",
        random_tokens: bool = False,
        cnn_chunk: int | None = None,
        channels_last: bool | None = None,
        fused_norm: bool | None = None,
    ) -> None:
        """See the module docstring; `cnn_chunk` / `channels_last` / `fused_norm` None pick the device's
        default (CPU: 32 rows, channels_last, fused GroupNorm + SiLU; otherwise one call, the weights' own
        layout, PyTorch's ops)."""
        for name, value in (("num_envs", num_envs), ("horizon", horizon)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if isinstance(temperature, bool) or not isinstance(temperature, (int, float, np.number)) \
                or not math.isfinite(temperature) or temperature < 0:
            raise ValueError(f"temperature must be a finite number >= 0 (0: most likely tokens), got {temperature!r}")
        num_envs, horizon, temperature = int(num_envs), int(horizon), float(temperature)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.autoreset_mode = parse_autoreset_mode(autoreset_mode)
        self.metadata = {"autoreset_mode": self.autoreset_mode, "render_modes": ["rgb_array"]}
        self.device = torch.device(device)
        self.num_envs, self.horizon, self.tensor_mode = num_envs, horizon, tensor_mode
        self.render_mode, self.env_id, self.starts = render_mode, env_id, starts
        self.random_tokens = random_tokens  # uniform Δ-tokens instead of the transformer's (a diagnostic)
        self.num_actions = world_model.config.num_actions
        self.single_observation_space = spaces.Box(0, 255, (64, 64, 3), np.uint8)
        self.single_action_space = spaces.Discrete(self.num_actions)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        on_cpu = self.device.type == "cpu"
        self.channels_last = on_cpu if channels_last is None else channels_last
        self.fused_norm = on_cpu if fused_norm is None else fused_norm  # applies to channels_last CPU maps only
        cnn_chunk = (CPU_CNN_CHUNK if on_cpu else 0) if cnn_chunk is None else cnn_chunk
        self.dream = BatchedImagination(tokenizer, world_model, num_envs, self.device, temperature, window_keep,
                                        cnn_chunk)
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self._needs_reset = np.zeros(num_envs, dtype=bool)
        self._started = False
        self._seed_generators(None)

    # ------------------------------------------------------------------ seeding and resets
    def _seed_generators(self, seed: int | None) -> None:
        self._np_random, _ = gymnasium.utils.seeding.np_random(seed)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(int(self._np_random.integers(2**62)))

    def _start(self, rows: np.ndarray, contexts: StartContexts | None = None) -> None:
        if len(rows) == 0:
            return
        contexts = contexts if contexts is not None else self.starts.sample(len(rows), self._np_random)
        if len(contexts) != len(rows):
            raise ValueError(f"reset: got {len(contexts)} start contexts for {len(rows)} envs")
        with self.cnn_layout():
            self.dream.start_rows(rows, contexts)
        self.steps[rows] = 0
        self._needs_reset[rows] = False

    @contextmanager
    def cnn_layout(self) -> Iterator[None]:
        """Context: the models' conv weights channels_last while inside (when enabled), restored after, and
        the fused GroupNorm + SiLU kernel allowed (when enabled).

        `reset`/`step` enter it themselves; a caller that steps many times with frozen models (an agent's
        training phase) can hold it around the whole phase so the weights are converted only once."""
        with (
            channels_last_convs(self.dream.tokenizer, self.dream.world_model, enabled=self.channels_last),
            fused_group_norm_silu(self.fused_norm),
        ):
            yield

    def reset(self, *, seed: int | list | None = None, options: dict[str, Any] | None = None):
        """Reset all envs (or only `options["reset_mask"]`'s rows); `options["starts"]` gives the contexts."""
        if isinstance(seed, list | tuple):
            seed = seed[0] if seed else None
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)):
            raise TypeError(f"seed must be a non-negative int or None, got {type(seed).__name__} {seed!r}")
        if seed is not None and seed < 0:
            raise ValueError(f"seed must be a non-negative int or None, got {seed}")
        if seed is not None:
            self._seed_generators(seed)
        options = options or {}
        mask = options.get("reset_mask")
        rows = np.arange(self.num_envs) if mask is None else np.flatnonzero(self._check_mask(mask))
        if not self._started and len(rows) < self.num_envs:
            raise RuntimeError("DreamVectorEnv: the first reset must reset every env")
        self._start(rows, options.get("starts"))
        self._started = True
        return self._observations(), self._infos()

    def _check_mask(self, mask) -> np.ndarray:
        mask = np.asarray(mask.cpu() if isinstance(mask, torch.Tensor) else mask)
        if mask.shape != (self.num_envs,) or mask.dtype != bool:
            raise ValueError(f"reset_mask must be a bool array of shape ({self.num_envs},), got {mask.dtype} "
                             f"{mask.shape}")
        return mask

    # ------------------------------------------------------------------ stepping
    def _check_actions(self, actions) -> torch.Tensor:
        if not isinstance(actions, torch.Tensor):
            try:
                array = np.asarray(actions)
            except (ValueError, OverflowError) as err:  # ragged lists, ints beyond 64 bits
                raise ValueError(f"actions must be an integer array of shape ({self.num_envs},): {err}") from None
            if array.dtype == object or not np.issubdtype(array.dtype, np.integer):
                raise TypeError(f"actions must be integers (Discrete({self.num_actions})), got dtype {array.dtype}")
            if array.dtype.kind == "u" and array.size and array.max() > np.iinfo(np.int64).max:
                raise ValueError(f"actions must lie in [0, {self.num_actions}), got values up to {array.max()}")
            actions = torch.from_numpy(array.astype(np.int64))  # the checks below hold for every integer dtype
        tensor = actions
        if tensor.dtype in (torch.uint16, torch.uint32, torch.uint64):  # few torch ops exist for these
            tensor = tensor.to(torch.int64)  # (a uint64 above 2**63 wraps negative and is refused below)
        if tensor.is_floating_point() or tensor.dtype == torch.bool or tensor.is_complex():
            raise TypeError(f"actions must be integers (Discrete({self.num_actions})), got dtype {tensor.dtype}")
        if tuple(tensor.shape) != (self.num_envs,):
            raise ValueError(f"actions must have shape ({self.num_envs},), got {tuple(tensor.shape)}")
        low, high = torch.stack(torch.aminmax(tensor)).tolist()  # one host read for both bounds
        if low < 0 or high >= self.num_actions:
            raise ValueError(f"actions must lie in [0, {self.num_actions}), got values in [{low}, {high}]")
        return tensor.to(self.device, torch.long)

    def step(self, actions):
        """Step all envs; see the module docstring for the autoreset semantics."""
        if not self._started:
            raise RuntimeError("DreamVectorEnv: call reset() before step()")
        actions = self._check_actions(actions)
        with self.cnn_layout():
            rewards, terminated = self.dream.step(actions, self.generator, random_tokens=self.random_tokens)
        self.steps += 1
        truncated_host = self.steps >= self.horizon
        truncated = torch.as_tensor(truncated_host, device=self.device)
        infos: dict[str, Any] = {}
        if self.autoreset_mode != AutoresetMode.DISABLED:  # DISABLED: finished rows dream on, no host read
            self._autoreset(rewards, terminated, truncated, infos)
        infos.update(self._infos())
        return self._observations(), *self._outputs(rewards, terminated, truncated), infos

    def _autoreset(self, rewards, terminated, truncated, infos: dict[str, Any]) -> None:
        """NEXT_STEP: restart the rows that ended last step (their outputs become the reset's, edited in
        place); SAME_STEP: put the final observations and infos in `infos`, then restart the rows ending now."""
        finished_now = (terminated | truncated).cpu().numpy()
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            rows = np.flatnonzero(self._needs_reset)  # rows that ended last step: this step resets them
            if len(rows):
                self._start(rows)
                rows_dev = torch.as_tensor(rows, device=self.device)
                rewards[rows_dev], terminated[rows_dev], truncated[rows_dev] = 0.0, False, False
                finished_now[rows] = False
            self._needs_reset = finished_now
            return
        rows = np.flatnonzero(finished_now)
        if len(rows):
            infos["final_obs"] = self._observations()
            infos["_final_obs"] = finished_now.copy()
            infos["final_info"] = self._infos()
            infos["_final_info"] = finished_now.copy()
            self._start(rows)

    # ------------------------------------------------------------------ outputs
    def _frames_uint8(self) -> torch.Tensor:
        return rearrange((self.dream.frames * 255).round().to(torch.uint8), "n c h w -> n h w c")

    def _observations(self):
        frames = self._frames_uint8()
        return frames if self.tensor_mode else frames.cpu().numpy()

    def _outputs(self, rewards, terminated, truncated):
        if self.tensor_mode:
            return rewards.float(), terminated.bool(), truncated.bool()
        return (rewards.float().cpu().numpy(), terminated.bool().cpu().numpy(), truncated.bool().cpu().numpy())

    def _infos(self) -> dict[str, Any]:
        infos = {"episode_step": self.steps.copy(), "_episode_step": np.ones(self.num_envs, dtype=bool)}
        if self.dream.num_achievements:  # achievement memory: what each dream has unlocked, as the real env's
            unlocked = self.dream.unlocked.long()  # (N, A) 0/1; a tensor in tensor mode (no host sync)
            infos["achievements_vector"] = unlocked if self.tensor_mode else unlocked.cpu().numpy()
            infos["_achievements_vector"] = np.ones(self.num_envs, dtype=bool)
        return infos

    def render(self):
        """rgb_array: one (64, 64, 3) frame for a single env, else a tiled grid of the batch."""
        if self.render_mode is None:
            return None
        frames = self._frames_uint8().cpu().numpy()  # (N, 64, 64, 3)
        if self.num_envs == 1:
            return frames[0]
        cols = int(np.ceil(np.sqrt(self.num_envs)))
        rows = int(np.ceil(self.num_envs / cols))
        grid = np.zeros((rows * cols, *frames.shape[1:]), dtype=np.uint8)
        grid[: self.num_envs] = frames
        return rearrange(grid, "(r c) h w ch -> (r h) (c w) ch", r=rows, c=cols)

    def render_frames(self) -> np.ndarray:
        """(N, 64, 64, 3) uint8: the current frame of every env."""
        return self._frames_uint8().cpu().numpy()

    def close_extras(self, **kwargs) -> None:
        """Nothing to release beyond Python objects."""
