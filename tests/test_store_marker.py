"""The store marker file: creation, validation on read and the crash-safe `next_id` floor."""

import json

import numpy as np
import pytest

from deltasim.data.episode import Episode
from deltasim.data.store import EpisodeStore
from deltasim.data.store_marker import (
    MARKER,
    STORE_FORMAT,
    STORE_VERSION,
    StoreError,
    new_marker,
    next_id,
    raise_next_id,
    read_marker,
    write_marker,
)


def test_new_marker_defaults_and_validates_frame_shape():
    marker = new_marker("crafter")
    assert marker == {
        "format": STORE_FORMAT,
        "version": STORE_VERSION,
        "env_id": "crafter",
        "frame_shape": [64, 64, 3],
    }
    assert new_marker("atari", (84, 84, 1))["frame_shape"] == [84, 84, 1]
    for bad in [(64, 64), (64, 0, 3), (1, 2, 3, 4)]:
        with pytest.raises(ValueError, match="frame_shape must be"):
            new_marker("crafter", bad)


def test_write_then_read_round_trips_and_next_id_defaults_to_zero(tmp_path):
    write_marker(tmp_path, new_marker("crafter", (8, 8, 3)))
    assert read_marker(tmp_path)["frame_shape"] == [8, 8, 3]
    assert json.loads((tmp_path / MARKER).read_text())["env_id"] == "crafter"
    assert next_id(tmp_path) == 0
    assert not [p for p in tmp_path.iterdir() if p.name != MARKER]  # no temp file left behind


def test_read_marker_rejects_missing_garbage_foreign_and_newer(tmp_path):
    with pytest.raises(StoreError, match="no deltasim-store.json"):
        read_marker(tmp_path)
    path = tmp_path / MARKER
    path.write_bytes(b"\xff not json")
    with pytest.raises(StoreError, match="unreadable or not JSON"):
        read_marker(tmp_path)
    for foreign in [[1, 2], {"format": STORE_FORMAT}, {"format": "other", "env_id": "crafter"}]:
        path.write_text(json.dumps(foreign))
        with pytest.raises(StoreError, match="not a deltasim episode store marker"):
            read_marker(tmp_path)
    path.write_text(json.dumps({**new_marker("crafter"), "version": STORE_VERSION + 1}))
    with pytest.raises(StoreError, match="newer than"):
        read_marker(tmp_path)


def test_raise_next_id_only_ever_raises(tmp_path):
    write_marker(tmp_path, new_marker("crafter"))
    raise_next_id(tmp_path, 7)
    assert next_id(tmp_path) == 7
    raise_next_id(tmp_path, 3)  # lower: the floor stays
    assert next_id(tmp_path) == 7
    assert read_marker(tmp_path)["env_id"] == "crafter"  # the other fields survive the rewrite


def test_store_honours_a_raised_floor_from_another_process(tmp_path):
    store = EpisodeStore.create(tmp_path / "s", "crafter", frame_shape=(8, 8, 3))
    raise_next_id(store.root, 40)  # as another process's clear would
    store.refresh()
    t = 2  # (T,) steps
    episode = Episode(
        frames=np.zeros((t, 8, 8, 3), np.uint8),
        actions=np.zeros(t, np.int64),
        rewards=np.zeros(t, np.float32),
        terminated=np.zeros(t, bool),
        truncated=np.zeros(t, bool),
    )
    assert store.put(episode) == 40
