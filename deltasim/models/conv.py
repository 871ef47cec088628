"""Residual CNN blocks shared by the tokenizer, the I-token CNN and the actor-critic (facts sheet 2.1).

GroupNorm + SiLU residual blocks, 2x2-stride-2 downsampling and nearest-neighbour upsampling. The layer
stacks are `NormSiLUSequential`s: plain `nn.Sequential`s whose GroupNorm + SiLU pairs can run as one fused
kernel during the dream's CPU inference (`deltasim.models.fused_norm`).
With the default multipliers [1,1,2,2,4] and downsampling after stages [1,0,1,1,0], a 64x64 frame
becomes an 8x8 latent map.
"""

from __future__ import annotations

import torch
from torch import nn

from deltasim.config import ConvNetConfig
from deltasim.models.cnn_inference import in_row_chunks
from deltasim.models.fused_norm import NormSiLUSequential


class ResidualBlock(nn.Module):
    """GN -> SiLU -> conv3x3 -> GN -> SiLU -> conv3x3, plus an identity (or 1x1) skip."""

    def __init__(self, in_channels: int, out_channels: int, groups: int) -> None:
        super().__init__()
        self.residual = NormSiLUSequential(
            nn.GroupNorm(groups, in_channels),
            nn.SiLU(),
            nn.Conv2d(in_channels, out_channels, 3, padding=1),
            nn.GroupNorm(groups, out_channels),
            nn.SiLU(),
            nn.Conv2d(out_channels, out_channels, 3, padding=1),
        )
        self.skip = nn.Identity() if in_channels == out_channels else nn.Conv2d(in_channels, out_channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (N, C_in, H, W) -> (N, C_out, H, W)
        return self.skip(x) + self.residual(x)


class Downsample(nn.Module):
    """2x2 convolution with stride 2: halves H and W, keeps channels."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(channels, channels, 2, stride=2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)


class Upsample(nn.Module):
    """Nearest-neighbour x2, then conv3x3."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(channels, channels, 3, padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(nn.functional.interpolate(x, scale_factor=2.0, mode="nearest"))


CPU_CHUNK_BYTES = 4 * 2**20
"""Training on CPU, `FrameEncoder.forward` runs a batch in row chunks whose first feature map holds about this
many bytes (32 frames of a width-8 CNN, 16 of width 16): the activations of a chunk stay in cache. The `cpu`
preset's I-token CNN (168 frames, width 8) then runs forward + backward ~1.3x faster and its world-model update
~1.2x (`benchmarks/cnn_chunk_ab.py`). 0 turns chunking off. Rows are independent (GroupNorm is per
sample), so the result is the same up to float rounding."""


def cpu_row_chunk(x: torch.Tensor, channels: int) -> int:
    """Rows per chunk for a grad-enabled CPU forward of `x` through a CNN `channels` wide; 0: one call."""
    if not CPU_CHUNK_BYTES or x.device.type != "cpu" or not torch.is_grad_enabled():
        return 0
    per_row = channels * x.shape[-2] * x.shape[-1] * x.element_size()
    return max(1, CPU_CHUNK_BYTES // per_row)


class FrameEncoder(nn.Module):
    """(N, in_channels, 64, 64) -> (N, latent_dim, 8, 8) with the default config.

    With gradients on CPU the batch runs in row chunks (`CPU_CHUNK_BYTES`); inference callers chunk
    themselves (`cnn_inference.in_row_chunks`).
    """

    def __init__(self, in_channels: int, latent_dim: int, config: ConvNetConfig) -> None:
        super().__init__()
        c, g = config.channels, config.norm_groups
        layers: list[nn.Module] = [nn.Conv2d(in_channels, c, 3, padding=1)]
        width = c
        self.stage_ends: list[int] = []
        """Index in `net` of each stage's last residual block (where `pyramid` reads a feature map)."""
        self.stage_widths: list[int] = []
        """Channels of each stage's feature map."""
        for mult, down in zip(config.multipliers, config.downsample, strict=True):
            for _ in range(config.num_res_blocks):
                layers.append(ResidualBlock(width, c * mult, g))
                width = c * mult
            self.stage_ends.append(len(layers) - 1)
            self.stage_widths.append(width)
            if down:
                layers.append(Downsample(width))
        layers += [nn.GroupNorm(g, width), nn.SiLU(), nn.Conv2d(width, latent_dim, 3, padding=1)]
        self.net = NormSiLUSequential(*layers)
        self.channels = c

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return in_row_chunks(self.net, cpu_row_chunk(x, self.channels), x)

    def pyramid(self, x: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """(latent map, [feature map at the end of each stage]): stage i's map is at 64 / 2**(downsamples
        before i) resolution with `stage_widths[i]` channels; the latent equals `forward(x)`."""
        layers = list(self.net)
        ends = set(self.stage_ends)
        features = []
        tail = len(layers) - 3  # the final GroupNorm + SiLU + conv run as one fused-capable Sequential
        for i, layer in enumerate(layers[:tail]):
            x = layer(x)
            if i in ends:
                features.append(x)
        return NormSiLUSequential(*layers[tail:])(x), features


class FrameDecoder(nn.Module):
    """The encoder's mirror: (N, latent_dim, 8, 8) -> (N, out_channels, 64, 64), unbounded output."""

    def __init__(self, latent_dim: int, out_channels: int, config: ConvNetConfig) -> None:
        super().__init__()
        c, g = config.channels, config.norm_groups
        width = c * config.multipliers[-1]
        layers: list[nn.Module] = [nn.Conv2d(latent_dim, width, 3, padding=1)]
        if config.downsample[-1]:
            layers.append(Upsample(width))
        # Stage i (in reverse) maps to encoder stage i-1's width, then undoes stage i-1's downsample.
        for i in reversed(range(len(config.multipliers))):
            out_width = c * config.multipliers[max(i - 1, 0)]
            for _ in range(config.num_res_blocks):
                layers.append(ResidualBlock(width, out_width, g))
                width = out_width
            if i > 0 and config.downsample[i - 1]:
                layers.append(Upsample(width))
        layers += [nn.GroupNorm(g, width), nn.SiLU(), nn.Conv2d(width, out_channels, 3, padding=1)]
        self.net = NormSiLUSequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)
