"""Checkpoints: one safetensors file of tensors plus JSON metadata. Nothing is ever unpickled.

Tensor names carry a component prefix (`tokenizer.`, `world_model.`, `actor_critic.`, `start_bank.`). The
safetensors metadata holds the format name and version, the full config as JSON, the env id and the training
provenance. Loading validates all of it and names the file and the problem when something is off.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from deltasim.config import DeltaIrisConfig

FORMAT = "deltasim-checkpoint"
FORMAT_VERSION = 1


class CheckpointError(Exception):
    """A checkpoint that is missing, unreadable, of an unknown format, or does not match its config."""


@dataclass
class Checkpoint:
    """The content of a checkpoint file."""

    path: Path
    """Where it was read from."""
    config: DeltaIrisConfig
    """The full config the tensors were trained with."""
    env_id: str
    """The real environment the model was trained on."""
    tensors: dict[str, torch.Tensor]
    """All tensors, by prefixed name."""
    provenance: dict[str, Any] = field(default_factory=dict)
    """Training provenance: frames collected, epochs, data store, command line."""

    def components(self) -> set[str]:
        """The component prefixes present (e.g. {"tokenizer", "world_model"})."""
        return {name.split(".", 1)[0] for name in self.tensors}

    def state_dict(self, component: str) -> dict[str, torch.Tensor]:
        """The tensors of one component, prefix removed; CheckpointError if the component is absent."""
        prefix = component + "."
        state = {k[len(prefix) :]: v for k, v in self.tensors.items() if k.startswith(prefix)}
        if not state:
            raise CheckpointError(
                f"{self.path}: has no '{component}' tensors (it holds {sorted(self.components())})"
            )
        return state

    def load_into(self, component: str, module: nn.Module) -> None:
        """Load one component into `module`, failing clearly on missing, unexpected or mis-shaped tensors."""
        load_state_strict(module, self.state_dict(component), f"{self.path} [{component}]")

    def save_as(self, path: str | Path, provenance: Mapping[str, Any] | None = None) -> Path:
        """Write this checkpoint's config and tensors, unchanged, to `path` with `provenance` (default: its own):
        a re-save that names where a file came from without rebuilding its modules."""
        return save_tensors(path, self.config, self.tensors, self.provenance if provenance is None else provenance)


def load_state_strict(module: nn.Module, state: Mapping[str, torch.Tensor], where: str) -> None:
    """`module.load_state_dict(state)` with shape checks first and an error that names `where`."""
    expected = module.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    mismatched = [
        f"{k}: file {tuple(state[k].shape)} vs model {tuple(expected[k].shape)}"
        for k in expected
        if k in state and state[k].shape != expected[k].shape
    ]
    problems = []
    if missing:
        problems.append(f"missing tensors {missing[:5]}{' ...' if len(missing) > 5 else ''}")
    if unexpected:
        problems.append(f"unexpected tensors {unexpected[:5]}{' ...' if len(unexpected) > 5 else ''}")
    if mismatched:
        problems.append("shapes do not match the config: " + "; ".join(mismatched[:5]))
    if problems:
        raise CheckpointError(f"{where}: " + "; ".join(problems))
    module.load_state_dict(dict(state))


def save_checkpoint(
    path: str | Path,
    config: DeltaIrisConfig,
    modules: Mapping[str, nn.Module],
    extra_tensors: Mapping[str, torch.Tensor] | None = None,
    provenance: Mapping[str, Any] | None = None,
) -> Path:
    """Write modules (by component name) and extra tensors (already prefixed) atomically to `path`."""
    tensors = {f"{component}.{name}": tensor for component, module in modules.items()
               for name, tensor in module.state_dict().items()}
    return save_tensors(path, config, {**tensors, **(extra_tensors or {})}, provenance)


def save_tensors(
    path: str | Path,
    config: DeltaIrisConfig,
    tensors: Mapping[str, torch.Tensor],
    provenance: Mapping[str, Any] | None = None,
) -> Path:
    """Write prefixed tensors with `config` and `provenance` as a checkpoint, atomically (a temporary file
    renamed over `path`), so a crash mid-write never leaves a half-written checkpoint."""
    path = Path(path)
    tensors = {name: t.detach().to("cpu").contiguous().clone() for name, t in tensors.items()}
    metadata = {
        "format": FORMAT,
        "format_version": str(FORMAT_VERSION),
        "config": config.to_json(),
        "env_id": config.env_id,
        "provenance": json.dumps(dict(provenance or {}), sort_keys=True, default=str),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    save_file(tensors, str(tmp), metadata=metadata)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def read_json_header(path: str | Path) -> dict[str, Any]:
    """The JSON header of a safetensors file (tensor index and `__metadata__`), without loading tensors."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: file not found")
    try:
        with open(path, "rb") as f:
            header_len = int.from_bytes(f.read(8), "little")
            if header_len <= 0 or header_len > 100_000_000:
                raise ValueError("bad header length")
            return json.loads(f.read(header_len))
    except (ValueError, OSError) as err:
        raise CheckpointError(f"{path}: not a safetensors file ({err})") from err


def read_metadata(path: str | Path) -> dict[str, str]:
    """The validated deltasim metadata of checkpoint `path`, without loading tensors."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint file not found")
    metadata = read_json_header(path).get("__metadata__") or {}
    if metadata.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a deltasim checkpoint (format {metadata.get('format')!r})")
    if metadata.get("format_version") != str(FORMAT_VERSION):
        raise CheckpointError(
            f"{path}: unknown checkpoint format version {metadata.get('format_version')!r} "
            f"(this deltasim reads version {FORMAT_VERSION})"
        )
    return metadata


def load_checkpoint(path: str | Path, device: str | torch.device = "cpu") -> Checkpoint:
    """Read and validate a checkpoint; CheckpointError names the file and the problem."""
    path = Path(path)
    metadata = read_metadata(path)
    try:
        config = DeltaIrisConfig.from_json(metadata["config"])
        provenance = json.loads(metadata.get("provenance", "{}"))
    except (KeyError, ValueError, TypeError) as err:
        raise CheckpointError(f"{path}: config in the metadata is invalid ({err})") from err
    try:
        tensors = load_file(str(path), device=str(device))
    except (SafetensorError, OSError) as err:
        raise CheckpointError(f"{path}: tensors are unreadable ({err})") from err
    env_id = metadata.get("env_id")
    if env_id != config.env_id:
        raise CheckpointError(
            f"{path}: metadata says env {env_id!r} but its config says {config.env_id!r}; the file was edited "
            "or written by something other than deltasim"
        )
    bad = [name for name, t in tensors.items() if t.is_floating_point() and not torch.isfinite(t).all()]
    if bad:
        more = f" and {len(bad) - 3} more" if len(bad) > 3 else ""
        raise CheckpointError(f"{path}: non-finite (NaN or inf) values in {', '.join(bad[:3])}{more}")
    return Checkpoint(path=path, config=config, env_id=env_id, tensors=tensors, provenance=provenance)
