"""The marker file `deltasim-store.json` at the root of an episode store: what makes a folder a store.

It is a small JSON object::

    {"format": "deltasim-episode-store", "version": 1, "env_id": "...", "frame_shape": [H, W, C],
     "num_actions": A, "next_id": N}

`num_actions` is optional (stores made before it have none): with it, `EpisodeStore.put` refuses actions
outside [0, A).
`next_id` is optional: it is written only when `EpisodeStore.clear` deletes episodes, and is the id floor
below which no new episode id may be handed out (so ids of deleted episodes are never reused). Every write
is atomic (see `deltasim.data.atomic_files`), so a killed process leaves the old or the new marker, never a
torn one. A marker of a newer `version` than this code knows is refused.
"""

from __future__ import annotations

import json
from pathlib import Path

from deltasim.data.atomic_files import atomic_write

STORE_FORMAT = "deltasim-episode-store"
STORE_VERSION = 1
MARKER = "deltasim-store.json"


class StoreError(Exception):
    """A problem with an episode store or one of its files; the message names the path and the problem."""


def new_marker(env_id: str, frame_shape: tuple[int, ...] | None = None, num_actions: int | None = None) -> dict:
    """The marker of a fresh store for `env_id` whose frames are (H, W, C) = `frame_shape`, (64, 64, 3) if None,
    and whose actions are in [0, num_actions) (unchecked if None).

    ValueError if `frame_shape` is not three positive sizes or `num_actions` is not positive.
    """
    frame_shape = (64, 64, 3) if frame_shape is None else tuple(int(s) for s in frame_shape)
    if len(frame_shape) != 3 or min(frame_shape) < 1:
        raise ValueError(f"frame_shape must be (H, W, C) with positive sizes, got {frame_shape}")
    marker = {"format": STORE_FORMAT, "version": STORE_VERSION, "env_id": env_id, "frame_shape": list(frame_shape)}
    if num_actions is not None:
        if int(num_actions) < 1:
            raise ValueError(f"num_actions must be positive, got {num_actions}")
        marker["num_actions"] = int(num_actions)
    return marker


def write_marker(root: Path, marker: dict) -> None:
    """Write `marker` as the marker of the store at `root`, atomically (replacing any old one)."""
    atomic_write(root / MARKER, [json.dumps(marker, indent=2).encode()])


def read_marker(root: Path) -> dict:
    """The validated marker of the store at `root`; StoreError if it is missing, unreadable or foreign."""
    marker_path = root / MARKER
    if not marker_path.is_file():
        raise StoreError(f"{root} is not a deltasim episode store (no {MARKER})")
    try:
        marker = json.loads(marker_path.read_text())
        ok = isinstance(marker, dict) and marker.get("format") == STORE_FORMAT and "env_id" in marker
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise StoreError(f"{marker_path} is unreadable or not JSON ({e})") from None
    if not ok:
        raise StoreError(f"{marker_path} is not a deltasim episode store marker: {marker!r}")
    if int(marker.get("version", 0)) > STORE_VERSION:
        raise StoreError(f"{marker_path} has store version {marker['version']}, newer than {STORE_VERSION}")
    return marker


def next_id(root: Path) -> int:
    """The id floor recorded in the marker of the store at `root` (0 if none); StoreError as `read_marker`."""
    return int(read_marker(root).get("next_id", 0))


def raise_next_id(root: Path, next_id: int) -> None:
    """Raise the marker's id floor to `next_id` (atomic; a no-op if it is already at least that high).

    Afterwards no process that honours the marker allocates an id below `next_id`.
    """
    marker = read_marker(root)
    if int(marker.get("next_id", 0)) < next_id:
        marker["next_id"] = next_id
        write_marker(root, marker)
