"""GroupNorm followed by SiLU as one fused CPU kernel, for the frame CNNs on channels_last maps.

In a `cpu`-preset imagined step, GroupNorm + SiLU take ~25% of the time (PyTorch runs them as two ops with an
intermediate tensor, SiLU with an accurate exp). `csrc/group_norm_silu.cpp` reads the activations twice for
exact centred statistics and writes the result once, with ATen's faster vectorised exp (exp_u20, ~20 ulp);
it is compiled on first use with `torch.utils.cpp_extension` (a C++ compiler and `ninja` are needed; ~30 s
once, then cached by torch under `TORCH_EXTENSIONS_DIR`, in a folder named by a hash of the source, flags,
torch version and interpreter; a build killed half-way never blocks later ones, see `load_kernel`). It is closer to float64 than PyTorch's fp32
GroupNorm, which loses ~1e-3 on flat image regions (channels whose mean is far above their spread).

The fused path is off unless a caller turns it on with `fused_group_norm_silu()` (the dream env does, on
CPU, and so do the trainers' `cnn_inference.training_layout`), and even then it only runs for float32, CPU,
channels_last inputs. With gradients enabled it runs as `GroupNormSiLU`, an autograd Function whose backward is
the kernel's `group_norm_silu_backward` (two passes per sample): PyTorch's own GroupNorm + SiLU forward and
backward are 1.3-5x slower on channels_last maps than on NCHW ones on these CPUs (the fused pair about matches
NCHW), which is what kept training off the faster channels_last convolutions (`benchmarks/conv_ceiling.py`).
Everywhere else, and when the kernel cannot be built (a warning says why, once), `group_norm_silu` is
`silu(group_norm(x))`.
"""

from __future__ import annotations

import hashlib
import os
import platform
import sys
import threading
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import torch
from torch import nn

_SOURCE = Path(__file__).parent / "csrc" / "group_norm_silu.cpp"
_state = threading.local()
_kernel = {"module": None, "failed": False}
_build_lock = threading.Lock()


@contextmanager
def fused_group_norm_silu(enabled: bool = True) -> Iterator[None]:
    """Context: `group_norm_silu` may use the fused kernel inside (this thread only). Nesting restores."""
    previous = getattr(_state, "enabled", False)
    _state.enabled = enabled
    try:
        yield
    finally:
        _state.enabled = previous


def _compile_flags() -> list[str]:
    flags = ["-O3"]
    if platform.machine() in ("x86_64", "AMD64") and torch.backends.cpu.get_cpu_capability() != "DEFAULT":
        flags += ["-mavx2", "-mfma", "-DCPU_CAPABILITY_AVX2"]  # ATen's AVX2 Vectorized<float>
    return flags + ["-fopenmp"]


def build_name() -> str:
    """The extension's name in torch's cache: keyed by the source, flags, torch version and interpreter, so
    two checkouts or venvs on one machine never rebuild over (or wait on) each other's build."""
    key = hashlib.sha256()
    for part in (_SOURCE.read_bytes(), " ".join(_compile_flags()).encode(), torch.__version__.encode(),
                 sys.executable.encode(), str(_SOURCE).encode()):
        key.update(part)
    return f"deltasim_group_norm_silu_{key.hexdigest()[:12]}"


def _wait_seconds() -> float:
    return float(os.environ.get("DELTASIM_KERNEL_WAIT_S", "180"))


def load_kernel():
    """The compiled extension (built on first call), or None when it cannot be built here (warned once).

    torch guards a build with a `lock` file that a killed builder leaves behind, and then waits on it forever.
    So every deltasim build or load holds an OS file lock (`flock`, released by the kernel when its holder
    dies) beside it: holding it, a leftover `lock` file can only be stale and is removed; when another live
    process holds it for longer than `DELTASIM_KERNEL_WAIT_S` (180 s), this one uses PyTorch's ops instead."""
    if _kernel["module"] is not None or _kernel["failed"]:
        return _kernel["module"]
    with _build_lock:
        if _kernel["module"] is None and not _kernel["failed"]:
            try:
                from torch.utils.cpp_extension import _get_build_directory, load

                name = build_name()
                build_dir = Path(_get_build_directory(name, False))
                with _exclusive(build_dir) as acquired:
                    if not acquired:
                        raise TimeoutError(f"another process held the build lock in {build_dir} for "
                                           f"{_wait_seconds():.0f} s")
                    (build_dir / "lock").unlink(missing_ok=True)  # a killed builder's: nobody else builds now
                    _announce_build(build_dir)
                    _kernel["module"] = load(
                        name=name,
                        sources=[str(_SOURCE)],
                        extra_cflags=_compile_flags(),
                        extra_ldflags=["-fopenmp"],
                        build_directory=str(build_dir),
                        verbose=bool(os.environ.get("DELTASIM_VERBOSE_BUILD")),
                    )
            except Exception as error:  # no compiler, no ninja, no headers, a stuck builder: eager ops work
                _kernel["failed"] = True
                message = (f"deltasim: the fused GroupNorm+SiLU kernel is not available ({type(error).__name__}: "
                           f"{str(error).splitlines()[0] if str(error) else ''}); using PyTorch's ops instead")
                print(message, file=sys.stderr, flush=True)
                warnings.warn(message, stacklevel=3)
    return _kernel["module"]


@contextmanager
def _exclusive(build_dir: Path) -> Iterator[bool]:
    """Hold an exclusive `flock` on `build_dir/deltasim.flock`, waiting up to `_wait_seconds()`; yields whether
    it was acquired (always True where `fcntl` does not exist)."""
    try:
        import fcntl
    except ImportError:  # Windows: no flock; torch's own lock file only
        yield True
        return
    build_dir.mkdir(parents=True, exist_ok=True)
    with open(build_dir / "deltasim.flock", "a") as handle:
        deadline = time.monotonic() + _wait_seconds()
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    yield False
                    return
                time.sleep(0.2)
        try:
            yield True
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _announce_build(build_dir: Path) -> None:
    """Say so on stderr when the kernel has to be (re)built: no up-to-date library in torch's cache."""
    libraries = list(build_dir.glob("*.so"))
    if not libraries or min(p.stat().st_mtime for p in libraries) < _SOURCE.stat().st_mtime:
        print("deltasim: building the fused GroupNorm+SiLU CPU kernel (once per source and torch version, ~30 s)",
              file=sys.stderr, flush=True)


def fused_applies(norm: nn.GroupNorm, x: torch.Tensor) -> bool:
    """Whether `group_norm_silu(norm, x)` would take the fused kernel (before trying to build it)."""
    return (
        getattr(_state, "enabled", False)
        and x.device.type == "cpu"
        and x.dtype == torch.float32
        and x.dim() == 4
        and x.is_contiguous(memory_format=torch.channels_last)
        and norm.affine
    )


class GroupNormSiLU(torch.autograd.Function):
    """silu(group_norm(x)) on a channels_last float32 CPU map with the fused kernel's forward and backward
    (first-order gradients of x, weight and bias; no double backward)."""

    @staticmethod
    def forward(ctx, x, weight, bias, groups: int, eps: float, kernel):  # (N, C, H, W) channels_last
        y, mean, rstd = kernel.group_norm_silu_train(x, groups, weight, bias, eps)  # mean, rstd: (N, groups)
        ctx.save_for_backward(x, weight, bias, mean, rstd)
        ctx.groups, ctx.kernel = groups, kernel
        return y

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_out):
        x, weight, bias, mean, rstd = ctx.saved_tensors
        dx, dweight, dbias = ctx.kernel.group_norm_silu_backward(grad_out, x, mean, rstd, ctx.groups, weight, bias)
        return dx, dweight, dbias, None, None, None


def group_norm_silu(norm: nn.GroupNorm, x: torch.Tensor) -> torch.Tensor:
    """silu(norm(x)) for (N, C, H, W) `x`; fused (same layout out) where `fused_applies`, else PyTorch's ops."""
    if fused_applies(norm, x):
        kernel = load_kernel()
        if kernel is not None:
            if torch.is_grad_enabled() and (x.requires_grad or norm.weight.requires_grad):
                return GroupNormSiLU.apply(x, norm.weight, norm.bias, norm.num_groups, norm.eps, kernel)
            return kernel.group_norm_silu(x, norm.num_groups, norm.weight, norm.bias, norm.eps)
    return nn.functional.silu(norm(x))


class NormSiLUSequential(nn.Sequential):
    """`nn.Sequential` that runs each `GroupNorm` directly followed by `SiLU` through `group_norm_silu`.

    Same modules, parameter names and results as a plain `nn.Sequential` (checkpoints are unchanged);
    only the fused path, when a caller enabled it, computes the pair in one kernel.
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        layers = list(self)
        i = 0
        while i < len(layers):
            layer = layers[i]
            if isinstance(layer, nn.GroupNorm) and i + 1 < len(layers) and isinstance(layers[i + 1], nn.SiLU):
                x = group_norm_silu(layer, x)
                i += 2
            else:
                x = layer(x)
                i += 1
        return x
