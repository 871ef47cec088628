"""Resumable training state as safetensors + JSON: optimizer states, counters, RNG states. No pickle.

A torch optimizer's `state_dict()` is a nest of tensors and plain values; we store the tensors flat in a
safetensors file and everything else (param groups, scalars, counters) as JSON metadata, written atomically.
"""

from __future__ import annotations

import json
import os
import random
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from deltasim.checkpoint import CheckpointError, load_state_strict, read_json_header


def _flatten_optimizer(prefix: str, state: dict) -> tuple[dict[str, torch.Tensor], dict]:
    tensors: dict[str, torch.Tensor] = {}
    scalars: dict[str, dict[str, Any]] = {}
    for index, per_param in state["state"].items():
        for key, value in per_param.items():
            if isinstance(value, torch.Tensor):
                tensors[f"{prefix}.{index}.{key}"] = value.detach().cpu().contiguous().clone()
            else:
                scalars.setdefault(str(index), {})[key] = value
    return tensors, {"param_groups": state["param_groups"], "scalars": scalars}


def _unflatten_optimizer(prefix: str, tensors: Mapping[str, torch.Tensor], meta: dict) -> dict:
    state: dict[int, dict[str, Any]] = {}
    for name, tensor in tensors.items():
        if not name.startswith(prefix + "."):
            continue
        index, key = name[len(prefix) + 1 :].split(".", 1)
        state.setdefault(int(index), {})[key] = tensor
    for index, values in meta["scalars"].items():
        state.setdefault(int(index), {}).update(values)
    return {"state": state, "param_groups": meta["param_groups"]}


def rng_state() -> dict[str, Any]:
    """Python, numpy and torch (CPU) global RNG states, JSON-serialisable."""
    np_state = np.random.get_state()
    return {
        "python": [list(x) if isinstance(x, tuple) else x for x in random.getstate()],
        "numpy": [np_state[0], np_state[1].tolist(), *np_state[2:]],
        "torch": torch.get_rng_state().tolist(),
    }


def set_rng_state(state: Mapping[str, Any]) -> None:
    """Restore what `rng_state` returned."""
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    name, keys, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))
    torch.set_rng_state(torch.tensor(state["torch"], dtype=torch.uint8))


def save_training_state(
    path: str | Path,
    optimizers: Mapping[str, torch.optim.Optimizer],
    extra: Mapping[str, Any],
    modules: Mapping[str, torch.nn.Module] | None = None,
) -> None:
    """Atomically write module and optimizer states plus JSON-serialisable `extra` in one file.

    One file, so a crash can never leave models and optimizers from different steps.
    """
    path = Path(path)
    tensors: dict[str, torch.Tensor] = {
        f"module.{component}.{name}": tensor.detach().cpu().contiguous().clone()
        for component, module in (modules or {}).items()
        for name, tensor in module.state_dict().items()
    }
    meta: dict[str, Any] = {"optimizers": {}, "extra": dict(extra)}
    for name, optimizer in optimizers.items():
        flat, opt_meta = _flatten_optimizer(f"optim.{name}", optimizer.state_dict())
        tensors.update(flat)
        meta["optimizers"][name] = opt_meta
    tmp = path.with_name(path.name + ".tmp")
    save_file(tensors, str(tmp), metadata={"format": "deltasim-train-state", "state": json.dumps(meta)})
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_training_state(
    path: str | Path,
    optimizers: Mapping[str, torch.optim.Optimizer],
    modules: Mapping[str, torch.nn.Module] | None = None,
) -> dict[str, Any]:
    """Restore module and optimizer states in place and return the `extra` dict saved beside them."""
    path = Path(path)
    header = read_json_header(path)
    metadata = header.get("__metadata__") or {}
    if metadata.get("format") != "deltasim-train-state":
        raise CheckpointError(f"{path}: not a deltasim training-state file")
    try:
        meta = json.loads(metadata["state"])
        tensors = load_file(str(path))
    except (KeyError, ValueError, OSError, SafetensorError) as err:
        raise CheckpointError(f"{path}: training state is truncated or corrupt ({err}); delete it to restart "
                              "from the last checkpoint") from None
    for component, module in (modules or {}).items():
        prefix = f"module.{component}."
        state = {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}
        load_state_strict(module, state, f"{path} [{component}]")
    for name, optimizer in optimizers.items():
        if name not in meta["optimizers"]:
            raise CheckpointError(f"{path}: no optimizer state for '{name}'")
        optimizer.load_state_dict(_unflatten_optimizer(f"optim.{name}", tensors, meta["optimizers"][name]))
    return meta["extra"]
