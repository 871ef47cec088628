"""Episode data integrity: values checked on `put`, a CRC-32 per episode checked on read, corrupt files fail
clearly by name (issue 14, item 3)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_store import make_episode

from deltasim.data.episode import Episode, read_header
from deltasim.data.store import EpisodeStore, StoreError

ROOT = Path(__file__).resolve().parents[1]


def _flip_frame_byte(path: Path) -> None:
    header = read_header(path)
    shape, offset = header.entries["frames"]
    at = header.data_start + offset + int(np.prod(shape)) // 2
    data = bytearray(path.read_bytes())
    data[at] ^= 0xFF
    path.write_bytes(bytes(data))


def test_put_refuses_out_of_range_actions_and_non_finite_rewards(tmp_path: Path) -> None:
    store = EpisodeStore.create(tmp_path / "s", env_id="crafter", num_actions=17)
    good = make_episode(0, 5)
    for actions, match in (([0, 1, 99, 2, 3], r"action 99 is outside .*\[0, 17\)"), ([0, -4, 1, 2, 3], "action -4")):
        with pytest.raises(ValueError, match=match):
            store.put(Episode.from_arrays(good.frames, actions, good.rewards, good.terminated))
    for bad in (np.nan, np.inf):
        rewards = good.rewards.copy()
        rewards[3] = bad
        with pytest.raises(ValueError, match="at step 3 is not finite"):
            store.put(Episode.from_arrays(good.frames, good.actions, rewards, good.terminated))
    assert store.ids("train") == []
    store.put(good)
    assert EpisodeStore.open(tmp_path / "s").num_actions == 17
    with pytest.raises(StoreError, match="17 kinds, not 4"):
        EpisodeStore.create(tmp_path / "s", env_id="crafter", exist_ok=True, num_actions=4)
    legacy = EpisodeStore.create(tmp_path / "legacy", env_id="crafter")  # no range known: only >= 0
    legacy.put(Episode.from_arrays(good.frames, [0, 1, 99, 2, 3], good.rewards, good.terminated))
    with pytest.raises(ValueError, match=">= 0"):
        legacy.put(Episode.from_arrays(good.frames, [0, -1, 9, 2, 3], good.rewards, good.terminated))


def test_flipped_bytes_fail_clearly_naming_the_file(tmp_path: Path) -> None:
    store = EpisodeStore.create(tmp_path / "s", env_id="crafter", num_actions=17)
    ids = [store.put(make_episode(e, 6)) for e in range(3)]
    path = store.path_for(ids[1], "train")
    assert read_header(path).crc32 is not None
    _flip_frame_byte(path)
    reopened = EpisodeStore.open(tmp_path / "s")  # headers are fine: opening does not read the data
    assert reopened.read(ids[0], 0, 6)["frames"].shape == (6, 64, 64, 3)
    with pytest.raises(StoreError, match=f"corrupt episode file {path}.*checksum"):
        reopened.read(ids[1], 0, 2)
    with pytest.warns(UserWarning, match="checksum"):
        problems = reopened.verify()
    assert len(problems) == 1 and str(path) in problems[0]


def test_train_world_model_refuses_a_corrupt_store(crafter_store, tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / "store"
    shutil.copytree(crafter_store, copy)
    store = EpisodeStore.open(copy)
    victim = store.path_for(store.ids("train")[0], "train")
    _flip_frame_byte(victim)
    out = subprocess.run(
        [sys.executable, "train_world_model.py", "--data", str(copy), "--preset", "tiny", "--out",
         str(tmp_path / "m.safetensors"), "--tokenizer-steps", "1", "--world-model-steps", "0", "--no-progress"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert str(victim) in out.stderr and "1 corrupt episode file" in out.stderr
    assert not (tmp_path / "m.safetensors").exists()
