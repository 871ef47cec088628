"""Running the frame CNNs fast on CPU: channels_last weights and row chunks, at inference and training time.

On CPU, oneDNN convolutions run 1.3-1.7x faster on channels_last (NHWC) tensors, and a batch of a few
hundred 64x64 frames is faster in chunks of ~32 rows whose activations stay in cache than in one call
(`benchmarks/imagination.py`). A training step of an 8- to 64-channel 3x3 convolution is 1.3-2.9x faster
channels_last (`benchmarks/conv_ceiling.py`), but PyTorch's GroupNorm + SiLU is 1.3-5x slower there, so the
trainers take channels_last only together with the fused GroupNorm + SiLU kernel and its backward
(`training_layout`, `deltasim.models.fused_norm`). Either way the layout is switched only inside a block
(`channels_last_convs`) and the weights are given back as they were; the parameters stay the same objects
(optimizers keep their references) and checkpoints are saved contiguous. A convolution's output follows its
weight's layout, so inputs need no change.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager

import torch
from torch import nn

from deltasim.models.fused_norm import fused_group_norm_silu


def _conv_weights(modules: tuple[nn.Module | None, ...]) -> Iterator[nn.Parameter]:
    for module in modules:
        if module is None:
            continue
        for layer in module.modules():
            if isinstance(layer, nn.Conv2d):
                yield layer.weight


@contextmanager
def channels_last_convs(*modules: nn.Module | None, enabled: bool = True) -> Iterator[None]:
    """Give every `Conv2d` weight of `modules` the channels_last layout inside the block, then restore it.

    Weights already channels_last (a dream that owns its models converts them once) are left alone, so
    nesting costs nothing. Values are unchanged; only strides move. `enabled=False` is a no-op.
    """
    converted: list[nn.Parameter] = []
    if enabled:
        for weight in _conv_weights(modules):
            if not weight.is_contiguous(memory_format=torch.channels_last):
                weight.data = weight.data.contiguous(memory_format=torch.channels_last)
                converted.append(weight)
    try:
        yield
    finally:
        for weight in converted:
            weight.data = weight.data.contiguous()


@contextmanager
def training_layout(*modules: nn.Module | None, device: torch.device | str, enabled: bool = True) -> Iterator[None]:
    """Context for a training step on CPU: `modules`' conv weights channels_last and the fused GroupNorm + SiLU
    kernel (forward and backward) allowed, both restored after; a no-op on other devices or with
    `enabled=False`. Values and gradients are PyTorch's to float rounding (`tests/test_cnn_inference.py`)."""
    with ExitStack() as stack:
        if enabled and torch.device(device).type == "cpu":
            stack.enter_context(channels_last_convs(*modules))
            stack.enter_context(fused_group_norm_silu())
        yield


def convert_channels_last(*modules: nn.Module | None) -> None:
    """Make every `Conv2d` weight of `modules` channels_last for good (models used only for inference)."""
    for weight in _conv_weights(modules):
        weight.data = weight.data.contiguous(memory_format=torch.channels_last)


def in_row_chunks(fn: Callable[..., torch.Tensor], chunk: int | None, *tensors: torch.Tensor) -> torch.Tensor:
    """`fn(*tensors)` computed over row chunks of at most `chunk` rows and concatenated (dim 0).

    Every tensor is split along its first dimension; `fn` must treat rows independently (eval-mode CNNs
    do: GroupNorm normalises per sample). `chunk` None or 0, or a batch that fits, calls `fn` once.
    """
    if chunk is not None and chunk < 0:
        raise ValueError(f"in_row_chunks: chunk must be >= 0, got {chunk}")
    rows = tensors[0].shape[0]
    if any(t.shape[0] != rows for t in tensors):
        raise ValueError(f"in_row_chunks: tensors disagree on rows: {[tuple(t.shape) for t in tensors]}")
    if not chunk or rows <= chunk:
        return fn(*tensors)
    parts = zip(*(t.split(chunk) for t in tensors), strict=True)
    return torch.cat([fn(*part) for part in parts])
