"""EpisodeStore: real files on disk, reopen, crash safety (SIGKILL), corruption, memory."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from safetensors import safe_open

from deltasim.data.episode import Episode
from deltasim.data.store import MARKER, EpisodeStore, StoreError


def make_episode(episode_id: int, length: int, ended: bool = True, frame_shape=(64, 64, 3)) -> Episode:
    """Deterministic content: frame t of episode e is filled with (7 e + t) % 251 + 1 (never 0)."""
    t = np.arange(length)
    values = ((7 * episode_id + t) % 251 + 1).astype(np.uint8)
    frames = np.broadcast_to(values[:, None, None, None], (length, *frame_shape)).copy()
    terminated = np.zeros(length, bool)
    terminated[-1] = ended
    return Episode.from_arrays(
        frames, (t + episode_id) % 17, t * 0.5 + episode_id, terminated, None, {"collect_wood": episode_id}
    )


def assert_same(a: Episode, b: Episode) -> None:
    for name, value in a.arrays().items():
        np.testing.assert_array_equal(value, getattr(b, name), err_msg=name)
        assert value.dtype == getattr(b, name).dtype


def test_round_trip_ids_splits_reopen(tmp_path: Path):
    store = EpisodeStore.create(tmp_path / "store", env_id="crafter")
    episodes = {store.put(make_episode(i, n)): (i, n) for i, n in enumerate([5, 12, 1])}
    test_id = store.put(make_episode(9, 7, ended=False), split="test", complete=False)
    assert list(episodes) == [0, 1, 2] and test_id == 3
    assert (
        store.ids() == [0, 1, 2] and store.ids("test") == [3] and store.ids("test", complete_only=True) == []
    )
    assert store.num_frames() == 18 and store.num_episodes() == 3 and store.num_frames("test") == 7
    info = store.info(1)
    assert (info.id, info.split, info.length, info.complete) == (1, "train", 12, True)
    assert info.achievements == {"collect_wood": 1}
    assert info.path == tmp_path / "store" / "train" / "000" / "000001.safetensors"

    reopened = EpisodeStore.open(tmp_path / "store")
    assert reopened.env_id == "crafter" and reopened.problems == []
    assert reopened.ids() == [0, 1, 2] and reopened.ids("test") == [3]
    assert not reopened.info(3).complete and reopened.info(3).split == "test"
    for episode_id, (seed, n) in episodes.items():
        loaded = reopened.load(episode_id)
        assert_same(loaded, make_episode(seed, n))
        assert loaded.achievements == {"collect_wood": seed} and loaded.ended
    assert not reopened.load(3).ended
    part = reopened.read(1, 3, 8)
    full = make_episode(1, 12)
    for name in full.arrays():
        np.testing.assert_array_equal(part[name], getattr(full, name)[3:8])
    with pytest.raises(ValueError, match="out of range"):
        reopened.read(1, 5, 13)
    assert reopened.put(make_episode(4, 3)) == 4  # ids continue after reopen

    # The file is plain safetensors: the reference library reads it, metadata included.
    with safe_open(str(info.path), framework="np") as f:
        assert f.metadata()["split"] == "train" and f.metadata()["complete"] == "true"
        np.testing.assert_array_equal(f.get_tensor("actions"), full.actions)


def test_bad_input_errors(tmp_path: Path):
    store = EpisodeStore.create(tmp_path / "s", env_id="crafter")
    with pytest.raises(ValueError, match="split"):
        store.put(make_episode(0, 3), split="valid")
    with pytest.raises(ValueError, match="split"):
        store.ids("validation")
    with pytest.raises(ValueError, match="empty"):
        store.put(make_episode(0, 3).slice(0, 0))
    with pytest.raises(ValueError, match="frame shape"):
        store.put(make_episode(0, 3, frame_shape=(32, 32, 3)))
    bad = make_episode(0, 4)
    bad.actions = bad.actions.astype(np.int32)
    with pytest.raises(ValueError, match="actions.*int64"):
        store.put(bad)
    bad = make_episode(0, 4)
    bad.rewards = bad.rewards[:3]
    with pytest.raises(ValueError, match="rewards.*shape"):
        bad.validate()
    bad = make_episode(0, 4)
    bad.truncated[1] = True
    with pytest.raises(ValueError, match="truncated is True at step 1"):
        bad.validate()
    with pytest.raises(StoreError, match="no episode with id 5"):
        store.load(5)
    assert store.ids() == []


def test_create_and_open_errors(tmp_path: Path):
    EpisodeStore.create(tmp_path / "s", env_id="crafter")
    with pytest.raises(StoreError, match="already an episode store"):
        EpisodeStore.create(tmp_path / "s", env_id="crafter")
    assert EpisodeStore.create(tmp_path / "s", env_id="crafter", exist_ok=True).env_id == "crafter"
    with pytest.raises(StoreError, match=r"\(64, 64, 3\), not \(84, 84, 1\)"):
        EpisodeStore.create(tmp_path / "s", env_id="crafter", exist_ok=True, frame_shape=(84, 84, 1))
    with pytest.raises(StoreError, match="'crafter', not 'atari"):
        EpisodeStore.create(tmp_path / "s", env_id="atari/Breakout", exist_ok=True)
    other = tmp_path / "not_a_store"
    other.mkdir()
    (other / "notes.txt").write_text("hello")
    with pytest.raises(StoreError, match=f"{other} is not a deltasim episode store"):
        EpisodeStore.open(other)
    with pytest.raises(StoreError, match="not an empty folder"):
        EpisodeStore.create(other, env_id="crafter")
    with pytest.raises(StoreError, match="does not exist"):
        EpisodeStore.open(tmp_path / "missing")
    (other / MARKER).write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(StoreError, match="not a deltasim episode store marker"):
        EpisodeStore.open(other)


def test_in_progress_episode_rewritten_as_it_grows(tmp_path: Path):
    store = EpisodeStore.create(tmp_path / "s", env_id="crafter")
    full = make_episode(3, 40)
    episode_id = store.put(full.slice(0, 10), complete=False)
    other = store.put(make_episode(8, 4))
    assert store.read(episode_id, 0, 10)["actions"].tolist() == full.actions[:10].tolist()  # map now cached
    store.put(full.slice(0, 25), episode_id=episode_id, complete=False)
    assert store.info(episode_id).length == 25 and store.num_frames() == 29
    np.testing.assert_array_equal(store.read(episode_id, 20, 25)["frames"], full.frames[20:25])
    assert EpisodeStore.open(tmp_path / "s").info(episode_id).length == 25
    store.put(full, episode_id=episode_id, complete=True)
    reopened = EpisodeStore.open(tmp_path / "s")
    assert reopened.info(episode_id).complete and reopened.problems == []
    assert_same(reopened.load(episode_id), full)
    with pytest.raises(StoreError, match="complete and cannot be replaced"):
        store.put(full, episode_id=episode_id)
    with pytest.raises(StoreError, match="complete and cannot be replaced"):
        reopened.put(make_episode(0, 2), episode_id=other, complete=False)
    assert reopened.put(make_episode(1, 2)) == 2
    assert len(list((tmp_path / "s").rglob("*.tmp"))) == 0


CRASH_CHILD = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, sys.argv[2])
    from deltasim.data.store import EpisodeStore
    from test_store import make_episode

    store = EpisodeStore.open(sys.argv[1])
    for i in range(3):
        store.put(make_episode(i, 10 + i))
    big = make_episode(3, 6000, ended=False)
    episode_id = store.put(big.slice(0, 1000), complete=False)
    print("ready", flush=True)
    n = 1000
    while True:  # the collector rewriting an in-progress episode as it grows, until killed
        n = min(n + 1000, 6000)
        store.put(big.slice(0, n), episode_id=episode_id, complete=False)
    """
)


def test_sigkill_mid_write_leaves_a_consistent_store(tmp_path: Path):
    root = tmp_path / "s"
    EpisodeStore.create(root, env_id="crafter")
    tests_dir = str(Path(__file__).resolve().parent)
    child = subprocess.Popen(
        [sys.executable, "-c", CRASH_CHILD, str(root), tests_dir], stdout=subprocess.PIPE
    )
    try:
        assert child.stdout.readline().strip() == b"ready"
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:  # kill once a big temp file is half written
            temps = [p for p in root.rglob("*.tmp") if p.stat().st_size > 4_000_000]
            if temps:
                break
        else:
            pytest.fail("the child never started writing a big episode")
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == -signal.SIGKILL
    assert list(root.rglob("*.tmp")), "the kill should have left a partial temp file"

    store = EpisodeStore.open(root)
    assert store.problems == [] and list(root.rglob("*.tmp")) == []  # leftover temp cleaned
    assert store.ids() == [0, 1, 2, 3]
    for i in range(3):
        assert_same(store.load(i), make_episode(i, 10 + i))
    info = store.info(3)
    assert not info.complete and info.length % 1000 == 0 and 1000 <= info.length <= 6000
    assert_same(store.load(3), make_episode(3, 6000, ended=False).slice(0, info.length))
    assert store.put(make_episode(4, 2)) == 4  # id allocation survived


def test_corrupt_files_are_reported_and_skipped(tmp_path: Path):
    root = tmp_path / "s"
    store = EpisodeStore.create(root, env_id="crafter")
    for i in range(5):
        store.put(make_episode(i, 6))
    truncated, garbage, wrong = store.info(1).path, store.info(2).path, store.info(3).path
    truncated.write_bytes(truncated.read_bytes()[:-100])
    garbage.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json at all!" + bytes(500))
    data = bytearray(wrong.read_bytes())  # rewrite the header so frames claim a different shape
    n = int.from_bytes(data[:8], "little")
    header = json.loads(data[8 : 8 + n])
    header["frames"]["shape"] = [6, 64, 3, 64]
    raw = json.dumps(header, separators=(",", ":")).encode().ljust(n)
    wrong.write_bytes(bytes(data[:8]) + raw[:n] + bytes(data[8 + n :]))

    with pytest.warns(UserWarning, match="corrupt episode file") as record:
        reopened = EpisodeStore.open(root)
    assert len(record) == 3 and len(reopened.problems) == 3
    for path, problem in [(truncated, "truncated"), (garbage, "JSON"), (wrong, "frame shape")]:
        (message,) = [p for p in reopened.problems if str(path) in p]
        assert problem in message
        with pytest.raises(StoreError, match=str(path)):
            reopened.load(int(path.stem))
    assert reopened.ids() == [0, 4]
    assert_same(reopened.load(4), make_episode(4, 6))
    assert reopened.put(make_episode(5, 3)) == 5  # never overwrites a corrupt file's id
    with pytest.raises(StoreError, match="cannot replace episode 2"):
        reopened.put(make_episode(2, 3), episode_id=2, complete=False)


def test_leftover_temp_files_are_ignored_and_cleaned(tmp_path: Path):
    root = tmp_path / "s"
    store = EpisodeStore.create(root, env_id="crafter")
    store.put(make_episode(0, 3))
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = store.info(0).path.with_name(f".000001.safetensors.{dead.pid}.tmp")
    stale.write_bytes(b"partial")
    reopened = EpisodeStore.open(root)
    assert not stale.exists() and reopened.ids() == [0] and reopened.problems == []


def _rss_bytes() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS")


def _bytes_read() -> int:
    return int(Path("/proc/self/io").read_text().split("rchar:")[1].split()[0])


@pytest.mark.skipif(not Path("/proc/self/io").exists(), reason="needs Linux /proc")
def test_open_reads_headers_only_and_rss_does_not_grow_with_store(tmp_path: Path):
    from deltasim.data.sampler import SegmentSampler

    root = tmp_path / "big"
    store = EpisodeStore.create(root, env_id="crafter")
    episode = make_episode(0, 100)
    for _ in range(170):  # 170 x 100 frames x 12 KiB = 209 MB on disk
        store.put(episode)
    size = sum(p.stat().st_size for p in root.rglob("*.safetensors"))
    assert size > 200e6
    del store

    rss0, read0 = _rss_bytes(), _bytes_read()
    start = time.perf_counter()
    store = EpisodeStore.open(root)
    assert time.perf_counter() - start < 5.0
    assert store.num_frames() == 17_000
    assert _bytes_read() - read0 < 300_000  # only headers were read (~0.6 kB per file)
    sampler = SegmentSampler(store, alpha=0.0)
    for _ in range(40):
        batch = sampler.sample("tokenizer", batch_size=16, seq_len=20)
    assert batch.frames.shape == (16, 20, 3, 64, 64)
    assert _rss_bytes() - rss0 < 100e6


def test_clear_test_split_keeps_train_and_never_reuses_ids(tmp_path: Path):
    root = tmp_path / "s"
    store = EpisodeStore.create(root, env_id="crafter")
    for i in range(3):
        store.put(make_episode(i, 4 + i))
    for i in range(3, 5):
        store.put(make_episode(i, 6), split="test")
    assert store.put(make_episode(5, 3, ended=False), split="test", complete=False) == 5  # newest ids in test
    assert store.read(4, 0, 6)["actions"].tolist() == make_episode(4, 6).actions.tolist()  # map now open
    generation = store.generation

    assert store.clear("test") == 3
    assert store.ids("test") == [] and store.num_episodes("test") == 0 and store.num_frames("test") == 0
    assert store.generation > generation
    with pytest.raises(StoreError, match="no episode with id 4"):
        store.read(4, 0, 6)
    assert (root / "test").is_dir() and list((root / "test").iterdir()) == []  # files and id folders gone
    assert store.ids() == [0, 1, 2] and store.num_frames() == 15
    for i in range(3):
        assert_same(store.load(i), make_episode(i, 4 + i))

    reopened = EpisodeStore.open(root)
    assert reopened.problems == [] and reopened.ids() == [0, 1, 2] and reopened.ids("test") == []
    assert json.loads((root / MARKER).read_text())["next_id"] == 6
    for i in range(3):
        assert_same(reopened.load(i), make_episode(i, 4 + i))
    # The cleared split held the highest ids; they are still never handed out again, reopened or not.
    assert reopened.put(make_episode(6, 2), split="test") == 6
    assert store.put(make_episode(7, 2)) == 7
    assert EpisodeStore.open(root).put(make_episode(8, 2), split="test") == 8
    assert store.clear("test") == 2  # found on disk, though this store never indexed episodes 6 and 8
    assert store.ids() == [0, 1, 2, 7] and EpisodeStore.open(root).ids("test") == []
    assert EpisodeStore.open(root).put(make_episode(9, 2)) == 9


def test_clear_empty_split_bad_split_and_temp_files(tmp_path: Path):
    root = tmp_path / "s"
    store = EpisodeStore.create(root, env_id="crafter")
    assert store.clear("test") == 0 and store.clear("train") == 0
    store.put(make_episode(0, 3))
    assert store.clear("test") == 0 and store.ids() == [0]
    assert "next_id" not in json.loads((root / MARKER).read_text())  # nothing deleted, marker untouched
    with pytest.raises(ValueError, match="unknown split 'valid'"):
        store.clear("valid")
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    folder = root / "test" / "000"
    folder.mkdir()
    stale = folder / f".000004.safetensors.{dead.pid}.tmp"
    live = folder / f".000005.safetensors.{os.getpid()}.tmp"  # this process may still be writing it
    stale.write_bytes(b"partial")
    live.write_bytes(b"partial")
    assert store.clear("test") == 0
    assert not stale.exists() and live.exists()  # so its folder stays too
    assert EpisodeStore.open(root).ids() == [0]


def _interrupt_file_removals(monkeypatch, stop_at: int) -> None:
    """Make Path.unlink / Path.rmdir raise KeyboardInterrupt at removal number `stop_at` (0-based)."""
    real_unlink, real_rmdir = Path.unlink, Path.rmdir
    calls = []

    def counted(real, path, *args, **kwargs):
        if len(calls) == stop_at:
            raise KeyboardInterrupt("killed mid-clear")
        calls.append(path)
        return real(path, *args, **kwargs)

    monkeypatch.setattr(Path, "unlink", lambda p, *a, **k: counted(real_unlink, p, *a, **k))
    monkeypatch.setattr(Path, "rmdir", lambda p: counted(real_rmdir, p))


def test_clear_interrupted_at_any_point_leaves_an_openable_store(tmp_path: Path, monkeypatch):
    """Stop a clear before each file or folder removal: what is left on disk must open, all whole."""
    steps = 3 + 2  # three episode files in two id folders
    for stop_at in range(steps + 1):
        root = tmp_path / f"s{stop_at}"
        store = EpisodeStore.create(root, env_id="crafter")
        store.put(make_episode(0, 5))
        store.put(make_episode(1, 6), split="test")
        store.put(make_episode(2, 7), split="test")
        store.put(make_episode(1500, 4, ended=False), split="test", episode_id=1500, complete=False)
        _interrupt_file_removals(monkeypatch, stop_at)
        if stop_at < steps:
            with pytest.raises(KeyboardInterrupt):
                store.clear("test")
        else:
            assert store.clear("test") == 3
        monkeypatch.undo()

        reopened = EpisodeStore.open(root)
        left = reopened.ids("test")
        assert reopened.problems == [] and reopened.ids() == [0] and store.ids("test") == left
        assert len(left) == 3 - min(stop_at, 3)
        lengths = {1: 6, 2: 7, 1500: 4}
        for episode_id in left:
            loaded = reopened.load(episode_id)
            assert_same(loaded, make_episode(episode_id, lengths[episode_id], ended=episode_id != 1500))
        assert_same(reopened.load(0), make_episode(0, 5))
        assert reopened.put(make_episode(3, 2)) == 1501  # no id of the half-cleared split is reused
        assert reopened.clear("test") == len(left) and EpisodeStore.open(root).ids("test") == []


def test_atomic_write_keeps_the_old_file_when_a_write_fails(tmp_path: Path):
    from deltasim.data.atomic_files import atomic_write, temp_owner, temp_path

    target = tmp_path / "new" / "file.bin"
    atomic_write(target, [b"old ", b"bytes"])
    assert target.read_bytes() == b"old bytes"

    def chunks():
        yield b"half a new"
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(target, chunks())
    assert target.read_bytes() == b"old bytes" and list(target.parent.iterdir()) == [target]
    assert temp_owner(temp_path(target)) == os.getpid() and temp_owner(target) is None
