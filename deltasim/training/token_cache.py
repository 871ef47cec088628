"""The frozen tokenizer's Delta-tokens of stored episodes, each transition encoded once.

World-model updates need the tokens of every transition of their segments. Re-encoding each batch through a
frozen tokenizer cost about half of a world-model update's FLOPs; the world-model stage freezes the tokenizer
before the transformer trains, so the tokens of an episode never change and are computed on first use. An
episode that grew since it was encoded (a run still collecting) is encoded again. Tokens of transitions whose
two frames are real are exactly what `tokenizer.burn_in` gives on a batch; padding gets token 0 (the world
model zeroes those itself).
"""

from __future__ import annotations

import torch
from einops import rearrange

from deltasim.data.sampler import Batch
from deltasim.data.store import EpisodeStore


class TokenCache:
    """Tokens (L-1, K) per episode id, under one frozen tokenizer; call `clear()` if the tokenizer changes."""

    def __init__(self, tokenizer, store: EpisodeStore, device: torch.device | str, chunk: int = 128) -> None:
        self.tokenizer, self.store, self.device, self.chunk = tokenizer, store, torch.device(device), chunk
        self._tokens: dict[int, torch.Tensor] = {}

    def clear(self) -> None:
        """Forget every cached episode."""
        self._tokens.clear()

    def __len__(self) -> int:
        return len(self._tokens)

    @torch.no_grad()
    def episode_tokens(self, episode_id: int) -> torch.Tensor:
        """(L-1, K) int64 tokens of the episode's L-1 transitions, on the cache's device."""
        length = self.store.info(episode_id).length
        cached = self._tokens.get(episode_id)
        if cached is not None and cached.shape[0] == length - 1:
            return cached
        self.tokenizer.eval()
        data = self.store.read(episode_id, 0, length)
        frames = rearrange(torch.from_numpy(data["frames"]), "t h w c -> t c h w")  # (L, 3, 64, 64) uint8
        actions = torch.from_numpy(data["actions"]).long()
        parts = []
        for lo in range(0, length - 1, self.chunk):
            hi = min(lo + self.chunk, length - 1)
            prev = frames[lo:hi].to(self.device).float().div_(255.0)
            nxt = frames[lo + 1:hi + 1].to(self.device).float().div_(255.0)
            parts.append(self.tokenizer.encode(prev, actions[lo:hi].to(self.device), nxt).ids)
        k = self.tokenizer.tokens_per_frame
        tokens = torch.cat(parts) if parts else torch.zeros(0, k, dtype=torch.long, device=self.device)
        self._tokens[episode_id] = tokens
        return tokens

    def batch_tokens(self, batch: Batch) -> torch.Tensor:
        """(B, T-1, K) tokens of a sampled batch's transitions; 0 where a transition touches padding."""
        b, t = batch.actions.shape
        out = torch.zeros(b, t - 1, self.tokenizer.tokens_per_frame, dtype=torch.long, device=self.device)
        return gather_segments(batch, self.episode_tokens, out)


def gather_segments(batch: Batch, episode_rows, out: torch.Tensor) -> torch.Tensor:
    """Fill `out` (R, W, ...) with the rows of the first R segments of `batch`: segment r takes
    `episode_rows(episode)[start + j]` at position j where that row exists (`batch.starts` may be negative with
    left padding); other positions keep `out`'s values. Returns `out`."""
    width = out.shape[1]
    for row, (episode, start) in enumerate(zip(batch.episode_ids[:len(out)].tolist(),
                                               batch.starts[:len(out)].tolist(), strict=True)):
        rows = episode_rows(episode)
        lo, hi = max(0, -start), min(width, rows.shape[0] - start)
        if hi > lo:
            out[row, lo:hi] = rows[start + lo:start + hi]
    return out
