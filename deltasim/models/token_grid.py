"""Where a frame's K tokens lie: the g x g grid of patches of the encoder's latent map (facts sheet 2.2).

K = 4 tokens are the 2x2 patches of the 8x8 latent map of a 64x64 frame; a token is its patch's pixels, pixel-major
then channel. Shared by the Delta tokenizer and the IRIS-style ablation.
"""

from __future__ import annotations

import math

from einops import rearrange
from torch import Tensor

from deltasim.config import ConvNetConfig

FRAME_SIZE = 64
"""Observations are (3, 64, 64) frames with values in [0, 1]."""


def latent_size(config: ConvNetConfig) -> int:
    """Side of the encoder's latent map for a 64x64 frame (8 with the default three downsamples)."""
    return FRAME_SIZE // 2 ** sum(config.downsample)


def token_grid(tokens_per_frame: int, latent_hw: int) -> int:
    """Side g of the g x g token grid; K must be a perfect square whose root divides the latent side."""
    grid = math.isqrt(tokens_per_frame)
    if tokens_per_frame < 1 or grid * grid != tokens_per_frame or latent_hw % grid:
        raise ValueError(
            f"tokens_per_frame={tokens_per_frame} must be a perfect square g*g with g dividing the "
            f"{latent_hw}x{latent_hw} latent map (e.g. 1, 4, 16, 64 for 8x8)"
        )
    return grid


def patchify(latent: Tensor, grid: int) -> Tensor:
    """(N, C, H, W) -> (N, g*g, ph*pw*C) tokens, row-major over the grid, pixel-major then channel."""
    return rearrange(latent, "n c (gh ph) (gw pw) -> n (gh gw) (ph pw c)", gh=grid, gw=grid)


def unpatchify(tokens: Tensor, grid: int, channels: int) -> Tensor:
    """Inverse of `patchify`: (N, g*g, ph*pw*C) -> (N, C, H, W)."""
    patch = math.isqrt(tokens.shape[-1] // channels)
    return rearrange(
        tokens, "n (gh gw) (ph pw c) -> n c (gh ph) (gw pw)", gh=grid, gw=grid, ph=patch, pw=patch, c=channels
    )
