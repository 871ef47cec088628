"""Optimisation helpers shared by every trainer: AdamW with a minGPT-style decay split, bf16 autocast.

Weight decay applies to Linear (and Conv1d) weights only; convolutions, norms, embeddings and biases get none,
as in the reference system (facts sheet 5.2).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch
from torch import nn

from deltasim.config import OptimConfig


def decay_split(module: nn.Module) -> tuple[list[nn.Parameter], list[nn.Parameter]]:
    """(parameters that get weight decay, parameters that do not)."""
    decay, no_decay, seen = [], [], set()
    for sub in module.modules():
        for name, param in sub.named_parameters(recurse=False):
            if not param.requires_grad or id(param) in seen:
                continue
            seen.add(id(param))
            if name == "weight" and isinstance(sub, nn.Linear | nn.Conv1d):
                decay.append(param)
            else:
                no_decay.append(param)
    return decay, no_decay


def lr_scales(module: nn.Module) -> dict[int, float]:
    """Learning-rate multipliers by parameter id: every parameter of a submodule with an `lr_scale` attribute
    (e.g. `deltasim.models.fovea.Fovea`) gets that multiplier; the others are absent (1)."""
    scales: dict[int, float] = {}
    for sub in module.modules():
        scale = getattr(sub, "lr_scale", None)
        if scale is not None:
            scales.update((id(p), float(scale)) for p in sub.parameters())
    return scales


def make_adamw(module: nn.Module, config: OptimConfig) -> torch.optim.AdamW:
    """AdamW over `module` with decay only on Linear weights. Each group carries its `lr_scale` (`lr_scales`):
    the trainer sets a group's learning rate to the schedule's times that. Without scaled submodules the groups
    are the two of before (decay, no decay), so earlier optimizer states still load."""
    decay, no_decay = decay_split(module)
    scales = lr_scales(module)
    groups = []
    for params, weight_decay in ((decay, config.weight_decay), (no_decay, 0.0)):
        for scale in sorted({scales.get(id(p), 1.0) for p in params} or {1.0}):  # an empty list keeps its group
            members = [p for p in params if scales.get(id(p), 1.0) == scale]
            groups.append({"params": members, "weight_decay": weight_decay, "lr_scale": scale})
    return torch.optim.AdamW(groups, lr=config.lr)


def bf16_autocast_supported(device: torch.device | str) -> bool:
    """Whether bf16 autocast is fast on `device`: CUDA with bf16, or a CPU whose oneDNN has bf16 kernels
    (AVX-512 BF16 / AMX). On other CPUs bf16 convolutions fall back to slow reference kernels (10-45x
    slower than fp32, measured on an AVX2-only EPYC), so autocast is skipped there."""
    device = torch.device(device)
    if device.type == "cuda":
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    if device.type == "cpu":
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    return False


@contextlib.contextmanager
def autocast(device: torch.device | str, enabled: bool) -> Iterator[None]:
    """bf16 autocast on CPU or CUDA when `enabled` and the hardware runs it fast; a no-op otherwise."""
    device_type = torch.device(device).type
    if enabled and bf16_autocast_supported(device):
        with torch.autocast(device_type=device_type, dtype=torch.bfloat16):
            yield
    else:
        yield


def optimizer_step(
    loss: torch.Tensor, module: nn.Module, optimizer: torch.optim.Optimizer, grad_clip: float
) -> float:
    """Backward, clip the gradient norm, step; returns the pre-clip gradient norm."""
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    norm = torch.nn.utils.clip_grad_norm_(module.parameters(), grad_clip)
    optimizer.step()
    return float(norm)


def resolve_device(device: str) -> torch.device:
    """'auto' -> CUDA when available, else CPU; anything else is passed to torch.device, and ValueError
    (naming what is there) for a CUDA device this machine does not have."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        resolved = torch.device(device)
    except (RuntimeError, TypeError) as err:
        raise ValueError(f"--device {device!r} is not a torch device ({err})") from None
    if resolved.type == "cuda":
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if count == 0:
            raise ValueError(f"--device {device}: this machine has no CUDA GPU (torch {torch.__version__}); "
                             "use --device cpu or auto")
        if resolved.index is not None and resolved.index >= count:
            raise ValueError(f"--device {device}: only {count} CUDA device(s) here")
    return resolved
