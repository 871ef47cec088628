"""Append-only, crash-safe episode store on disk: one safetensors file per episode, lazy reads.

Layout::

    root/deltasim-store.json                 marker: format, version, env_id, frame_shape[, next_id]
    root/{train,test}/000/000123.safetensors one episode; folder = id // 1000

Each file is a plain safetensors file (no pickle) whose header metadata holds the format version, id, split,
complete flag, achievements and a CRC-32 of the data. Writes go to a temporary file in the same folder, are fsynced and then renamed
over the target, so a killed process never leaves a half-written episode (see `deltasim.data.atomic_files`).
Only headers are read when a store is opened (see `deltasim.data.store_index`); frames are memory-mapped on
demand (a small LRU of open maps), so RAM does not grow with the store. Ids are never reused: new ids start
above every id on disk and above the marker's `next_id`, which `EpisodeStore.clear` raises before it deletes
(the marker file is handled by `deltasim.data.store_marker`).

Integrity: `put` refuses actions outside the store's range and non-finite rewards; an episode's checksum is
checked the first time a process reads it, and a mismatch (flipped bytes on disk) *fails clearly*: a
StoreError naming the file, so training never runs on corrupt data (`verify()` checks a whole store up
front; `train_world_model.py` and `train_agent.py` do so when they start). Delete or move the named file and
the store opens without it.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from deltasim.data import store_marker
from deltasim.data.atomic_files import atomic_write, fsync_dir
from deltasim.data.episode import (
    ARRAY_FIELDS,
    FIELD_DTYPES,
    Episode,
    EpisodeHeader,
    check_values,
    encode_episode,
)
from deltasim.data.episode_maps import EpisodeMaps
from deltasim.data.store_index import SUFFIX, EpisodeInfo, StoreIndex, scan_split
from deltasim.data.store_marker import MARKER, STORE_FORMAT, STORE_VERSION, StoreError  # noqa: F401

SPLITS = ("train", "test")
_MAX_OPEN_MAPS = 32


def check_split(split: str) -> str:
    """Return `split` if it is a known split, else raise ValueError."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {SPLITS}")
    return split


class EpisodeStore:
    """Episode store rooted at a folder; see the module docstring for the layout and guarantees.

    `put` writes an episode, `ids`/`info`/`read`/`load` look it up, `refresh` picks up other processes' files
    and `clear(split)` deletes a whole split (the reference Delta-IRIS empties the test split every 50 epochs
    so that test data stays recent); a store killed mid-clear still opens, holding whole episodes only.
    """

    def __init__(self, root: Path, marker: dict):
        """Use `EpisodeStore.create` or `EpisodeStore.open`."""
        self.root = root
        self.env_id: str = marker["env_id"]
        self.frame_shape: tuple[int, ...] = tuple(marker.get("frame_shape", (64, 64, 3)))
        self.num_actions: int | None = marker.get("num_actions")
        """Actions are in [0, num_actions); None for stores made without it (then only >= 0 is checked)."""
        self._index = StoreIndex(root, SPLITS, self.frame_shape)
        self._infos, self._corrupt = self._index.infos, self._index.corrupt  # shared, read-only here
        self.problems: list[str] = self._index.problems
        """Every corrupt file found (path: reason), each also reported by a warning."""
        self._maps = EpisodeMaps(_MAX_OPEN_MAPS)
        self._split_cache: dict[str, tuple[int, np.ndarray, np.ndarray]] = {}
        self.generation = 0
        """Incremented whenever the index changes (a put, a clear or a refresh that found changes)."""
        self.refresh(clean=True)

    @classmethod
    def create(
        cls,
        root: str | Path,
        env_id: str,
        exist_ok: bool = False,
        frame_shape: tuple[int, ...] | None = None,
        num_actions: int | None = None,
    ) -> EpisodeStore:
        """Create an empty store at `root` (an absent or empty folder); with exist_ok, open an existing one.

        frame_shape is the (H, W, C) of every frame, (64, 64, 3) if None; an existing store must match it.
        num_actions (the env's action count) makes `put` refuse actions outside [0, num_actions).
        """
        root = Path(root)
        if (root / MARKER).exists():
            if not exist_ok:
                raise StoreError(f"{root} is already an episode store (pass exist_ok=True to open it)")
            store = cls.open(root)
            if store.env_id != env_id:
                raise StoreError(f"{root} is a store for env {store.env_id!r}, not {env_id!r}")
            if frame_shape is not None and tuple(frame_shape) != store.frame_shape:
                raise StoreError(
                    f"{root} holds frames of shape {store.frame_shape}, not {tuple(frame_shape)}"
                )
            if num_actions is not None and store.num_actions not in (None, int(num_actions)):
                raise StoreError(f"{root} holds actions of {store.num_actions} kinds, not {num_actions}")
            return store
        marker = store_marker.new_marker(env_id, frame_shape, num_actions)  # ValueError for bad sizes
        if root.exists() and (not root.is_dir() or any(root.iterdir())):
            raise StoreError(f"{root} exists and is not an empty folder; refusing to turn it into a store")
        root.mkdir(parents=True, exist_ok=True)
        for split in SPLITS:
            (root / split).mkdir(exist_ok=True)
        store_marker.write_marker(root, marker)
        return cls(root, marker)

    @classmethod
    def open(cls, root: str | Path) -> EpisodeStore:
        """Open an existing store, reading only file headers; StoreError if `root` is not a store."""
        root = Path(root)
        if not root.is_dir():
            raise StoreError(
                f"{root} does not exist or is not a folder, so it is not a deltasim episode store"
            )
        return cls(root, store_marker.read_marker(root))

    def path_for(self, episode_id: int, split: str) -> Path:
        """File path of an episode id in a split."""
        return self.root / split / f"{episode_id // 1000:03d}" / f"{episode_id:06d}{SUFFIX}"

    def refresh(self, clean: bool = False) -> None:
        """Rescan the folders: index new or changed files (headers only), drop vanished ones.

        Needed only to see files written by another process; `put` updates the index itself.
        With `clean`, leftover temp files of dead writers are deleted.
        """
        self._index.next_id = max(self._index.next_id, store_marker.next_id(self.root))
        changed = self._index.scan(clean)
        for episode_id in changed:
            self._maps.drop(episode_id)
        if changed:
            self.generation += 1

    def put(
        self, episode: Episode, split: str = "train", episode_id: int | None = None, complete: bool = True
    ) -> int:
        """Write an episode atomically and return its id.

        episode_id=None allocates a new id. Passing the id of an existing *incomplete* episode replaces it
        (the collector rewrites an in-progress episode as it grows); complete episodes cannot be replaced.
        """
        check_split(split)
        episode.validate()
        if len(episode) == 0:
            raise ValueError("cannot store an empty episode (it needs at least one frame)")
        if tuple(episode.frames.shape[1:]) != self.frame_shape:
            raise ValueError(
                f"frame shape {episode.frames.shape[1:]} does not match the store's {self.frame_shape}"
            )
        check_values(episode, self.num_actions)
        if episode_id is None:
            episode_id = self._index.next_id
            while self.path_for(episode_id, "train").exists() or self.path_for(episode_id, "test").exists():
                episode_id += 1  # written by another process since our last scan
        else:
            episode_id = int(episode_id)
            if episode_id < 0:
                raise ValueError(f"episode_id must be >= 0, got {episode_id}")
            if episode_id in self._corrupt:
                raise StoreError(f"cannot replace episode {episode_id}: {self._corrupt[episode_id][1]}")
            existing = self._infos.get(episode_id)
            if existing is not None and existing.complete:
                raise StoreError(f"{existing.path}: episode {episode_id} is complete and cannot be replaced")
            if existing is not None and existing.split != split:
                raise StoreError(
                    f"{existing.path}: episode {episode_id} is in split {existing.split!r}, not {split!r}"
                )
            if existing is None and self.path_for(episode_id, split).exists():
                raise StoreError(
                    f"{self.path_for(episode_id, split)} exists but is not indexed; call refresh()"
                )
        achievements = {str(k): int(v) for k, v in episode.achievements.items()}
        meta = {
            "episode_id": str(episode_id),
            "split": split,
            "complete": "true" if complete else "false",
            "env_id": self.env_id,
            "achievements": json.dumps(achievements),
        }
        if episode.unlock_steps is not None:
            meta["unlock_steps"] = json.dumps(episode.unlock_steps)
        if episode.event_steps is not None:
            meta["event_steps"] = json.dumps(episode.event_steps)
        path = self.path_for(episode_id, split)
        self._maps.drop(episode_id)
        atomic_write(path, encode_episode(episode, meta))
        self._index.add(EpisodeInfo(episode_id, split, len(episode), complete, path, achievements,
                                    None if episode.unlock_steps is None else dict(episode.unlock_steps),
                                    None if episode.event_steps is None
                                    else {k: list(v) for k, v in episode.event_steps.items()}))
        self.generation += 1
        return episode_id

    def clear(self, split: str) -> int:
        """Delete every episode file of `split` (complete, in progress or corrupt); returns how many.

        Crash-safe: the marker's `next_id` is raised first (so ids of deleted episodes are never handed out
        again), then the files are unlinked one by one (each unlink is atomic, so a kill mid-clear leaves
        whole episodes only) and last the emptied id folders are removed. Temp files of live writers, and so their
        folders, are left alone; do not clear a split that another process is writing to.
        """
        check_split(split)
        split_dir = self.root / split
        folders = scan_split(split_dir, clean_temps=True)
        files = [(episode_id, Path(entry.path)) for _, found in folders for episode_id, entry in found]
        if files:  # no id below the highest deleted one is allocated again, by this or any later process
            self._index.next_id = max(self._index.next_id, max(episode_id for episode_id, _ in files) + 1)
            store_marker.raise_next_id(self.root, self._index.next_id)
        for episode_id in {episode_id for episode_id, _ in files} | set(self.ids(split)):
            self._maps.drop(episode_id)  # close the memory maps before their files go
        removed = 0
        try:
            for _, path in files:
                try:
                    path.unlink()
                    removed += 1
                except FileNotFoundError:
                    pass  # already gone (another process)
            for folder, _ in folders:
                try:
                    folder.rmdir()
                except OSError:
                    pass  # still holds a live writer's temp file or a new episode
        except BaseException:
            self.refresh()  # index what is left
            raise
        if folders:
            fsync_dir(split_dir)
        self._index.drop_split(split)
        self.generation += 1
        return removed

    def ids(self, split: str = "train", complete_only: bool = False) -> list[int]:
        """Sorted ids of the readable episodes of a split."""
        check_split(split)
        return sorted(
            i for i, e in self._infos.items() if e.split == split and (e.complete or not complete_only)
        )

    def info(self, episode_id: int) -> EpisodeInfo:
        """Index entry of an episode; StoreError if it is unknown or corrupt."""
        info = self._infos.get(episode_id)
        if info is None:
            if episode_id in self._corrupt:
                raise StoreError(f"corrupt episode file {self._corrupt[episode_id][1]}")
            raise StoreError(f"{self.root}: no episode with id {episode_id}")
        return info

    def episode_lengths(self, split: str = "train") -> tuple[np.ndarray, np.ndarray]:
        """(ids, lengths) int64 arrays of a split sorted by id; cached until the index changes."""
        check_split(split)
        cached = self._split_cache.get(split)
        if cached is None or cached[0] != self.generation:
            ids = np.asarray(self.ids(split), dtype=np.int64)
            lengths = np.asarray([self._infos[int(i)].length for i in ids], dtype=np.int64)
            cached = (self.generation, ids, lengths)
            self._split_cache[split] = cached
        return cached[1], cached[2]

    def _mapped(self, episode_id: int) -> tuple[EpisodeHeader, np.memmap]:
        """Header and memory map of an episode file (`EpisodeMaps`: parsed and checksum-checked once)."""
        return self._maps.get(episode_id, self.info(episode_id).path)

    def verify(self, split: str | None = None) -> list[str]:
        """Read every episode of `split` (both if None) once and check its checksum; returns one problem per
        bad file (path and reason), also given as a warning each. Files without a checksum are only parsed."""
        problems = []
        for s in SPLITS if split is None else (split,):
            for episode_id in self.ids(s):
                try:
                    self._mapped(episode_id)
                except StoreError as err:
                    problems.append(str(err))
                    warnings.warn(str(err), stacklevel=2)
        return problems

    def require_intact(self) -> None:
        """`verify()` the whole store; StoreError naming every corrupt file if there is any."""
        problems = self.verify()
        if problems:
            raise StoreError(f"{self.root}: {len(problems)} corrupt episode file(s): {'; '.join(problems)}")

    def read(self, episode_id: int, start: int, stop: int) -> dict[str, np.ndarray]:
        """Copy of steps [start, stop) of an episode, keyed like the Episode arrays; only that part is read."""
        length = self.info(episode_id).length
        if not 0 <= start <= stop <= length:
            raise ValueError(
                f"read({episode_id}, {start}, {stop}) out of range for an episode of length {length}"
            )
        header, buf = self._mapped(episode_id)
        if header.length < stop:
            raise StoreError(f"{self.info(episode_id).path} changed on disk; call refresh()")
        out = {}
        for name in ARRAY_FIELDS:
            shape, offset = header.entries[name]
            row = int(np.prod(shape[1:], dtype=np.int64)) * FIELD_DTYPES[name].itemsize
            a = header.data_start + offset + start * row
            part = buf[a : a + (stop - start) * row].view(FIELD_DTYPES[name])
            out[name] = np.array(part.reshape((stop - start, *shape[1:])))
        return out

    def load(self, episode_id: int) -> Episode:
        """The whole episode in memory; StoreError naming the path if its file is corrupt."""
        info = self.info(episode_id)
        unlock_steps = None if info.unlock_steps is None else dict(info.unlock_steps)
        event_steps = None if info.event_steps is None else {k: list(v) for k, v in info.event_steps.items()}
        return Episode(**self.read(episode_id, 0, info.length), achievements=dict(info.achievements),
                       unlock_steps=unlock_steps, event_steps=event_steps)

    def num_frames(self, split: str = "train") -> int:
        """Total stored steps of a split."""
        return int(self.episode_lengths(split)[1].sum())

    def num_episodes(self, split: str = "train") -> int:
        """Number of readable episodes of a split."""
        return len(self.episode_lengths(split)[0])

    def close(self) -> None:
        """Drop all open memory maps (the store stays usable; maps reopen on demand)."""
        self._maps.clear()

    def __enter__(self) -> EpisodeStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return (
            f"EpisodeStore({str(self.root)!r}, env_id={self.env_id!r}, train={self.num_episodes('train')} eps/"
            f"{self.num_frames('train')} frames, test={self.num_episodes('test')} eps)"
        )
