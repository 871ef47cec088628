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
        self.layers = [
            LayerKVCache(batch_size, num_heads, max_tokens, head_dim, device, dtype)
            for _ in range(num_layers)
        ]
        self.length = 0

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
