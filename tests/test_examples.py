"""The examples run end to end on a real (tiny) checkpoint, as users would run them."""

import os
import re
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run_example(name: str, *args: str, timeout: float = 120) -> str:
    """Run examples/<name> in a fresh interpreter; return its stdout (fail with its stderr)."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )
    assert proc.returncode == 0, f"{name} failed:\n{proc.stderr[-3000:]}"
    return proc.stdout


def test_sb3_ppo_in_dream_trains_and_evaluates_in_real_crafter(tiny_ckpt, tmp_path):
    save = tmp_path / "ppo.safetensors"
    args = ("--steps 64 --num-envs 2 --n-steps 16 --batch-size 8 --ent-coef 0.01 --eval-episodes 2 --eval-envs 2 "
            "--length 30 --device cpu")
    out = run_example(
        "sb3_ppo_in_dream.py", "--ckpt", str(tiny_ckpt), *args.split(), "--threads", "1", "--save", str(save)
    )
    assert "PPO: n_steps 16 x 2 envs per update, batch 8, ent_coef 0.01" in out, out
    steps = int(re.search(r"dream: (\d+) PPO steps on 2 dream envs", out).group(1))
    assert steps >= 64
    from safetensors.torch import load_file

    weights = load_file(str(save))  # the policy's weights, no pickle
    assert any("features_extractor" in k for k in weights) and sum(v.numel() for v in weights.values()) > 1000
    assert "real Crafter, 2 episodes (length limit 30)" in out
    # A random-ish policy survives 30 steps, so both real episodes hit the length limit.
    assert re.search(r"length:\s+30\.0 \+- 0\.0", out), out
    score = float(re.search(r"Crafter score: ([0-9.]+) %", out).group(1))
    assert 0.0 <= score <= 100.0


def test_sb3_ppo_in_dream_rejects_bad_arguments(tiny_ckpt):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "sb3_ppo_in_dream.py"), "--ckpt", str(tiny_ckpt), "--steps", "0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode != 0
    assert "--steps must be >= 1, got 0" in proc.stderr
    for flag, value, message in (("--batch-size", "1", "--batch-size must be >= 2"),
                                 ("--ent-coef", "-0.1", "--ent-coef must be >= 0")):
        proc = subprocess.run([sys.executable, str(EXAMPLES / "sb3_ppo_in_dream.py"), "--ckpt", str(tiny_ckpt), flag,
                               value], capture_output=True, text=True, timeout=60)
        assert proc.returncode != 0 and message in proc.stderr, proc.stderr
