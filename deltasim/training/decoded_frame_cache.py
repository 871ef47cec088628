"""The frames the dream would show for stored episodes: the frozen tokenizer's open-loop decodings.

In the dream the world model's I-tokens are computed from the tokenizer's *decoded* frames, each decoded from
the previous decoded one; in training they were real frames. The heads are sensitive to that shift: on held-out
Crafter episodes (session-5 checkpoint, real context, true tokens) negative-reward recall fell from 53% with
real frames to 25% with one-step reconstructions (MSE 0.0008 from the real ones) and termination recall from
48% to 26%, and to 10% with frames decoded open loop. Feeding the world model such frames during training
(`WorldModelConfig.decoded_frames_fraction`) teaches it the frames it will see.

Frame t of an episode is decoded from the true Δ-tokens of transition t-1 and the previous *decoded* frame, in
chains that restart from the real frame every `chain` steps (so the frames' "age" since a real frame is
spread over 0..chain-1, as in a dream of that many steps after a real burn-in); pixel-quantised, as the dream
feeds them back. Needs a frozen tokenizer: the world-model stage, which also owns the `TokenCache` used here.
"""

from __future__ import annotations

import torch
from einops import rearrange

from deltasim.data.sampler import Batch
from deltasim.data.store import EpisodeStore
from deltasim.training.token_cache import TokenCache, gather_segments


class DecodedFrameCache:
    """Open-loop decoded frames (L, 3, 64, 64) uint8 per episode id (kept on the CPU), under one frozen tokenizer."""

    def __init__(self, tokens: TokenCache, chain: int = 16, chunk: int = 128) -> None:
        if chain < 1:
            raise ValueError(f"DecodedFrameCache: chain must be >= 1, got {chain}")
        self.tokens, self.chain, self.chunk = tokens, chain, chunk
        self._frames: dict[int, torch.Tensor] = {}

    @property
    def store(self) -> EpisodeStore:
        return self.tokens.store

    def __len__(self) -> int:
        return len(self._frames)

    def clear(self) -> None:
        """Forget every cached episode (call if the tokenizer changes)."""
        self._frames.clear()

    @torch.no_grad()
    def episode_frames(self, episode_id: int) -> torch.Tensor:
        """(L, 3, 64, 64) uint8: the real frame at every multiple of `chain`, decoded frames in between."""
        length = self.store.info(episode_id).length
        cached = self._frames.get(episode_id)
        if cached is not None and cached.shape[0] == length:
            return cached
        tokenizer, device = self.tokens.tokenizer.eval(), self.tokens.device
        ids = self.tokens.episode_tokens(episode_id)  # (L-1, K)
        data = self.store.read(episode_id, 0, length)
        real = rearrange(torch.from_numpy(data["frames"]), "t h w c -> t c h w")  # (L, 3, 64, 64) uint8
        actions = torch.from_numpy(data["actions"]).long().to(device)
        out = real.clone()
        heads = torch.arange(0, length, self.chain)  # (C,) chain starts, real frames
        for lo in range(0, len(heads), self.chunk):
            starts = heads[lo:lo + self.chunk]
            prev = real[starts].to(device).float().div_(255.0)  # (C, 3, 64, 64)
            for j in range(1, self.chain):
                t = starts + j  # (C,) frames decoded at this step
                live = t < length
                if not live.any():
                    break
                t, prev = t[live], prev[live]
                nxt = tokenizer.decode_ids(prev, actions[t - 1], ids[t - 1], clamp=True)
                prev = nxt.float()  # decode_ids clamps and rounds to 1/255, as the dream's frames
                out[t] = (prev * 255.0).round().to(torch.uint8).cpu()
                starts = starts[live]
        self._frames[episode_id] = out
        return out

    def batch_frames(self, batch: Batch, rows: int | None = None) -> torch.Tensor:
        """(R, T, 3, 64, 64) uint8 decoded frames of the first `rows` (default all B) segments of a sampled
        batch; 0 on padding. Only those segments' episodes are decoded."""
        b, t = batch.actions.shape
        out = torch.zeros(b if rows is None else rows, t, *batch.frames.shape[2:], dtype=torch.uint8)
        return gather_segments(batch, self.episode_frames, out)
