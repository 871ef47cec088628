"""An auxiliary target for the action-position state (beyond the paper): the pixels of the tiles next to the player.

A Crafter action's outcome depends on the tiles around the player (a table within one tile lets
`make_wood_pickaxe` succeed), and the unlock, reward and termination heads read the transformer's state at the
action position. Session 30's linear probes read "a table next to the player" from that state at ROC AUC 0.91
(from the tiles' raw pixels: 1.00), and session 31's fovea, which hands the model those pixels, left it there:
nothing in the paper's losses asks the state to keep them. With `WorldModelConfig.tile_target_weight` > 0 a head
(Linear -> ReLU -> Linear) reconstructs the pixels inside `fovea_box` of the block's frame from the action-position
state, and tile_target_weight * its mean squared error (on [0, 1] pixels, real frames only) joins the world model's
loss. The head is used only in training; it changes no prediction directly.
"""

from __future__ import annotations

import torch
from einops import rearrange
from torch import nn


class TileTarget(nn.Module):
    """Action-position states (B, T, E) -> reconstructed pixels of `box` = (top, bottom, left, right) (B, T, P)."""

    def __init__(self, box: tuple[int, int, int, int], embed_dim: int,
                 frame_shape: tuple[int, int, int] = (3, 64, 64)) -> None:
        super().__init__()
        top, bottom, left, right = box
        channels, height, width = frame_shape
        if not (0 <= top < bottom <= height and 0 <= left < right <= width):
            raise ValueError(f"fovea_box {box}: needs 0 <= top < bottom <= {height} and 0 <= left < right <= {width}")
        self.box = tuple(box)
        pixels = channels * (bottom - top) * (right - left)
        self.net = nn.Sequential(nn.Linear(embed_dim, embed_dim), nn.ReLU(), nn.Linear(embed_dim, pixels))

    def targets(self, frames: torch.Tensor) -> torch.Tensor:
        """The pixels to reconstruct: frames (B, T, C, H, W) -> (B, T, P)."""
        top, bottom, left, right = self.box
        return rearrange(frames[..., top:bottom, left:right], "b t c h w -> b t (c h w)")

    def forward(self, h_action: torch.Tensor) -> torch.Tensor:
        return self.net(h_action)

    def loss(self, h_action: torch.Tensor, frames: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """Mean squared error over pixels and real frames: h_action (B, T, E), frames (B, T, C, H, W), valid (B, T)
        float -> scalar."""
        error = (self(h_action).float() - self.targets(frames).float()).pow(2).mean(-1)  # (B, T)
        return (error * valid).sum() / valid.sum().clamp(min=1.0)
