"""Videos of dreams: real vs dreamed side by side, a grid of dreams from one start, and the paper's
disentanglement figure (the same start and actions with Δ-tokens from the transformer vs uniform at random).

Every video starts from a real context: `burn_in` real Crafter transitions prime the world model, then the
dream continues with the actions the real rollout took (so "real vs dream" compare like for like).
Written as MP4 (imageio-ffmpeg) or GIF, chosen by the file suffix.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import imageio.v2 as imageio
import numpy as np
import torch
from einops import rearrange

from deltasim.dream.registration import make_dream_vector_env, resolve_checkpoint
from deltasim.dream.starts import StartContexts
from deltasim.envs import make_real_env
from deltasim.labels import label_band

VideoKind = Literal["compare", "grid", "disentangle"]


def write_video(frames: np.ndarray, path: str | Path, fps: int = 15, scale: int = 4,
                labels: list[str] | None = None) -> Path:
    """Write uint8 frames (T, H, W, 3), upscaled `scale`x (nearest), as .mp4 or .gif; `labels` puts a band
    above with one label per equal-width panel (e.g. ["real", "dream"])."""
    path = Path(path)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or len(frames) == 0:
        raise ValueError(f"write_video: expected uint8 (T, H, W, 3) frames, got {frames.dtype} {frames.shape}")
    frames = frames.repeat(scale, axis=1).repeat(scale, axis=2)
    if labels:
        band = label_band(frames.shape[2], labels)  # (B, W, 3)
        frames = np.concatenate([np.broadcast_to(band, (len(frames), *band.shape)), frames], axis=1)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, list(frames), duration=1000 / fps, loop=0)
    elif path.suffix.lower() == ".mp4":
        imageio.mimsave(path, list(frames), fps=fps, macro_block_size=1)
    else:
        raise ValueError(f"write_video: {path} must end in .mp4 or .gif")
    return path


def real_rollout(steps: int, seed: int, length: int | None = None,
                 env_id: str = "crafter") -> tuple[np.ndarray, np.ndarray]:
    """Random actions in a real env: frames (T+1, 64, 64, 3) and actions (T,), T <= steps (stops at the end)."""
    env = make_real_env(env_id, **({} if length is None else {"length": length}))
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    frames, actions = [obs], []
    for _ in range(steps):
        action = int(rng.integers(env.action_space.n))
        obs, _, terminated, truncated, _ = env.step(action)
        frames.append(obs)
        actions.append(action)
        if terminated or truncated:
            break
    env.close()
    return np.stack(frames), np.array(actions, dtype=np.int64)


def _context(frames: np.ndarray, actions: np.ndarray, burn_in: int, copies: int) -> StartContexts:
    ctx_frames = torch.as_tensor(frames[: burn_in + 1])[None].repeat(copies, 1, 1, 1, 1)
    ctx_actions = torch.as_tensor(actions[:burn_in])[None].repeat(copies, 1)
    return StartContexts(ctx_frames, ctx_actions, torch.ones(copies, burn_in + 1, dtype=torch.bool))


def dream_from_real(ckpt, frames: np.ndarray, actions: np.ndarray, burn_in: int, copies: int = 1,
                    seed: int = 0, device: str = "cpu", random_tokens: bool = False) -> np.ndarray:
    """Dream `copies` continuations of a real rollout's start with its later actions: (copies, T', 64, 64, 3)."""
    env = make_dream_vector_env(ckpt, num_envs=copies, device=device, horizon=10**9, random_tokens=random_tokens,
                                env_id=None)
    obs, _ = env.reset(seed=seed, options={"starts": _context(frames, actions, burn_in, copies)})
    dreamed = [obs]
    for action in actions[burn_in:]:
        obs, *_ = env.step(np.full(copies, action, dtype=np.int64))  # dream episodes never cut the video
        dreamed.append(obs)
    return np.stack(dreamed, axis=1)


def _separator(frames: np.ndarray, axis: int) -> np.ndarray:
    shape = list(frames.shape)
    shape[axis] = 2
    return np.full(shape, 255, dtype=np.uint8)


def make_video(ckpt, out: str | Path, kind: VideoKind = "compare", steps: int = 60, burn_in: int = 5,
               n: int = 4, seed: int = 0, fps: int = 15, scale: int = 4, device: str = "cpu") -> tuple[Path, int]:
    """Render one video of the checkpoint's env (Crafter or an Atari game); returns (path, frames)."""
    ckpt = resolve_checkpoint(ckpt, None)
    frames, actions = real_rollout(burn_in + steps, seed, env_id=ckpt.env_id)
    if len(actions) <= burn_in:
        raise RuntimeError(f"the real episode ended after {len(actions)} steps, before the {burn_in} burn-in steps")
    real = frames[burn_in:]  # (T', 64, 64, 3): the real continuation, aligned with the dream
    if kind == "compare":
        dream = dream_from_real(ckpt, frames, actions, burn_in, 1, seed, device)[0]
        video = np.concatenate([real, _separator(real, 2), dream], axis=2)
        labels = ["real", "dream"]
    elif kind == "grid":
        dreams = dream_from_real(ckpt, frames, actions, burn_in, n, seed, device)  # (n, T', H, W, 3)
        cols = int(np.ceil(np.sqrt(n)))
        rows = int(np.ceil(n / cols))
        pad = np.zeros((rows * cols - n, *dreams.shape[1:]), dtype=np.uint8)
        video = rearrange(np.concatenate([dreams, pad]), "(r c) t h w ch -> t (r h) (c w) ch", r=rows, c=cols)
        labels = [f"{n} dreams, same start and actions"]
    elif kind == "disentangle":
        model = dream_from_real(ckpt, frames, actions, burn_in, 1, seed, device)[0]
        uniform = dream_from_real(ckpt, frames, actions, burn_in, 1, seed, device, random_tokens=True)[0]
        video = np.concatenate([model, _separator(model, 2), uniform], axis=2)
        labels = ["model tokens", "random tokens"]
    else:
        raise ValueError(f"unknown video kind {kind!r}; choose compare, grid or disentangle")
    path = write_video(np.ascontiguousarray(video), out, fps=fps, scale=scale, labels=labels)
    return path, len(video)
