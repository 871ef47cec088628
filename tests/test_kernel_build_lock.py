"""The fused kernel's build never hangs: a killed builder's lock file is cleared, a live one is waited for a
bounded time, and the build folder is keyed by source, flags, torch version and interpreter (issue 14, item 1)."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from torch.utils.cpp_extension import _get_build_directory

from deltasim.models import fused_norm

LOAD = "from deltasim.models.fused_norm import load_kernel; print('MODULE' if load_kernel() else 'FALLBACK')"


def _run(env_extra: dict[str, str], timeout: float) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", **env_extra}
    return subprocess.run([sys.executable, "-c", LOAD], capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture(scope="module")
def build_dir() -> Path:
    if fused_norm.load_kernel() is None:
        pytest.skip("no C++ toolchain here: the kernel cannot be built at all")
    return Path(_get_build_directory(fused_norm.build_name(), False))


def test_a_killed_builders_lock_file_does_not_block_the_next_load(build_dir: Path) -> None:
    (build_dir / "lock").write_text("")  # what torch leaves when its builder is SIGKILLed mid-build
    out = _run({}, timeout=300)  # before the fix: waited forever on this file
    assert out.returncode == 0 and "MODULE" in out.stdout, out.stderr
    assert not (build_dir / "lock").exists()


def test_a_live_builder_is_waited_for_a_bounded_time_then_pytorch_ops(build_dir: Path) -> None:
    with open(build_dir / "deltasim.flock", "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)  # this process "is building"
        try:
            out = _run({"DELTASIM_KERNEL_WAIT_S": "1"}, timeout=120)
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
    assert out.returncode == 0 and "FALLBACK" in out.stdout
    assert "using PyTorch's ops" in out.stderr and "build lock" in out.stderr


def test_build_name_depends_on_the_torch_version_and_interpreter(monkeypatch) -> None:
    name = fused_norm.build_name()
    assert name.startswith("deltasim_group_norm_silu_") and name == fused_norm.build_name()
    monkeypatch.setattr(torch, "__version__", "0.0.0-other")
    other_torch = fused_norm.build_name()
    monkeypatch.setattr(sys, "executable", "/elsewhere/.venv/bin/python")
    assert len({name, other_torch, fused_norm.build_name()}) == 3
