"""A bounded crash campaign: the tiny Dyna loop SIGKILLed at random moments, resumed after each kill; every
complete episode and every finished phase survives each kill, and the run ends as an uninterrupted one would
(issue 14, item 7). Crash safety of `collect` alone: tests/test_collect_kill.py."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from deltasim.config import make_config
from deltasim.data.store import EpisodeStore
from deltasim.training.run_state import read_progress

REPO = Path(__file__).resolve().parents[1]
CMD = [sys.executable, str(REPO / "train_agent.py"), "--device", "cpu", "--threads", "1", "--no-progress"]


def phase_position(run_dir: Path) -> tuple[int, int]:
    """(epochs completed, phases of the current epoch finished), from the run's progress mirror."""
    progress = read_progress(run_dir)
    return (0, 0) if progress is None else (progress.epochs_completed, len(progress.done))


def _complete_episodes(run_dir: Path) -> dict[int, int]:
    if not (run_dir / "store" / "deltasim-store.json").exists():
        return {}
    store = EpisodeStore.open(run_dir / "store")
    return {i: store.info(i).length for i in store.ids("train", complete_only=True)}


def test_random_sigkills_lose_no_complete_episode_and_no_finished_phase(tmp_path: Path) -> None:
    run_dir, rng = tmp_path / "run", random.Random(1234)
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": "1"}
    first = [*CMD, "--preset", "tiny", "--run-dir", str(run_dir), "--epochs", "3"]
    resume = [*CMD, "--resume", str(run_dir)]
    kills, position = 0, (0, 0)
    for attempt in range(4):
        proc = subprocess.Popen(first if attempt == 0 else resume, cwd=REPO, env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        time.sleep(rng.uniform(4.0, 14.0))  # a random moment: start-up, any phase, or mid-write
        if proc.poll() is not None:  # finished before this kill
            assert proc.returncode == 0, proc.stderr.read().decode()[-2000:]
            break
        before = _complete_episodes(run_dir)
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
        kills += 1
        after = _complete_episodes(run_dir)
        assert all(after.get(i) == n for i, n in before.items()), "a complete episode was lost or changed"
        now = phase_position(run_dir)
        assert now >= position, f"finished phases went back from {position} to {now}"
        position = now
    else:
        final = subprocess.run(resume, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
        assert final.returncode == 0, final.stderr[-2000:]
    assert kills >= 1
    assert phase_position(run_dir) == (3, 0)  # all 3 epochs completed
    dyna = make_config("tiny").dyna
    frames = EpisodeStore.open(run_dir / "store").num_frames("train")
    assert frames == dyna.collect_steps_first_epoch + 2 * dyna.collect_steps_per_epoch  # none lost, none twice
    assert (run_dir / "summary.md").exists() and (run_dir / "latest.safetensors").exists()
