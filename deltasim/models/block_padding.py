"""Canonical padding of block inputs: what a padded (not real) position feeds the world model.

Segments cut from episodes shorter than the sampled length carry padding after the last real frame. Whatever
the padded slots hold, the world model sees the same input there: zero frames, action 0, and token 0 for
every transition that does not join two real frames. Training (`world_model_loss`), priming
(`world_model_decoding.prime`) and the dream's starts (`imagination`) all pass their inputs through here, so
padding content can never leak into a prediction.
"""

from __future__ import annotations

import torch
from einops import rearrange


def canonical_padding(
    frames: torch.Tensor | None, actions: torch.Tensor, tokens: torch.Tensor, mask: torch.Tensor
) -> tuple[torch.Tensor | None, torch.Tensor, torch.Tensor]:
    """Zero padded frames, action 0 on padding, token 0 on transitions that are not both real.

    frames (B, T, 3, 64, 64) | None, actions (B, n), tokens (B, n, K), mask (B, T) bool with T >= n + 1."""
    valid = mask[:, :-1] & mask[:, 1:]  # (B, T-1): both ends of the transition are real
    tokens = tokens.masked_fill(~valid[:, : tokens.shape[1], None], 0)
    actions = actions.masked_fill(~mask[:, : actions.shape[1]], 0)
    if frames is not None:
        frames = frames * rearrange(mask, "b t -> b t 1 1 1").to(frames.dtype)
    return frames, actions, tokens
