"""An auxiliary target for the action-position state (beyond the paper): the player's inventory counts.

What a Crafter action earns depends on the inventory as much as on the tiles around the player: a table needs 2
wood, a wood tool 1 wood and a table nearby, and a zombie's blow kills a player with 2 health. The counts are drawn
as small digits below the view (`deltasim.envs.crafter_inventory`), and the I-token, an 8x8 grid of 4 channels in
the `cpu` preset, need not keep them. With `WorldModelConfig.inventory_target_weight` > 0 a head (Linear -> ReLU ->
Linear) names, from the action-position state, the count 0..9 of each of the 16 inventory items in the block's frame
(read exactly from the frame), and inventory_target_weight * its cross-entropy (real frames only; within each item,
count c weighted by (how often the batch shows c + 1) ** -0.5, so a 5 wood weighs more than the 0 iron beside it)
joins the world model's loss. The head is used only in training; it changes no prediction directly.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn

from deltasim.envs.crafter_inventory import ITEMS, MAX_COUNT, inventory_counts, slot_references
from deltasim.models.tile_target import rare_class_weights

CLASSES = MAX_COUNT + 1
"""Counts 0..9 per item."""


class InventoryTarget(nn.Module):
    """Action-position states (B, T, E) -> logits of every inventory item's count (B, T, 16, 10)."""

    def __init__(self, embed_dim: int) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(embed_dim, embed_dim), nn.ReLU(),
                                 nn.Linear(embed_dim, len(ITEMS) * CLASSES))
        self.register_buffer("references", slot_references(), persistent=False)  # the reader's drawings, not saved

    def targets(self, frames: torch.Tensor) -> torch.Tensor:
        """frames (B, T, 3, 64, 64) float in [0, 1] -> the counts they show (B, T, 16) int64."""
        return inventory_counts(frames, self.references)

    def forward(self, h_action: torch.Tensor) -> torch.Tensor:
        return rearrange(self.net(h_action), "... (i c) -> ... i c", i=len(ITEMS))

    def loss(self, h_action: torch.Tensor, frames: torch.Tensor, valid: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor]:
        """(cross-entropy, accuracy) over real frames. The CE weighs each (item, count) by (its count in the batch
        + 1) ** -0.5; the accuracy (detached) is the share of the counts of held items (count > 0) named right.
        h_action (B, T, E), frames (B, T, 3, 64, 64), valid (B, T) float -> two scalars."""
        target = self.targets(frames)  # (B, T, 16)
        item_valid = valid.unsqueeze(-1).expand_as(target)  # (B, T, 16)
        cell = target + CLASSES * torch.arange(len(ITEMS), device=target.device)  # (B, T, 16): item-count index
        weight = rare_class_weights(cell, item_valid, len(ITEMS) * CLASSES)  # (B, T, 16)
        logits = self(h_action).float()  # (B, T, 16, 10)
        ce = F.cross_entropy(rearrange(logits, "b t i c -> b c t i"), target, reduction="none")  # (B, T, 16)
        with torch.no_grad():
            held = (target > 0).float() * item_valid
            accuracy = ((logits.argmax(-1) == target).float() * held).sum() / held.sum().clamp(min=1.0)
        return (ce * weight).sum() / weight.sum().clamp(min=1e-8), accuracy
