"""A fovea for the I-token (beyond the paper): the full-resolution pixels around the player, embedded and added.

The paper's I-token is a CNN's 8x8 grid of a frame (in the `cpu` preset 4 channels per 8x8-pixel cell). What a
Crafter action does depends on the tiles next to the player (a table within one tile lets `make_wood_pickaxe`
succeed), and session 30's linear probes read "a table next to the player" from those tiles' raw pixels at ROC AUC
1.00 but from the I-token at 0.91. With `WorldModelConfig.fovea_dim` > 0 the pixels inside `fovea_box` (default the
player's 3x3 tiles) pass through Linear -> ReLU -> Linear and are added to the normalised I-token. The last layer
starts at zero, so a world model that gains a fovea on a warm start first predicts exactly as before; from zero,
at the world model's learning rate, 600 updates moved its last layer by 0.0008 on average (session 31), so
`fovea_lr_scale` can give its parameters a larger one.
"""

from __future__ import annotations

import torch
from einops import rearrange
from torch import nn


def check_box(box: tuple[int, int, int, int], frame_shape: tuple[int, int, int]) -> None:
    """ValueError unless box = (top, bottom, left, right) lies inside frames of `frame_shape` (C, H, W)."""
    top, bottom, left, right = box
    _, height, width = frame_shape
    if not (0 <= top < bottom <= height and 0 <= left < right <= width):
        raise ValueError(f"fovea_box {box}: needs 0 <= top < bottom <= {height} and 0 <= left < right <= {width}")


def box_pixels(frames: torch.Tensor, box: tuple[int, int, int, int]) -> torch.Tensor:
    """The pixels inside `box` of frames (..., C, H, W), flattened: (..., C * h * w)."""
    top, bottom, left, right = box
    return rearrange(frames[..., top:bottom, left:right], "... c h w -> ... (c h w)")


class Fovea(nn.Module):
    """Frames (N, C, H, W) -> (N, embed_dim): an MLP of the pixels inside `box` = (top, bottom, left, right)."""

    def __init__(self, box: tuple[int, int, int, int], hidden: int, embed_dim: int,
                 frame_shape: tuple[int, int, int] = (3, 64, 64), lr_scale: float = 1.0) -> None:
        super().__init__()
        check_box(box, frame_shape)
        if hidden < 1:
            raise ValueError(f"fovea_dim must be >= 1 for a fovea, got {hidden}")
        if not lr_scale > 0:
            raise ValueError(f"fovea_lr_scale must be > 0, got {lr_scale}")
        self.box = tuple(box)
        self.lr_scale = float(lr_scale)
        """Learning-rate multiplier of these parameters (`deltasim.training.optim.lr_scales`)."""
        top, bottom, left, right = box
        pixels = frame_shape[0] * (bottom - top) * (right - left)
        self.net = nn.Sequential(nn.Linear(pixels, hidden), nn.ReLU(), nn.Linear(hidden, embed_dim))
        self.zero_output()

    def zero_output(self) -> None:
        """Zero the last layer: the fovea adds nothing until it is trained."""
        nn.init.zeros_(self.net[-1].weight)
        nn.init.zeros_(self.net[-1].bias)

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        return self.net(box_pixels(frames, self.box))  # (N, C, H, W) -> (N, E)
