"""An auxiliary target for the action-position state (beyond the paper): the pixels of the tiles next to the player.

A Crafter action's outcome depends on the tiles around the player (a table within one tile lets
`make_wood_pickaxe` succeed), and the unlock, reward and termination heads read the transformer's state at the
action position. Session 30's linear probes read "a table next to the player" from that state at ROC AUC 0.91
(from the tiles' raw pixels: 1.00), and session 31's fovea, which hands the model those pixels, left it there:
nothing in the paper's losses asks the state to keep them. With `WorldModelConfig.tile_target_weight` > 0 a head
(Linear -> ReLU -> Linear) reconstructs the pixels inside `fovea_box` of the block's frame from the action-position
state, and tile_target_weight * its mean squared error (on [0, 1] pixels, real frames only) joins the world model's
loss. With `tile_target = "materials"` the head instead names the ground material of each of the 8 tiles around the
player (labels read from the frame by `deltasim.envs.crafter_tiles`; cross-entropy with each material's weight
(count + 1) ** -0.5 within the batch, so a rare table weighs more than the grass around it). The head is used only
in training; it changes no prediction directly.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn

from deltasim.envs.crafter_tiles import MATERIALS, NEIGHBOURS, material_textures, tile_materials
from deltasim.models.fovea import box_pixels, check_box


def rare_class_weights(labels: torch.Tensor, valid: torch.Tensor, num_classes: int) -> torch.Tensor:
    """Per-label loss weights (count of its class among the valid labels + 1) ** -0.5, 0 where not valid:
    labels (...) int64 in [0, num_classes), valid (...) float -> (...) float."""
    counts = torch.bincount(labels[valid > 0], minlength=num_classes).float()  # (num_classes,)
    return (counts + 1.0).rsqrt()[labels] * valid


class TileTarget(nn.Module):
    """Action-position states (B, T, E) -> the pixels of `box` = (top, bottom, left, right) (B, T, P), or with
    `kind="materials"` logits of the 8 neighbouring tiles' materials (B, T, 8, M)."""

    def __init__(self, box: tuple[int, int, int, int], embed_dim: int,
                 frame_shape: tuple[int, int, int] = (3, 64, 64), kind: str = "pixels") -> None:
        super().__init__()
        check_box(box, frame_shape)
        if kind not in ("pixels", "materials"):
            raise ValueError(f"tile_target must be 'pixels' or 'materials', got {kind!r}")
        self.box, self.kind = tuple(box), kind
        top, bottom, left, right = box
        out = frame_shape[0] * (bottom - top) * (right - left) if kind == "pixels" else len(NEIGHBOURS) * len(MATERIALS)
        self.net = nn.Sequential(nn.Linear(embed_dim, embed_dim), nn.ReLU(), nn.Linear(embed_dim, out))
        if kind == "materials":  # the classifier's textures: not a parameter, not saved
            self.register_buffer("textures", material_textures(), persistent=False)

    def targets(self, frames: torch.Tensor) -> torch.Tensor:
        """What to predict: frames (B, T, C, H, W) -> pixels (B, T, P) float or materials (B, T, 8) int64."""
        if self.kind == "materials":
            return tile_materials(frames.float(), self.textures)
        return box_pixels(frames, self.box)

    def forward(self, h_action: torch.Tensor) -> torch.Tensor:
        out = self.net(h_action)
        if self.kind == "materials":
            return rearrange(out, "... (n m) -> ... n m", n=len(NEIGHBOURS))
        return out

    def loss(self, h_action: torch.Tensor, frames: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """Over real frames: the mean squared error over pixels, or the material cross-entropy weighted by each
        material's (count + 1) ** -0.5 among the batch's real tiles (weights averaging 1 over them).
        h_action (B, T, E), frames (B, T, C, H, W), valid (B, T) float -> scalar."""
        target = self.targets(frames)
        if self.kind == "pixels":
            error = (self(h_action).float() - target.float()).pow(2).mean(-1)  # (B, T)
            return (error * valid).sum() / valid.sum().clamp(min=1.0)
        logits = self(h_action).float()  # (B, T, 8, M)
        tile_valid = valid.unsqueeze(-1).expand_as(target)  # (B, T, 8)
        weight = rare_class_weights(target, tile_valid, len(MATERIALS))  # (B, T, 8)
        ce = F.cross_entropy(rearrange(logits, "b t n m -> b m t n"), target, reduction="none")  # (B, T, 8)
        return (ce * weight).sum() / weight.sum().clamp(min=1e-8)
