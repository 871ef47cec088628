"""The player's inventory in a Crafter frame, read from the pixels.

Crafter draws its 16 inventory items below the 9x7-tile local view, in two rows of nine 7-px slots starting at
pixel row 49: item i (`ITEMS` order, Crafter's own) always in slot i, its icon and its count 1..9, an empty slot
where the count is 0. Night and sleep darken only the local view, so the inventory is drawn the same at every hour.
Slots are the local view's tiles' size (`crafter_tiles.UNIT`). `inventory_counts` gives each slot the count whose drawing (`slot_references`, made with Crafter's own renderer)
is nearest in squared error: exact on real frames (tested against the env's `info["inventory"]`). Labels for the
world model's inventory target (`WorldModelConfig.inventory_target_weight`).
"""

from __future__ import annotations

import numpy as np
import torch
from einops import rearrange

from deltasim.envs.crafter_tiles import UNIT, crafter_textures

ITEMS: tuple[str, ...] = ("health", "food", "drink", "energy", "sapling", "wood", "stone", "coal", "iron", "diamond",
                          "wood_pickaxe", "stone_pickaxe", "iron_pickaxe", "wood_sword", "stone_sword", "iron_sword")
"""Crafter's inventory items in drawing order (`crafter/data.yaml`); slot i shows item i."""
MAX_COUNT = 9
"""Every item's largest count; a slot reads 0..MAX_COUNT."""
TOP = 7 * UNIT
"""First pixel row of the inventory: below the 7 rows of local-view tiles."""
SLOTS_PER_ROW = 9


def slot_references() -> torch.Tensor:
    """(16, 10, 3 * 7 * 7) float in [0, 1]: slot i as Crafter draws item i with count n = 0..9 (0: empty)."""
    from crafter import engine

    view = engine.ItemView(crafter_textures(), [SLOTS_PER_ROW, 2])
    refs = np.zeros((len(ITEMS), MAX_COUNT + 1, 3, UNIT, UNIT), np.float32)
    for i, item in enumerate(ITEMS):
        row, col = divmod(i, SLOTS_PER_ROW)
        for n in range(1, MAX_COUNT + 1):
            canvas = view({name: n if name == item else 0 for name in ITEMS}, [UNIT, UNIT])  # (x, y, 3)
            crop = canvas[col * UNIT:(col + 1) * UNIT, row * UNIT:(row + 1) * UNIT]
            refs[i, n] = crop.transpose(2, 1, 0) / 255.0  # (3, y, x), as frames are
    return torch.as_tensor(refs.reshape(len(ITEMS), MAX_COUNT + 1, -1))


def slot_pixels(frames: torch.Tensor) -> torch.Tensor:
    """frames (..., 3, 64, 64) -> (..., 16, 147): each inventory slot's pixels, flattened (c, y, x)."""
    rows = rearrange(frames[..., TOP:TOP + 2 * UNIT, :SLOTS_PER_ROW * UNIT],
                     "... c (r u) (k v) -> ... (r k) (c u v)", u=UNIT, v=UNIT)  # (..., 18, 147)
    return rows[..., : len(ITEMS), :]


def inventory_counts(frames: torch.Tensor, references: torch.Tensor) -> torch.Tensor:
    """frames (..., 3, 64, 64) float in [0, 1], references (16, 10, 147) from `slot_references` -> (..., 16) int64
    counts: per slot, the count whose drawing is nearest in squared error."""
    slots = slot_pixels(frames.float())  # (..., 16, 147)
    refs = references.to(slots)
    error = (slots ** 2).sum(-1, keepdim=True) - 2 * torch.einsum("...sp,snp->...sn", slots, refs) \
        + (refs ** 2).sum(-1)  # (..., 16, 10)
    return error.argmin(-1)
