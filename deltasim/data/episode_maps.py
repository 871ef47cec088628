"""Reading episode files: memory maps in a small LRU, each file's header parsed and its checksum checked once.

`EpisodeStore` keeps one `EpisodeMaps`; RAM does not grow with the store (only `max_open` files are mapped,
and a map's pages are the OS page cache's). A file whose data does not match the CRC-32 in its header raises a
`StoreError` naming it, every time it is asked for (see `deltasim.data.episode` for the format). A file that
matched is not checked again when it is mapped again after leaving the LRU, until `drop` says it changed.
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import numpy as np

from deltasim.data.episode import EpisodeHeader, data_checksum, parse_header
from deltasim.data.store_marker import StoreError


class EpisodeMaps:
    """Header and memory map of each recently read episode file, by id (least recently used dropped first)."""

    def __init__(self, max_open: int = 32) -> None:
        self.max_open = max_open
        self._maps: OrderedDict[int, tuple[EpisodeHeader, np.memmap]] = OrderedDict()
        self._verified: set[int] = set()  # ids whose file matched its checksum since it last changed

    def get(self, episode_id: int, path: Path) -> tuple[EpisodeHeader, np.memmap]:
        """(header, map) of the episode file at `path`; StoreError if it is unreadable or corrupt."""
        if episode_id in self._maps:
            self._maps.move_to_end(episode_id)
            return self._maps[episode_id]
        try:
            buf = np.memmap(path, dtype=np.uint8, mode="r")
            header = parse_header(lambda offset, n: buf[offset : offset + n].tobytes(), len(buf))
        except (OSError, ValueError) as e:
            raise StoreError(f"cannot read episode file {path}: {e}") from None
        if episode_id not in self._verified:
            data = buf[header.data_start : header.data_start + header.data_bytes]
            if header.crc32 is not None and data_checksum([data]) != header.crc32:
                raise StoreError(
                    f"corrupt episode file {path}: its data does not match the checksum in its header "
                    "(flipped or overwritten bytes); delete or move the file and the store indexes without it"
                )
            self._verified.add(episode_id)
        self._maps[episode_id] = (header, buf)
        while len(self._maps) > self.max_open:
            self._maps.popitem(last=False)
        return header, buf

    def drop(self, episode_id: int) -> None:
        """Forget (close) the map of one episode, e.g. before its file is replaced or deleted (so it is
        checked again when next read)."""
        self._maps.pop(episode_id, None)
        self._verified.discard(episode_id)

    def clear(self) -> None:
        """Close every map (files already checked stay checked)."""
        self._maps.clear()
