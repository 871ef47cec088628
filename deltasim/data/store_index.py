"""In-RAM index of an episode store's files, built from file headers only and kept in sync by rescans.

A split folder holds id folders (`000`, `001`, ... = id // 1000) of episode files named
`{id:06d}.safetensors`, plus temp files of writers (see `deltasim.data.atomic_files`); anything else is
ignored.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from deltasim.data.atomic_files import is_temp_name, remove_stale_temp
from deltasim.data.episode import EpisodeHeader, read_header

SUFFIX = ".safetensors"


@dataclass
class EpisodeInfo:
    """Index entry of one stored episode (read from its file header only)."""

    id: int
    split: str
    length: int
    complete: bool
    path: Path
    achievements: dict[str, int] = field(default_factory=dict)
    unlock_steps: dict[str, int] | None = None
    """Step of each achievement's first unlock (`Episode.unlock_steps`); None where not recorded."""
    event_steps: dict[str, list[int]] | None = None
    """Every step of each achievement's events (`Episode.event_steps`); None where not recorded."""


def episode_file_id(name: str) -> int | None:
    """Episode id of an episode file name like `000123.safetensors`, None for any other name."""
    stem = name[: -len(SUFFIX)]
    if not (name.endswith(SUFFIX) and stem.isdigit()):
        return None
    return int(stem)


def scan_split(
    split_dir: Path, clean_temps: bool = False
) -> list[tuple[Path, list[tuple[int, os.DirEntry]]]]:
    """Every id folder of a split, sorted, with its episode files as (episode id, dir entry) pairs.

    A missing split folder has no id folders. Temp files are skipped; with `clean_temps` those left by dead
    writers are deleted.
    """
    if not split_dir.is_dir():
        return []
    folders = []
    for sub in sorted(Path(e.path) for e in os.scandir(split_dir) if e.is_dir()):
        files = []
        for entry in os.scandir(sub):
            if is_temp_name(entry.name):
                if clean_temps:
                    remove_stale_temp(Path(entry.path))
                continue
            episode_id = episode_file_id(entry.name)
            if episode_id is not None:
                files.append((episode_id, entry))
        folders.append((sub, files))
    return folders


def checked_header(path: Path, split: str, episode_id: int, frame_shape: tuple[int, ...]) -> EpisodeHeader:
    """Header of an episode file, checked to match where it lies and the store's frame shape.

    Raises OSError or ValueError (with the reason) for an unreadable, corrupt or misplaced file.
    """
    header = read_header(path)
    if header.episode_id != episode_id or header.split != split:
        raise ValueError(f"header says episode {header.episode_id} of split {header.split!r}")
    if header.entries["frames"][0][1:] != frame_shape:
        raise ValueError(f"frame shape {header.entries['frames'][0][1:]} != store's {frame_shape}")
    return header


class StoreIndex:
    """Which episodes a store holds: readable ones in `infos`, corrupt ones in `corrupt`, both keyed by id.

    `next_id` is one above every id seen on disk (callers may raise it further); `problems` lists every
    corrupt file found, each also reported by a warning. A file is re-read only when its mtime or size changed.
    """

    def __init__(self, root: Path, splits: tuple[str, ...], frame_shape: tuple[int, ...]):
        """An empty index of the store at `root`; call `scan` to fill it."""
        self.root = root
        self.splits = splits
        self.frame_shape = frame_shape
        self.infos: dict[int, EpisodeInfo] = {}
        self.corrupt: dict[int, tuple[Path, str]] = {}
        self.problems: list[str] = []
        self.next_id = 0
        self._stats: dict[Path, tuple[int, int]] = {}

    def scan(self, clean: bool = False) -> set[int]:
        """Index new or changed files (headers only), drop vanished ones; returns the ids whose file changed.

        With `clean`, leftover temp files of dead writers are deleted.
        """
        seen: set[Path] = set()
        changed: set[int] = set()
        for split in self.splits:
            for _, files in scan_split(self.root / split, clean_temps=clean):
                for episode_id, entry in files:
                    path = Path(entry.path)
                    seen.add(path)
                    stat = entry.stat()
                    if self._stats.get(path) != (stat.st_mtime_ns, stat.st_size):
                        self._index_file(path, split, episode_id, stat)
                        changed.add(episode_id)
        for path in set(self._stats) - seen:
            changed.add(self._forget(path))
        return changed

    def add(self, info: EpisodeInfo) -> None:
        """Record an episode file the store has just written."""
        stat = info.path.stat()
        self._stats[info.path] = (stat.st_mtime_ns, stat.st_size)
        self.infos[info.id] = info
        self.next_id = max(self.next_id, info.id + 1)

    def drop_split(self, split: str) -> list[int]:
        """Forget every file of a split (readable or corrupt); returns their ids."""
        split_dir = self.root / split
        return [self._forget(path) for path in list(self._stats) if path.parent.parent == split_dir]

    def _forget(self, path: Path) -> int:
        episode_id = episode_file_id(path.name)
        self.infos.pop(episode_id, None)
        self.corrupt.pop(episode_id, None)
        del self._stats[path]
        return episode_id

    def _index_file(self, path: Path, split: str, episode_id: int, stat: os.stat_result) -> None:
        self.next_id = max(self.next_id, episode_id + 1)
        self._stats[path] = (stat.st_mtime_ns, stat.st_size)
        try:
            header = checked_header(path, split, episode_id, self.frame_shape)
        except (OSError, ValueError) as e:
            problem = f"{path}: {e}"
            if self.corrupt.get(episode_id) != (path, problem):
                self.problems.append(problem)
                warnings.warn(f"skipping corrupt episode file {problem}", stacklevel=4)
            self.corrupt[episode_id] = (path, problem)
            self.infos.pop(episode_id, None)
        else:
            self.infos[episode_id] = EpisodeInfo(
                episode_id, split, header.length, header.complete, path, header.achievements,
                header.unlock_steps, header.event_steps,
            )
            self.corrupt.pop(episode_id, None)
