"""Dream envs built from a checkpoint, and their Gymnasium registration.

    gym.make("DeltaIris-Crafter-v0", ckpt=PATH, device="cpu")            -> DreamEnv (one gymnasium.Env)
    gym.make_vec("DeltaIris-Crafter-v0", num_envs=N, ckpt=PATH, ...)     -> DreamVectorEnv (one batched model)

Registered on `import deltasim`. Without `ckpt`, the shipped default checkpoint is used when present.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import gymnasium
import torch

from deltasim.checkpoint import Checkpoint, CheckpointError, load_checkpoint
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.dream.dream_env import DreamVectorEnv
from deltasim.dream.single_env import DreamEnv
from deltasim.dream.starts import StartBank, StartContexts, StoreStarts
from deltasim.models.build import WorldModelComponents, build_components
from deltasim.models.cnn_inference import convert_channels_last

DREAM_ENV_IDS: dict[str, str] = {"DeltaIris-Crafter-v0": "crafter", "DeltaIris-Atari-v0": "atari:*"}
"""Registered dream env id -> the real env its checkpoints must be trained on (`family:*`: any game of the
family; the game comes from the checkpoint)."""

def shipped_checkpoint(name: str) -> Path:
    """Where a shipped checkpoint lies: `$DELTASIM_CHECKPOINTS/<name>` if set, else the clone's `checkpoints/`,
    else an installed wheel's `<prefix>/share/deltasim/checkpoints/` (the first that exists; else the clone's)."""
    candidates = [Path(os.environ["DELTASIM_CHECKPOINTS"]) / name] if os.environ.get("DELTASIM_CHECKPOINTS") else []
    candidates += [Path(__file__).resolve().parents[2] / "checkpoints" / name,
                   Path(sys.prefix) / "share" / "deltasim" / "checkpoints" / name]
    return next((path for path in candidates if path.is_file()), candidates[-2])


DEFAULT_CHECKPOINTS: dict[str, Path] = {"crafter": shipped_checkpoint("crafter-cpu.safetensors")}
"""Real env id -> the shipped default checkpoint used when `ckpt` is not given."""


def load_components(ckpt: Checkpoint, device: torch.device | str) -> WorldModelComponents:
    """Tokenizer and world model of a checkpoint, on `device`, in eval mode."""
    components = build_components(ckpt.config)
    ckpt.load_into("tokenizer", components.tokenizer)
    ckpt.load_into("world_model", components.world_model)
    components.tokenizer.eval()
    components.world_model.eval()
    return components.to(device)


def resolve_checkpoint(ckpt: str | Path | Checkpoint | None, env_id: str | None) -> Checkpoint:
    """Load `ckpt` (or the default for `env_id`) and check it was trained on `env_id`; `env_id=None` accepts
    a checkpoint of any env (the look commands take the env from the checkpoint; the default is Crafter's)."""
    if ckpt is None:
        default = DEFAULT_CHECKPOINTS.get(env_id or "crafter")
        if default is None or not default.exists():
            raise CheckpointError(
                f"no ckpt given and no default checkpoint for {env_id!r} at {default}; pass ckpt=PATH "
                "(train one with train_world_model.py)"
            )
        ckpt = default
    if not isinstance(ckpt, Checkpoint):
        if not isinstance(ckpt, str | Path):
            raise TypeError(f"ckpt must be a path to a .safetensors checkpoint, got {type(ckpt).__name__}")
        ckpt = load_checkpoint(ckpt)
    if env_id is not None and not env_matches(ckpt.env_id, env_id):
        raise CheckpointError(f"{ckpt.path}: trained for env {ckpt.env_id!r}, not {env_id!r}")
    return ckpt


def env_matches(trained_on: str, wanted: str) -> bool:
    """Whether a checkpoint trained on `trained_on` serves `wanted` (`atari:*` matches every Atari game)."""
    if wanted.endswith(":*"):
        return trained_on.startswith(wanted[:-1]) and len(trained_on) > len(wanted) - 1
    return trained_on == wanted


def make_dream_vector_env(
    ckpt: str | Path | Checkpoint | None = None,
    num_envs: int = 1,
    device: str | torch.device = "cpu",
    store: str | Path | EpisodeStore | None = None,
    burn_in: int = 5,
    env_id: str | None = "crafter",
    gain_floor: float | None = None,
    **kwargs: Any,
) -> DreamVectorEnv:
    """A `DreamVectorEnv` from a checkpoint. Starts: the checkpoint's bank, or segments of `store`.
    `env_id` is the real env the checkpoint must be trained on (`atari:*`: any game; None: any env).
    `gain_floor` replaces the checkpoint's `world_model.imagined_gain_floor` (imagined positive rewards below it
    are paid as 0).

    Other keyword arguments (horizon, temperature, autoreset_mode, tensor_mode, window_keep, render_mode,
    cnn_chunk, channels_last, fused_norm) go to `DreamVectorEnv`.
    """
    ckpt = resolve_checkpoint(ckpt, env_id)
    device = torch.device(device)
    components = load_components(ckpt, device)
    if gain_floor is not None:
        components.world_model.set_gain_floor(gain_floor)
    wanted = kwargs.get("channels_last")
    if device.type == "cpu" if wanted is None else wanted:  # the env owns these models: convert once
        convert_channels_last(components.tokenizer, components.world_model)
    if store is not None:
        store = store if isinstance(store, EpisodeStore) else EpisodeStore.open(store)
        if store.env_id != ckpt.env_id:
            raise ValueError(f"store {store.root} holds {store.env_id!r} episodes, not {ckpt.env_id!r}")
        starts = StoreStarts(SegmentSampler(store, "train", alpha=ckpt.config.sampler.alpha), burn_in)
    else:
        try:
            starts = StartBank(StartContexts.from_tensors(ckpt.tensors))
        except KeyError:
            raise CheckpointError(f"{ckpt.path}: has no start bank; pass store=PATH to start from real data") \
                from None
    return DreamVectorEnv(components.tokenizer, components.world_model, starts, num_envs=num_envs,
                          device=device, env_id=ckpt.env_id, **kwargs)


def _vector_entry_point(env_id: str):
    def make(num_envs: int = 1, **kwargs: Any) -> DreamVectorEnv:
        return make_dream_vector_env(num_envs=num_envs, env_id=env_id, **kwargs)

    return make


def _single_entry_point(env_id: str):
    def make(**kwargs: Any) -> DreamEnv:
        kwargs.pop("num_envs", None)
        return DreamEnv(make_dream_vector_env(num_envs=1, env_id=env_id, **kwargs))

    return make


def register_dream_envs() -> None:
    """Register every id of `DREAM_ENV_IDS` with gymnasium (idempotent)."""
    for gym_id, env_id in DREAM_ENV_IDS.items():
        if gym_id in gymnasium.registry:
            continue
        gymnasium.register(
            gym_id,
            entry_point=_single_entry_point(env_id),
            vector_entry_point=_vector_entry_point(env_id),
            disable_env_checker=False,
        )
