"""A built wheel carries the default checkpoint and the console scripts; the resolver finds the checkpoint in
a clone, in an installed prefix and under $DELTASIM_CHECKPOINTS (issue 14, item 15)."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from deltasim.dream import registration

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_wheel_has_the_checkpoint_and_console_scripts(tmp_path: Path) -> None:
    import shutil

    source = tmp_path / "src"  # setuptools builds in the source tree: keep the clone clean
    shutil.copytree(ROOT / "deltasim", source / "deltasim", ignore=shutil.ignore_patterns("__pycache__"))
    (source / "checkpoints").mkdir()
    shutil.copy(ROOT / "checkpoints" / "crafter-cpu.safetensors", source / "checkpoints")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source)
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "--no-build-isolation", "-q",
                    "-w", str(tmp_path)], check=True, capture_output=True, timeout=300)
    wheel = next(tmp_path.glob("deltasim-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert any(n.endswith(".data/data/share/deltasim/checkpoints/crafter-cpu.safetensors") for n in names)
    assert "deltasim/models/csrc/group_norm_silu.cpp" in names
    entry_points = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    for script in ("deltasim = deltasim.entry_points:cli_main",
                   "deltasim-train-world-model = deltasim.entry_points:train_world_model_main",
                   "deltasim-train-agent = deltasim.entry_points:train_agent_main"):
        assert script in entry_points


def test_checkpoint_resolver_order(tmp_path: Path, monkeypatch) -> None:
    name = "crafter-cpu.safetensors"
    assert registration.shipped_checkpoint(name) == ROOT / "checkpoints" / name  # a clone
    prefix = tmp_path / "venv"
    (prefix / "share" / "deltasim" / "checkpoints").mkdir(parents=True)
    (prefix / "share" / "deltasim" / "checkpoints" / "other.safetensors").write_bytes(b"x")
    monkeypatch.setattr(sys, "prefix", str(prefix))
    assert registration.shipped_checkpoint("other.safetensors") == prefix / "share/deltasim/checkpoints/other.safetensors"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / name).write_bytes(b"x")
    monkeypatch.setenv("DELTASIM_CHECKPOINTS", str(mine))
    assert registration.shipped_checkpoint(name) == mine / name


def test_entry_point_functions_run_the_scripts(capsys) -> None:
    from deltasim.entry_points import train_world_model_main

    assert train_world_model_main(["--data", "/nonexistent/store", "--preset", "tiny"]) == 1
    assert "/nonexistent/store" in capsys.readouterr().err
