"""Which ground material lies on each tile next to the player in a Crafter frame, read from the pixels.

Crafter draws its local view as 9x7 tiles of 7 px from pixel (0, 0), the player on tile (row 3, column 4), each
ground tile a fixed texture that night only darkens. `tile_materials` gives each of the player's 8 neighbouring
tiles the texture nearest in squared error after its best brightness factor (session 26's classifier, in torch):
labels for the world model's tile target (`WorldModelConfig.tile_target = "materials"`). Creatures and plants drawn
over a tile make it read as the nearest material.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from einops import rearrange

MATERIALS: tuple[str, ...] = ("water", "grass", "stone", "path", "sand", "tree", "lava", "coal", "iron", "diamond",
                              "table", "furnace")
"""Crafter's ground materials (`crafter/data.yaml`), one texture each; the class order of `tile_materials`."""
UNIT = 7
"""Pixels per tile."""
NEIGHBOURS: tuple[tuple[int, int], ...] = ((2, 3), (2, 4), (2, 5), (3, 3), (3, 5), (4, 3), (4, 4), (4, 5))
"""(row, column) of the 8 tiles around the player's (3, 4)."""


def crafter_textures():
    """Crafter's own texture set (`crafter.engine.Textures` of its assets), what its renderer draws with."""
    import crafter
    from crafter import engine

    return engine.Textures(Path(crafter.__file__).parent / "assets")


def material_textures() -> torch.Tensor:
    """(M, 3, 7, 7) float in [0, 1]: each material's texture as Crafter draws it at 7 px."""
    textures = crafter_textures()
    # Crafter keeps textures (x, y, c); frames are (c, y, x).
    stack = np.stack([textures.get(m, (UNIT, UNIT))[..., :3].transpose(2, 1, 0) for m in MATERIALS]) / 255.0
    return torch.as_tensor(stack, dtype=torch.float32)


def view_tiles(frames: torch.Tensor) -> torch.Tensor:
    """frames (..., 3, 64, 64) -> (..., 7, 9, 147): the local view's 9 x 7 tiles, each flattened (c, y, x)."""
    return rearrange(frames[..., : 7 * UNIT, : 9 * UNIT], "... c (r u) (k v) -> ... r k (c u v)", u=UNIT, v=UNIT)


def nearest_template(tiles: torch.Tensor, templates: torch.Tensor) -> torch.Tensor:
    """tiles (..., 147), templates (K, 3, 7, 7) -> (...) int64: the template that, scaled by its best brightness
    factor (clipped to [0.3, 1.5]), is nearest in squared error (night only darkens a texture)."""
    flat = templates.reshape(len(templates), -1).to(tiles)  # (K, 147)
    dots = tiles @ flat.T  # (..., K)
    norms = (flat ** 2).sum(-1)  # (K,)
    scale = (dots / norms).clamp(0.3, 1.5)
    error = (tiles ** 2).sum(-1, keepdim=True) - 2 * scale * dots + scale ** 2 * norms
    return error.argmin(-1)


def tile_materials(frames: torch.Tensor, textures: torch.Tensor) -> torch.Tensor:
    """frames (..., 3, 64, 64) float in [0, 1], textures (M, 3, 7, 7) -> (..., 8) int64 index into MATERIALS of the
    player's 8 neighbouring tiles (`NEIGHBOURS` order), by `nearest_template`."""
    rows, cols = zip(*NEIGHBOURS, strict=True)
    return nearest_template(view_tiles(frames)[..., list(rows), list(cols), :], textures)  # (..., 8)
