"""Atari 100k games (ALE via ale-py) as Gymnasium envs with the Delta-IRIS / IRIS preprocessing protocol.

The wrapper stack, innermost first (baselines-style, as in the reference `make_atari`):

1. `ALE/<Game>-v5` with `frameskip=1`, `repeat_action_probability=0.0` (no sticky actions, i.e.
   NoFrameskip-v4 dynamics), the minimal action set and no ALE-side frame limit;
2. `RawFrameLimit`: truncates after 20 000 (train) / 108 000 (test) raw frames since the real game reset;
3. `NoopReset`: U{1..30} no-op frames after a real reset in train mode, exactly 1 in test mode;
4. `MaxAndSkip`: each action repeated 4 times, rewards summed; the last two raw frames are resized to
   `size x size` RGB (PIL bilinear; not grayscale) and their pixel-wise max is the observation. Only
   the frames it returns are resized (2 per agent step, 1 per reset): the observations equal those of
   resizing every raw frame first (`ResizeFrame` innermost), at half the resizing cost or less;
5. `EpisodicLife` (train mode only): losing a life ends the episode (`terminated`); the game itself is
   reset only after a real game over or a time-limit truncation.

Rewards are not clipped (the world model uses sign classes). `info` carries `lives`, `raw_frames`
(raw frames since the real game reset: the time-limit counter), ALE's `episode_frame_number` and
`frame_number`, and on reset `noops` (no-op frames taken by `NoopReset` at this reset; 0 when an
`EpisodicLife` reset continues the game after a lost life).
"""

from __future__ import annotations

from typing import Any, Literal

import ale_py
import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import RecordConstructorArgs
from PIL import Image

gymnasium.register_envs(ale_py)

ATARI_100K_GAMES: tuple[str, ...] = (
    "Alien", "Amidar", "Assault", "Asterix", "BankHeist", "BattleZone", "Boxing", "Breakout",
    "ChopperCommand", "CrazyClimber", "DemonAttack", "Freeway", "Frostbite", "Gopher", "Hero", "Jamesbond",
    "Kangaroo", "Krull", "KungFuMaster", "MsPacman", "Pong", "PrivateEye", "Qbert", "RoadRunner",
    "Seaquest", "UpNDown",
)  # fmt: skip
"""The 26 games of the Atari 100k benchmark (Kaiser et al., 2020), in ALE's CamelCase spelling."""

TRAIN_MAX_RAW_FRAMES = 20_000
"""Train-mode time limit in raw frames (5 000 agent steps)."""

TEST_MAX_RAW_FRAMES = 108_000
"""Test-mode time limit in raw frames (30 minutes of play, 27 000 agent steps)."""

NOOP_MAX = 30
"""Train mode starts each game with U{1..NOOP_MAX} no-op frames; test mode with exactly 1."""

FRAME_SKIP = 4
"""Raw frames per agent step."""

NOOP_ACTION = 0
"""Index of NOOP in every minimal action set (checked at construction)."""


def canonical_game_name(game: str) -> str:
    """The Atari 100k spelling of `game` (case-insensitive, e.g. `"breakout"` -> `"Breakout"`)."""
    by_lower = {g.lower(): g for g in ATARI_100K_GAMES}
    if game.lower() not in by_lower:
        raise ValueError(f"unknown Atari 100k game {game!r}; known games: {', '.join(ATARI_100K_GAMES)}")
    return by_lower[game.lower()]


def resize_frame(frame: np.ndarray, size: int) -> np.ndarray:
    """uint8 `(H, W, 3)` -> uint8 `(size, size, 3)` with PIL's bilinear filter."""
    return np.asarray(Image.fromarray(frame).resize((size, size), Image.Resampling.BILINEAR))


class ResizeFrame(gymnasium.ObservationWrapper, RecordConstructorArgs):
    """Resizes every raw RGB frame to uint8 `(size, size, 3)` (PIL bilinear). Not in `make_atari_env`'s
    stack (`MaxAndSkip(size=...)` resizes only the frames it keeps); the reference for that stack."""

    def __init__(self, env: gymnasium.Env, size: int = 64) -> None:
        if size <= 0:
            raise ValueError(f"ResizeFrame: size must be positive, got {size}")
        RecordConstructorArgs.__init__(self, size=size)
        gymnasium.ObservationWrapper.__init__(self, env)
        self.size = size
        self.observation_space = spaces.Box(0, 255, (size, size, 3), np.uint8)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """The resized frame."""
        return resize_frame(observation, self.size)


class RawFrameLimit(gymnasium.Wrapper, RecordConstructorArgs):
    """Truncates once `max_raw_frames` raw frames have passed since the last reset; counts them in
    `info["raw_frames"]` (below `NoopReset`, so the no-op frames count too)."""

    def __init__(self, env: gymnasium.Env, max_raw_frames: int) -> None:
        if max_raw_frames <= 0:
            raise ValueError(f"RawFrameLimit: max_raw_frames must be positive, got {max_raw_frames}")
        RecordConstructorArgs.__init__(self, max_raw_frames=max_raw_frames)
        gymnasium.Wrapper.__init__(self, env)
        self.max_raw_frames = max_raw_frames
        self._raw_frames = 0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset the inner env and the frame counter."""
        obs, info = self.env.reset(**kwargs)
        self._raw_frames = 0
        return obs, {**info, "raw_frames": 0}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """One raw frame; `truncated` once the limit is reached."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._raw_frames += 1
        truncated = bool(truncated or self._raw_frames >= self.max_raw_frames)
        return obs, reward, terminated, truncated, {**info, "raw_frames": self._raw_frames}


class NoopReset(gymnasium.Wrapper, RecordConstructorArgs):
    """After each reset, takes U{1..noop_max} no-op frames (drawn from the base env's `np_random`);
    the count is `info["noops"]`. If the game ends during the no-ops, it is reset and they start over."""

    def __init__(self, env: gymnasium.Env, noop_max: int = NOOP_MAX) -> None:
        if noop_max < 1:
            raise ValueError(f"NoopReset: noop_max must be >= 1, got {noop_max}")
        RecordConstructorArgs.__init__(self, noop_max=noop_max)
        gymnasium.Wrapper.__init__(self, env)
        self.noop_max = noop_max

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset, then the no-ops."""
        obs, info = self.env.reset(**kwargs)
        kwargs.pop("seed", None)  # a restart after a game over during the no-ops must not reseed
        noops = int(self.env.unwrapped.np_random.integers(1, self.noop_max + 1))
        for _ in range(noops):
            obs, _, terminated, truncated, info = self.env.step(NOOP_ACTION)
            if terminated or truncated:
                obs, info = self.env.reset(**kwargs)
        return obs, {**info, "noops": noops}


class MaxAndSkip(gymnasium.Wrapper, RecordConstructorArgs):
    """Repeats each action `skip` times (stopping early when the episode ends), sums the rewards and
    returns the pixel-wise max of the last two frames (removes Atari sprite flicker).

    With `size`, the raw frames it returns (the last two of a step, the reset frame) are first resized
    to uint8 `(size, size, 3)` (`resize_frame`), so the max is over resized frames, exactly as with a
    `ResizeFrame` below this wrapper, without resizing the frames that the max discards."""

    def __init__(self, env: gymnasium.Env, skip: int = FRAME_SKIP, size: int | None = None) -> None:
        if skip < 1:
            raise ValueError(f"MaxAndSkip: skip must be >= 1, got {skip}")
        if size is not None and size <= 0:
            raise ValueError(f"MaxAndSkip: size must be positive or None, got {size}")
        RecordConstructorArgs.__init__(self, skip=skip, size=size)
        gymnasium.Wrapper.__init__(self, env)
        self.skip = skip
        self.size = size
        if size is not None:
            self.observation_space = spaces.Box(0, 255, (size, size, 3), np.uint8)

    def _frame(self, frame: np.ndarray) -> np.ndarray:
        return frame if self.size is None else resize_frame(frame, self.size)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the inner env; the (resized) reset frame."""
        obs, info = self.env.reset(**kwargs)
        return self._frame(obs), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """`skip` raw frames with the same action."""
        total_reward = 0.0
        last_two: list[np.ndarray] = []  # raw frames, each (H, W, 3)
        for _ in range(self.skip):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total_reward += float(reward)
            last_two = [*last_two[-1:], obs]
            if terminated or truncated:
                break
        frames = [self._frame(frame) for frame in last_two]  # each (size, size, 3) if resizing
        pooled = frames[0] if len(frames) == 1 else np.maximum(frames[0], frames[1])
        return pooled, total_reward, bool(terminated), bool(truncated), info


class EpisodicLife(gymnasium.Wrapper, RecordConstructorArgs):
    """Ends the episode (`terminated`) when a life is lost; the next `reset()` continues the same game
    with one no-op step. Any other reset (after a game over, a truncation, a reset mid-episode, or
    `reset(seed=...)` / `reset(options=...)`) really resets the game."""

    def __init__(self, env: gymnasium.Env) -> None:
        RecordConstructorArgs.__init__(self)
        gymnasium.Wrapper.__init__(self, env)
        self._lives = 0
        self._continue_game = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        """A no-op step that continues the game after a lost life, else a real reset."""
        continue_game, self._continue_game = self._continue_game, False
        if continue_game and seed is None and options is None:
            obs, _, terminated, truncated, info = self.env.step(NOOP_ACTION)
            if not (terminated or truncated):
                self._lives = info["lives"]
                return obs, {**info, "noops": 0}
        obs, info = self.env.reset(seed=seed, options=options)
        self._lives = info["lives"]
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """One step; `terminated` also when `info["lives"]` dropped (and is still > 0)."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        lives = info["lives"]
        life_lost = 0 < lives < self._lives
        self._lives = lives
        self._continue_game = bool(life_lost and not (terminated or truncated))
        return obs, reward, bool(terminated or life_lost), truncated, info


def make_atari_env(
    game: str,
    mode: Literal["train", "test"] = "train",
    seed: int | None = None,
    size: int = 64,
    max_raw_frames: int | None = None,
    render_mode: str | None = None,
) -> gymnasium.Env:
    """One Atari 100k game with the paper's protocol for `mode` (see the module docstring).

    Args:
        game: one of `ATARI_100K_GAMES` (case-insensitive).
        mode: `"train"` (episodic life, U{1..30} no-ops, 20 000-frame limit) or `"test"` (full games,
            1 no-op, 108 000-frame limit).
        seed: seeds ALE and the no-op RNG at construction, so the first `reset()` without a seed is
            reproducible; `reset(seed=...)` reseeds both.
        size: side of the square RGB observation.
        max_raw_frames: overrides the mode's time limit (in raw frames).
        render_mode: `None` or `"rgb_array"` (`render()` returns the raw 210x160 ALE frame).
    """
    if mode not in ("train", "test"):
        raise ValueError(f"Atari env mode must be 'train' or 'test', got {mode!r}")
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"Atari env render_mode must be None or 'rgb_array', got {render_mode!r}")
    if size <= 0:
        raise ValueError(f"Atari env size must be positive, got {size}")
    game = canonical_game_name(game)
    train = mode == "train"
    noop_max = NOOP_MAX if train else 1
    if max_raw_frames is None:
        max_raw_frames = TRAIN_MAX_RAW_FRAMES if train else TEST_MAX_RAW_FRAMES
    if max_raw_frames <= noop_max:
        raise ValueError(
            f"Atari env max_raw_frames must exceed the {noop_max} reset no-ops, got {max_raw_frames}"
        )
    env = gymnasium.make(
        f"ALE/{game}-v5",
        frameskip=1,
        repeat_action_probability=0.0,
        full_action_space=False,
        max_num_frames_per_episode=None,
        render_mode=render_mode,
    )
    base = env.unwrapped
    if base.get_action_meanings()[NOOP_ACTION] != "NOOP":
        raise RuntimeError(
            f"{game}: action {NOOP_ACTION} is {base.get_action_meanings()[NOOP_ACTION]}, not NOOP"
        )
    if seed is not None:
        base.seed_game(seed)
        base.load_game()
    env = RawFrameLimit(env, max_raw_frames)
    env = NoopReset(env, noop_max)
    env = MaxAndSkip(env, FRAME_SKIP, size=size)
    if train:
        env = EpisodicLife(env)
    return env
