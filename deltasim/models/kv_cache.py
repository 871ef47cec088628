"""Preallocated key/value caches for incremental (autoregressive) transformer decoding (facts sheet 3.5).

Each layer owns a K and a V tensor of shape (B, heads, max_tokens, head_dim); new keys/values are
written into slices, so decoding one token costs no reallocation. All layers advance together: the
transformer writes every layer at offset `length` and then calls `advance`.

Use a cache only under `torch.no_grad()` or `torch.inference_mode()`: the in-place writes would break
autograd's version checks (writing a tensor that requires grad raises a clear error). A cache created
inside `torch.inference_mode()` holds inference tensors and can only be written inside it again.

Sliding windows. The world model uses learned *absolute* positions added at the input, so every cached
key/value depends on the position its token had when it was fed. Dropping the oldest tokens and
shifting the rest to the front would therefore leave keys whose positions disagree with the restarted
position counter. The correct (and cheap: one batched pass over at most `max_tokens` tokens) way to keep
the most recent n blocks is to `reset()` the cache and feed those blocks again in one call
(`WorldModel.prime`). Rolling back to a *prefix* is valid, though, and `truncate(length)` does that.
"""

from __future__ import annotations

import numpy as np
import torch


class LayerKVCache:
    """Keys and values of one attention layer: two (B, heads, max_tokens, head_dim) buffers."""

    def __init__(
        self,
        batch_size: int,
        num_heads: int,
        max_tokens: int,
        head_dim: int,
        device: torch.device | str,
        dtype: torch.dtype,
    ) -> None:
        shape = (batch_size, num_heads, max_tokens, head_dim)
        self.keys = torch.empty(shape, device=device, dtype=dtype)
        self.values = torch.empty(shape, device=device, dtype=dtype)

    def attention_mask(self, start: int, num_new: int) -> torch.Tensor | None:
        """None: the new tokens use plain causal attention over [0, start + T)."""
        return None

    def write(self, start: int, k: torch.Tensor, v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Store k, v (B, heads, T, head_dim) at [start, start+T); return views of [0, start+T)."""
        if k.requires_grad or v.requires_grad:
            raise RuntimeError(
                "KVCache: keys/values require grad; run cached decoding under torch.no_grad() "
                "or torch.inference_mode()"
            )
        end = start + k.shape[2]
        self.keys[:, :, start:end] = k
        self.values[:, :, start:end] = v
        return self.keys[:, :, :end], self.values[:, :, :end]


class KVCache:
    """Per-layer key/value caches sharing one length counter (the number of tokens already fed)."""

    def __init__(
        self,
        num_layers: int,
        batch_size: int,
        num_heads: int,
        max_tokens: int,
        head_dim: int,
        device: torch.device | str,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        if min(num_layers, batch_size, num_heads, max_tokens, head_dim) < 1:
            raise ValueError(
                f"KVCache: all sizes must be >= 1, got layers={num_layers}, batch={batch_size}, "
                f"heads={num_heads}, max_tokens={max_tokens}, head_dim={head_dim}"
            )
        self.batch_size = batch_size
        self.max_tokens = max_tokens
        self.device = torch.device(device)
        self.layers = [
            self._new_layer(batch_size, num_heads, max_tokens, head_dim, device, dtype)
            for _ in range(num_layers)
        ]
        self.length = 0

    def _new_layer(self, *args) -> LayerKVCache:
        return LayerKVCache(*args)

    @property
    def num_layers(self) -> int:
        """Number of per-layer caches."""
        return len(self.layers)

    @property
    def tokens_left(self) -> int:
        """How many more tokens fit."""
        return self.max_tokens - self.length

    def reset(self) -> None:
        """Forget everything (the buffers are kept and overwritten); positions restart at 0."""
        self.length = 0

    def truncate(self, length: int) -> None:
        """Roll back to the first `length` tokens (a prefix stays valid with absolute positions)."""
        if not 0 <= length <= self.length:
            raise ValueError(f"KVCache.truncate: length must be in [0, {self.length}], got {length}")
        self.length = length

    def rewind(self, num: int) -> None:
        """Forget the last `num` tokens of every row (they are overwritten by the next write)."""
        self.truncate(self.length - num)

    def check_fits(self, batch_size: int, num_new: int) -> None:
        """Raise a clear error if `num_new` tokens of a batch of `batch_size` cannot be appended."""
        if batch_size != self.batch_size:
            raise ValueError(f"KVCache: built for batch size {self.batch_size}, got a batch of {batch_size}")
        if num_new > self.tokens_left:
            raise ValueError(
                f"KVCache: cannot append {num_new} tokens, {self.length}/{self.max_tokens} already used; "
                "reset() the cache and re-prime it with the most recent blocks"
            )

    def advance(self, num_new: int) -> None:
        """Move the length counter past `num_new` tokens written into every layer."""
        self.check_fits(self.batch_size, num_new)
        self.length += num_new


class RowKVCache(KVCache):
    """A KV cache whose rows have their own lengths, for a batch of independent imagined episodes.

    Row r holds `lengths[r]` tokens; new tokens of row r are written at [lengths[r], lengths[r] + T) and
    attend causally to that row's own tokens only, with positions restarting at 0 per row. One row can be
    re-primed (an episode reset, or a sliding-window re-prime) without touching the others: prime it in a
    small `KVCache` of its own, then `load_rows`. All rows must sit at the same position inside a block;
    `length` reports that shared phase through row 0 (the dream env guarantees it).

    Lengths live on the host (numpy) and on the device, so choosing rows to re-prime needs no device sync.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.host_lengths = np.zeros(self.batch_size, dtype=np.int64)
        self.lengths = torch.zeros(self.batch_size, dtype=torch.long, device=self.device)
        self._mask: torch.Tensor | None = None

    def _new_layer(self, *args) -> LayerKVCache:
        return RowLayerKVCache(self, *args)

    def _sync_length(self) -> None:
        self.length = int(self.host_lengths[0])
        self._mask = None

    @property
    def max_length(self) -> int:
        """The longest row."""
        return int(self.host_lengths.max())

    @property
    def tokens_left(self) -> int:
        """How many more tokens fit in every row."""
        return self.max_tokens - self.max_length

    def reset(self) -> None:
        """Empty every row."""
        self.host_lengths[:] = 0
        self.lengths.zero_()
        self._sync_length()

    def truncate(self, length: int) -> None:
        """Not meaningful with per-row lengths."""
        raise NotImplementedError("RowKVCache rows are re-primed with load_rows, not truncated")

    def rewind(self, num: int) -> None:
        """Forget the last `num` tokens of every row (a peek at one token, then back)."""
        if not 0 <= num <= int(self.host_lengths.min()):
            raise ValueError(f"RowKVCache.rewind: num must be in [0, {int(self.host_lengths.min())}], got {num}")
        self.host_lengths -= num
        self.lengths -= num
        self._sync_length()

    def positions(self, num_new: int) -> torch.Tensor:
        """Positions of `num_new` tokens appended to every row: (B, T)."""
        self.check_fits(self.batch_size, num_new)
        return self.lengths[:, None] + torch.arange(num_new, device=self.device)

    def attention_mask(self, start: int, num_new: int) -> torch.Tensor:
        """(B, 1, T, S) with S = max_length + T: new token i of row r sees keys j <= lengths[r] + i."""
        if self._mask is None or self._mask.shape[2] != num_new:
            keys = torch.arange(self.max_length + num_new, device=self.device)  # (S,)
            limit = self.lengths[:, None] + torch.arange(num_new, device=self.device)  # (B, T)
            self._mask = (keys[None, None, :] <= limit[:, :, None]).unsqueeze(1)
        return self._mask

    def advance(self, num_new: int) -> None:
        """Every row grew by `num_new` tokens."""
        self.check_fits(self.batch_size, num_new)
        self.host_lengths += num_new
        self.lengths += num_new
        self._sync_length()

    def load_rows(self, rows, source: KVCache) -> None:
        """Replace rows (index array) by the content of `source`, a KVCache primed for exactly those rows."""
        rows_host = np.asarray(rows, dtype=np.int64)
        if source.batch_size != len(rows_host) or source.num_layers != self.num_layers:
            raise ValueError(
                f"RowKVCache.load_rows: source has batch {source.batch_size} and {source.num_layers} layers, "
                f"expected {len(rows_host)} rows and {self.num_layers} layers"
            )
        rows_dev = torch.as_tensor(rows_host, device=self.device)
        n = source.length
        for mine, theirs in zip(self.layers, source.layers, strict=True):
            mine.keys[rows_dev, :, :n] = theirs.keys[:, :, :n].to(mine.keys.dtype)
            mine.values[rows_dev, :, :n] = theirs.values[:, :, :n].to(mine.values.dtype)
        self.host_lengths[rows_host] = n
        self.lengths[rows_dev] = n
        self._sync_length()


class RowLayerKVCache(LayerKVCache):
    """One layer of a `RowKVCache`: writes go to each row's own offset."""

    def __init__(self, parent: RowKVCache, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # Masked keys still meet a 0 weight in attention, and 0 * NaN from uninitialised memory is NaN.
        self.keys.zero_()
        self.values.zero_()
        self.parent = parent

    def attention_mask(self, start: int, num_new: int) -> torch.Tensor:
        """The parent's per-row causal mask."""
        return self.parent.attention_mask(start, num_new)

    def write(self, start: int, k: torch.Tensor, v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Store k, v (B, heads, T, head_dim) at each row's [length, length + T); return keys [0, S)."""
        if k.requires_grad or v.requires_grad:
            raise RuntimeError("RowKVCache: keys/values require grad; imagine under torch.no_grad()")
        num_new = k.shape[2]
        index = self.parent.lengths[:, None] + torch.arange(num_new, device=k.device)  # (B, T)
        index = index[:, None, :, None].expand(-1, k.shape[1], -1, k.shape[3])
        self.keys.scatter_(2, index, k.to(self.keys.dtype))
        self.values.scatter_(2, index, v.to(self.values.dtype))
        end = self.parent.max_length + num_new
        return self.keys[:, :, :end], self.values[:, :, :end]
