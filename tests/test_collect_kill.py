"""`python -m deltasim collect` killed mid-run keeps what it collected up to its last periodic write."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from deltasim.data.store import EpisodeStore

ROOT = Path(__file__).resolve().parents[1]


def test_sigkill_of_collect_keeps_flushed_running_episodes(tmp_path: Path) -> None:
    out = tmp_path / "store"
    cmd = [sys.executable, "-m", "deltasim", "collect", "--out", str(out), "--steps", "200000", "--num-envs", "2",
           "--flush-every", "32", "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})
    deadline = time.time() + 120
    try:
        while time.time() < deadline and proc.poll() is None:  # until the first periodic write of the running
            files = list(out.glob("train/*/*.safetensors"))  # episodes (Crafter's random episodes are ~170 steps)
            if files:
                time.sleep(1.0)
                break
            time.sleep(0.2)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()
    store = EpisodeStore.open(out)
    assert store.verify() == []  # every file whole
    ids = store.ids("train")
    incomplete = [i for i in ids if not store.info(i).complete]
    assert incomplete, "no running episode reached the disk before the kill"
    assert store.num_frames("train") >= 32
