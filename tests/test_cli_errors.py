"""Every CLI answers a user's mistake with one line naming the culprit and a non-zero exit, not a traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from deltasim.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["dream", "--steps", "-1"], "--steps"),
        (["dream", "--num-envs", "0"], "--num-envs"),
        (["dream", "--threads", "0"], "--threads"),
        (["video", "--out", "clip.avi"], ".mp4 or .gif"),
        (["video", "--out", "clip.mp4", "--steps", "0"], "--steps"),
    ],
)
def test_bad_cli_values_are_one_line_errors(argv, needle, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and err.count("\n") == 1


def test_missing_checkpoint_names_the_file(tmp_path, capsys) -> None:
    missing = tmp_path / "nope.safetensors"
    assert main(["dream", "--ckpt", str(missing), "--steps", "1"]) == 2
    assert str(missing) in capsys.readouterr().err


def _script(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_train_world_model_refuses_negative_steps_and_a_missing_store(tmp_path) -> None:
    bad = _script("train_world_model.py", "--data", str(tmp_path), "--tokenizer-steps", "-1")
    assert bad.returncode != 0 and "--tokenizer-steps must be >= 0" in bad.stderr and "Traceback" not in bad.stderr
    missing = _script("train_world_model.py", "--data", str(tmp_path / "none"), "--preset", "tiny")
    assert missing.returncode != 0 and "Traceback" not in missing.stderr and str(tmp_path / "none") in missing.stderr


def test_train_agent_refuses_zero_epochs_and_continuous_only_sb3(tmp_path) -> None:
    zero = _script("train_agent.py", "--preset", "tiny", "--epochs", "0", "--run-dir", str(tmp_path / "a"))
    assert zero.returncode != 0 and "--epochs must be at least 1" in zero.stderr and "Traceback" not in zero.stderr
    sac = _script("train_agent.py", "--preset", "tiny", "--agent", "sb3:SAC", "--run-dir", str(tmp_path / "b"))
    assert sac.returncode != 0 and "Discrete(17)" in sac.stderr and "Traceback" not in sac.stderr
    assert not (tmp_path / "b").exists()  # refused before anything ran
