"""Open-loop reconstruction: the tokenizer's decoder trained on its own previous frames, as the dream uses it.

Teacher-forced training decodes x_{t+1} from the *real* x_t. In the dream the decoder's previous frame is its
own last output, and small errors compound: with true tokens the shipped session-4 tokenizer went from an
MSE of 0.0017 one step ahead to 0.024 after 15 chained steps (`benchmarks/rollout_fidelity.py`, the
"true tokens, open loop" row), most of the dream's error. Decoding each segment in order, each transition
from the previous *decoded* frame (pixel-quantised and detached, exactly what the dream feeds back), teaches
the decoder to correct a drifted previous frame with the help of its tokens. The encoder still sees the real
pair, so the tokens keep their meaning and the world model's targets do not change.
"""

from __future__ import annotations

import torch
from einops import rearrange
from torch import Tensor


def open_loop_reconstruct(tokenizer, frames: Tensor, actions: Tensor, mask: Tensor, fraction: float = 1.0):
    """(encoding, recon, target) over the real transitions of frames (B, T, 3, 64, 64), actions (B, T),
    mask (B, T); recon and target are (M, 3, 64, 64) in the order of `frames[:, :-1][valid]`.

    The first round(fraction * B) segments are decoded open loop: transition t from the decoded frame t when
    transition t - 1 was real, else from the real frame t (the segment's first frame, or the first after
    padding). The other segments are teacher-forced (always the real previous frame), which keeps the
    one-step reconstruction as sharp as plain training does."""
    from deltasim.models.tokenizer import quantize_pixels  # noqa: PLC0415  (tokenizer imports this module)

    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"open_loop_reconstruct: fraction must be in [0, 1], got {fraction}")
    b, t = frames.shape[:2]
    valid = mask[:, :-1] & mask[:, 1:]  # (B, T-1)
    enc = tokenizer.training_encode(frames[:, :-1][valid], actions[:, :-1][valid], frames[:, 1:][valid])
    q = enc.q.new_zeros(b, t - 1, *enc.q.shape[1:])  # (B, T-1, K, D)
    q[valid] = enc.q
    recon = frames.new_zeros(b, t - 1, *frames.shape[2:], dtype=torch.float32)  # (B, T-1, 3, 64, 64)
    chained = torch.arange(b, device=frames.device) < round(fraction * b)  # (B,) segments decoded open loop
    current = frames[:, 0]  # (B, 3, 64, 64): what the decoder sees as the previous frame
    for s in range(t - 1):
        rows = valid[:, s]
        following = frames[:, s + 1]
        if rows.any():
            out = tokenizer.decode(current[rows], actions[rows, s], q[rows, s])  # (R, 3, 64, 64)
            recon[rows, s] = out.float()
            decoded = following.clone()
            decoded[rows] = quantize_pixels(out.detach().float()).to(following.dtype)
            following = torch.where(rearrange(chained, "b -> b 1 1 1"), decoded, following)
        current = following
    return enc, recon[valid], frames[:, 1:][valid]
