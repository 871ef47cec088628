"""One episode of real experience as aligned numpy arrays, and its safetensors file format.

File format (a plain safetensors file, readable by `safetensors.safe_open`): the five arrays of `Episode`
and string metadata {format, version, episode_id, split, complete, env_id, achievements (JSON), unlock_steps
(JSON, optional), event_steps (JSON, optional), crc32}.
`crc32` is the CRC-32 of the whole data buffer (every array's bytes, in file order); files written before it
existed have none and are read unchecked.
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from deltasim.data.unlocks import check_event_steps, check_unlock_steps

ARRAY_FIELDS = ("frames", "actions", "rewards", "terminated", "truncated")
"""Names of the per-step arrays of an `Episode`, in storage order."""

FIELD_DTYPES = {
    "frames": np.dtype(np.uint8),
    "actions": np.dtype(np.int64),
    "rewards": np.dtype(np.float32),
    "terminated": np.dtype(np.bool_),
    "truncated": np.dtype(np.bool_),
}
"""Required dtype of each per-step array."""


@dataclass
class Episode:
    """One (possibly still running) episode. Index t holds the observation *before* action t.

    The frame after the final action is not stored, so all arrays have the same length T.
    """

    frames: np.ndarray  # (T, H, W, C) uint8, HWC like the env's obs (64, 64, 3 for Crafter)
    actions: np.ndarray  # (T,) int64
    rewards: np.ndarray  # (T,) float32, reward received after action t
    terminated: np.ndarray  # (T,) bool, True at the last step if the episode ended by termination
    truncated: np.ndarray  # (T,) bool, True at the last step if it ended by a time limit
    achievements: dict[str, int] = field(default_factory=dict)
    """Final cumulative achievement counts (Crafter's info["achievements"]); empty if unknown."""
    unlock_steps: dict[str, int] | None = None
    """Crafter: achievement name -> the step whose action first unlocked it (`deltasim.data.unlocks`); None
    where not recorded (other envs, stores collected before it existed)."""
    event_steps: dict[str, list[int]] | None = None
    """Crafter: achievement name -> every step whose action raised its count, in order (the first is its unlock
    step; `deltasim.data.unlocks`); None where not recorded (stores collected before session 19)."""

    @classmethod
    def from_arrays(
        cls,
        frames,
        actions,
        rewards,
        terminated=None,
        truncated=None,
        achievements: dict[str, int] | None = None,
        unlock_steps: dict[str, int] | None = None,
        event_steps: dict[str, list[int]] | None = None,
    ) -> Episode:
        """Build an episode from array-likes, converting to the required dtypes (flags default to False)."""
        frames = np.asarray(frames, dtype=np.uint8)
        n = len(frames)
        terminated = np.zeros(n, bool) if terminated is None else terminated
        truncated = np.zeros(n, bool) if truncated is None else truncated
        episode = cls(
            frames=frames,
            actions=np.asarray(actions, dtype=np.int64),
            rewards=np.asarray(rewards, dtype=np.float32),
            terminated=np.asarray(terminated, dtype=np.bool_),
            truncated=np.asarray(truncated, dtype=np.bool_),
            achievements={str(k): int(v) for k, v in (achievements or {}).items()},
            unlock_steps=None if unlock_steps is None else {str(k): int(v) for k, v in unlock_steps.items()},
            event_steps=None if event_steps is None
            else {str(k): [int(s) for s in v] for k, v in event_steps.items()},
        )
        episode.validate()
        return episode

    def __len__(self) -> int:
        """Number of stored steps T."""
        return int(len(self.actions))

    @property
    def ended(self) -> bool:
        """True if the last step terminated or truncated the episode."""
        if len(self) == 0:
            return False
        return bool(self.terminated[-1] or self.truncated[-1])

    def validate(self) -> None:
        """Check shapes and dtypes; raise ValueError naming the problem."""
        for name in ARRAY_FIELDS:
            value = getattr(self, name)
            if not isinstance(value, np.ndarray):
                raise ValueError(f"Episode.{name} must be a numpy array, got {type(value).__name__}")
            if value.dtype != FIELD_DTYPES[name]:
                raise ValueError(f"Episode.{name} must have dtype {FIELD_DTYPES[name]}, got {value.dtype}")
        if self.frames.ndim != 4:
            raise ValueError(f"Episode.frames must have shape (T, H, W, C), got {self.frames.shape}")
        n = len(self.frames)
        for name in ARRAY_FIELDS[1:]:
            value = getattr(self, name)
            if value.shape != (n,):
                raise ValueError(f"Episode.{name} must have shape ({n},) to match frames, got {value.shape}")
        for name in ("terminated", "truncated"):
            if n > 1 and getattr(self, name)[:-1].any():
                first = int(np.flatnonzero(getattr(self, name)[:-1])[0])
                raise ValueError(
                    f"Episode.{name} is True at step {first} of {n}; an episode must end at its first "
                    "end flag (only the last step may be True)"
                )
        if not isinstance(self.achievements, dict):
            raise ValueError(f"Episode.achievements must be a dict, got {type(self.achievements).__name__}")
        if self.unlock_steps is not None:
            check_unlock_steps(self.unlock_steps, n)
        if self.event_steps is not None:
            check_event_steps(self.event_steps, n, self.unlock_steps)

    def slice(self, start: int, stop: int) -> Episode:
        """Steps [start, stop) as a new episode sharing memory (achievements are kept only if stop == T,
        unlock and event steps only if start == 0)."""
        n = len(self)
        if not 0 <= start <= stop <= n:
            raise ValueError(f"Episode.slice({start}, {stop}) out of range for an episode of length {n}")
        terminated = self.terminated[start:stop]
        truncated = self.truncated[start:stop]
        return Episode(
            frames=self.frames[start:stop],
            actions=self.actions[start:stop],
            rewards=self.rewards[start:stop],
            terminated=terminated,
            truncated=truncated,
            achievements=dict(self.achievements) if stop == n else {},
            unlock_steps=None if self.unlock_steps is None or start != 0
            else {k: v for k, v in self.unlock_steps.items() if v < stop},
            event_steps=None if self.event_steps is None or start != 0
            else {k: kept for k, v in self.event_steps.items() if (kept := [s for s in v if s < stop])},
        )

    def arrays(self) -> dict[str, np.ndarray]:
        """The per-step arrays keyed by field name (the same keys `EpisodeStore.read` returns)."""
        return {name: getattr(self, name) for name in ARRAY_FIELDS}


def check_values(episode: Episode, num_actions: int | None = None) -> None:
    """ValueError unless every action is in [0, num_actions) (>= 0 if None) and every reward is finite."""
    actions = episode.actions
    outside = (actions < 0) | (actions >= num_actions) if num_actions is not None else actions < 0
    if outside.any():
        allowed = f"[0, {num_actions})" if num_actions is not None else ">= 0"
        raise ValueError(f"action {int(actions[outside][0])} is outside the store's action range {allowed}")
    if not np.isfinite(episode.rewards).all():
        step = int(np.flatnonzero(~np.isfinite(episode.rewards))[0])
        raise ValueError(f"reward {episode.rewards[step]} at step {step} is not finite")


EPISODE_FORMAT = "deltasim-episode"
EPISODE_VERSION = 1
_ST_DTYPES = {"frames": "U8", "actions": "I64", "rewards": "F32", "terminated": "BOOL", "truncated": "BOOL"}
_WRITE_ORDER = ("actions", "rewards", "frames", "terminated", "truncated")  # keeps every array aligned
_MAX_HEADER = 1 << 20


@dataclass
class EpisodeHeader:
    """Decoded header of an episode file."""

    length: int
    data_start: int  # byte offset of the data buffer in the file
    entries: dict[str, tuple[tuple[int, ...], int]]  # name -> (shape, byte offset from data_start)
    episode_id: int
    split: str
    complete: bool
    achievements: dict[str, int]
    crc32: int | None = None  # CRC-32 of the data buffer; None in files written before checksums
    data_bytes: int = 0  # size of the data buffer
    unlock_steps: dict[str, int] | None = None  # see Episode.unlock_steps
    event_steps: dict[str, list[int]] | None = None  # see Episode.event_steps


def data_checksum(chunks) -> int:
    """CRC-32 of byte chunks taken in order (what `crc32` in an episode header covers)."""
    crc = 0
    for chunk in chunks:
        crc = zlib.crc32(chunk, crc)
    return crc


def encode_episode(episode: Episode, meta: dict[str, str]) -> list:
    """Serialise an episode as safetensors byte chunks: 8-byte length, JSON header, raw arrays."""
    arrays = [np.ascontiguousarray(getattr(episode, name)).reshape(-1) for name in _WRITE_ORDER]
    chunks = [memoryview(a.view(np.uint8)) for a in arrays]
    meta = {**meta, "crc32": str(data_checksum(chunks))}
    header: dict = {"__metadata__": {"format": EPISODE_FORMAT, "version": str(EPISODE_VERSION), **meta}}
    offset = 0
    for name, a in zip(_WRITE_ORDER, arrays, strict=True):
        shape = list(getattr(episode, name).shape)
        header[name] = {
            "dtype": _ST_DTYPES[name],
            "shape": shape,
            "data_offsets": [offset, offset + a.nbytes],
        }
        offset += a.nbytes
    raw = json.dumps(header, separators=(",", ":")).encode()
    raw += b" " * (-len(raw) % 8)  # pad like safetensors does, so the data stays 8-byte aligned
    return [len(raw).to_bytes(8, "little"), raw, *chunks]


def parse_header(read: Callable[[int, int], bytes], size: int) -> EpisodeHeader:
    """Decode and check an episode file header; `read(offset, n)` reads file bytes; ValueError on problems."""
    if size < 8:
        raise ValueError(f"file has {size} bytes, too short for a safetensors header")
    n = int.from_bytes(read(0, 8), "little")
    if n > min(_MAX_HEADER, size - 8):
        raise ValueError(f"header length {n} is impossible for a file of {size} bytes")
    try:
        doc = json.loads(read(8, n))
        meta = doc["__metadata__"]
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as e:
        raise ValueError(
            f"header is not safetensors JSON with __metadata__ ({type(e).__name__}: {e})"
        ) from None
    if not isinstance(meta, dict) or meta.get("format") != EPISODE_FORMAT:
        raise ValueError(f"metadata {meta!r} is not of format {EPISODE_FORMAT!r}")
    try:
        version, episode_id = int(meta["version"]), int(meta["episode_id"])
        complete = {"true": True, "false": False}[meta["complete"]]
        achievements = {str(k): int(v) for k, v in json.loads(meta.get("achievements", "{}")).items()}
        crc32 = int(meta["crc32"]) if "crc32" in meta else None
        unlock_steps = None
        if "unlock_steps" in meta:
            unlock_steps = {str(k): int(v) for k, v in json.loads(meta["unlock_steps"]).items()}
        event_steps = None
        if "event_steps" in meta:
            event_steps = {str(k): [int(s) for s in v] for k, v in json.loads(meta["event_steps"]).items()}
    except (KeyError, ValueError, TypeError, AttributeError) as e:
        raise ValueError(f"bad episode metadata {meta!r} ({type(e).__name__}: {e})") from None
    if version > EPISODE_VERSION:
        raise ValueError(f"episode format version {version} is newer than supported ({EPISODE_VERSION})")
    entries = {}
    for name in ARRAY_FIELDS:
        entry = doc.get(name) if isinstance(doc.get(name), dict) else {}
        shape, offsets = entry.get("shape"), entry.get("data_offsets")
        if entry.get("dtype") != _ST_DTYPES[name]:
            raise ValueError(f"tensor {name!r} is missing or not of dtype {_ST_DTYPES[name]}")
        if not (isinstance(shape, list) and all(isinstance(s, int) and s >= 0 for s in shape)):
            raise ValueError(f"tensor {name!r} has a bad shape {shape!r}")
        nbytes = int(np.prod(shape, dtype=np.int64)) * FIELD_DTYPES[name].itemsize
        ok = isinstance(offsets, list) and len(offsets) == 2 and all(isinstance(o, int) for o in offsets)
        if not (ok and 0 <= offsets[0] == offsets[1] - nbytes):
            raise ValueError(
                f"tensor {name!r} has data_offsets {offsets!r} that do not fit its shape {shape}"
            )
        if 8 + n + offsets[1] > size:
            raise ValueError(
                f"data of tensor {name!r} ends at byte {8 + n + offsets[1]} but the file has only {size} bytes"
                " (truncated?)"
            )
        entries[name] = (tuple(shape), offsets[0])
    length = entries["actions"][0][0] if len(entries["actions"][0]) == 1 else -1
    for name, (shape, _) in entries.items():
        if length < 1 or shape[:1] != (length,) or len(shape) != (4 if name == "frames" else 1):
            raise ValueError(f"tensor {name!r} has shape {shape}, inconsistent with {length} steps")
    data_bytes = max(offset + int(np.prod(shape, dtype=np.int64)) * FIELD_DTYPES[name].itemsize
                     for name, (shape, offset) in entries.items())
    if unlock_steps is not None:
        check_unlock_steps(unlock_steps, length)
    if event_steps is not None:
        check_event_steps(event_steps, length, unlock_steps)
    return EpisodeHeader(length, 8 + n, entries, episode_id, str(meta.get("split")), complete, achievements,
                         crc32, data_bytes, unlock_steps, event_steps)


def read_header(path) -> EpisodeHeader:
    """Read only the header of an episode file; ValueError (or OSError) on problems."""
    with open(path, "rb", buffering=0) as f:  # unbuffered: read the header bytes and nothing more
        size = f.seek(0, 2)

        def read(offset: int, n: int) -> bytes:
            f.seek(offset)
            return f.read(n)

        return parse_header(read, size)
