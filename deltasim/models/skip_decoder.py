"""A U-Net decoder for the Delta-tokenizer: the previous frame reaches every resolution (beyond the paper).

The paper's decoder sees the previous frame only as an 8x8 embedding (8 x 8 x 8 = 512 numbers for the
`paper` sizes) and must regenerate all 64 x 64 x 3 pixels from it, so "nothing changed" is as hard to
output as a full autoencoding: on a CPU budget it never gets there and its tokens carry no information
(`benchmarks/world_model_fidelity.py`). Here the previous-frame CNN hands the decoder its feature map at
the end of every stage (64, 32, 16 and 8 pixels for the default downsampling), concatenated in front of
the mirrored decoder stage, so the unchanged parts of a frame are cheap and the Delta-tokens are left to
carry what the previous frame and action cannot tell: the stochastic delta, which is the paper's idea.
"""

from __future__ import annotations

import torch
from torch import nn

from deltasim.config import ConvNetConfig
from deltasim.models.conv import ResidualBlock, Upsample
from deltasim.models.fused_norm import NormSiLUSequential


class SkipFrameDecoder(nn.Module):
    """(N, latent_dim, 8, 8) + per-stage skip maps -> (N, out_channels, 64, 64), unbounded output.

    `skip_widths[i]` are the channels of the previous-frame CNN's stage-i map, which is concatenated to the
    decoder's input of the mirrored stage i (same resolution).
    """

    def __init__(self, latent_dim: int, out_channels: int, config: ConvNetConfig, skip_widths: list[int]) -> None:
        super().__init__()
        if len(skip_widths) != len(config.multipliers):
            raise ValueError(f"SkipFrameDecoder: {len(skip_widths)} skip widths for {len(config.multipliers)} stages")
        c, g = config.channels, config.norm_groups
        width = c * config.multipliers[-1]
        head: list[nn.Module] = [nn.Conv2d(latent_dim, width, 3, padding=1)]
        if config.downsample[-1]:
            head.append(Upsample(width))
        self.head = nn.Sequential(*head)
        stages = []
        for i in reversed(range(len(config.multipliers))):
            out_width = c * config.multipliers[max(i - 1, 0)]
            blocks: list[nn.Module] = []
            for j in range(config.num_res_blocks):
                blocks.append(ResidualBlock(width + (skip_widths[i] if j == 0 else 0), out_width, g))
                width = out_width
            if i > 0 and config.downsample[i - 1]:
                blocks.append(Upsample(width))
            stages.append(nn.Sequential(*blocks))
        self.stages = nn.ModuleList(stages)  # stages[0] is encoder stage n-1 mirrored, stages[-1] stage 0
        self.tail = NormSiLUSequential(nn.GroupNorm(g, width), nn.SiLU(), nn.Conv2d(width, out_channels, 3, padding=1))

    @property
    def feature_width(self) -> int:
        """Channels of the full-resolution features that `tail` maps to pixels."""
        return self.tail[0].num_channels

    def features(self, x: torch.Tensor, skips: list[torch.Tensor]) -> torch.Tensor:
        """x (N, latent_dim, 8, 8), skips[i] (N, skip_widths[i], H_i, W_i) -> (N, feature_width, 64, 64)."""
        h = self.head(x)
        for stage, skip in zip(self.stages, reversed(skips), strict=True):
            h = stage(torch.cat([h, skip.to(h.dtype)], dim=1))
        return h

    def forward(self, x: torch.Tensor, skips: list[torch.Tensor]) -> torch.Tensor:
        """x (N, latent_dim, 8, 8), skips[i] (N, skip_widths[i], H_i, W_i) -> (N, out_channels, 64, 64)."""
        return self.tail(self.features(x, skips))
