"""Is a zombie standing next to the player? Read from the pixels of a Crafter frame, real or dreamt.

Crafter's zombie strikes when it stands on one of the 4 tiles orthogonally next to the player (L1 distance 1) and
its hidden cooldown is spent: almost every negative reward an agent meets is such a strike (2 health points,
-0.2). Whether a dreamt frame still shows the zombie there says whether a missed strike is the dream losing the
zombie or the heads mistiming it. `adjacent_zombies` classifies each of the 4 tiles by the nearest template after
its best brightness factor (as `crafter_tiles.tile_materials`), the templates being every ground material and
every creature or plant drawn over the grounds it stands on, as Crafter's renderer draws them.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import torch
from einops import rearrange

from deltasim.envs.crafter_tiles import MATERIALS, UNIT, crafter_textures, nearest_template, view_tiles

ORTHOGONAL: tuple[tuple[int, int], ...] = ((2, 4), (3, 3), (3, 5), (4, 4))
"""(row, column) of the 4 tiles a zombie strikes from, around the player's (3, 4): up, left, right, down."""
CREATURES: dict[str, tuple[str, ...]] = {
    "zombie": ("grass", "sand", "path"), "cow": ("grass", "sand", "path"), "skeleton": ("path",),
    "sapling": ("grass",), "plant": ("grass",), "plant-young": ("grass",), "plant-ripe": ("grass",),
    "arrow-up": ("path",), "arrow-down": ("path",), "arrow-left": ("path",), "arrow-right": ("path",),
    **{f"player{face}": ("grass", "sand", "path") for face in ("", "-up", "-down", "-left", "-right", "-sleep")},
}
"""Crafter's creatures, plants, arrows and the player (texture names) and the grounds each is drawn over
(`crafter/objects.py`)."""
PLAYER_TILE = (3, 4)
"""(row, column) of the player's own tile in the local view: never a zombie."""


@lru_cache(maxsize=1)
def creature_templates() -> tuple[torch.Tensor, list[str]]:
    """(K, 3, 7, 7) float in [0, 1] templates and their names: each ground material, then each creature of
    `CREATURES` alpha-blended over each of its grounds as Crafter's `_draw_alpha` does (names "zombie@grass")."""
    textures = crafter_textures()
    images, names = [], []
    for material in MATERIALS:
        images.append(textures.get(material, (UNIT, UNIT))[..., :3].astype(np.float32))
        names.append(material)
    for creature, grounds in CREATURES.items():
        sprite = textures.get(creature, (UNIT, UNIT)).astype(np.float32)
        alpha = sprite[..., 3:] / 255 if sprite.shape[-1] == 4 else np.ones_like(sprite[..., :1])
        for ground in grounds:
            base = textures.get(ground, (UNIT, UNIT))[..., :3].astype(np.float32)
            images.append(np.floor(255 * (alpha * sprite[..., :3] / 255 + (1 - alpha) * base / 255)))
            names.append(f"{creature}@{ground}")
    # Crafter keeps textures (x, y, c); frames are (c, y, x).
    stack = np.stack([im.transpose(2, 1, 0) for im in images]) / 255.0
    return torch.as_tensor(stack, dtype=torch.float32), names


def zombie_tiles(frames: torch.Tensor) -> torch.Tensor:
    """frames (..., 3, 64, 64) float in [0, 1] -> (..., 7, 9) bool: a zombie is drawn on that tile of Crafter's
    9 x 7 local view (the player's own tile: False), by `crafter_tiles.nearest_template` among
    `creature_templates`."""
    templates, names = creature_templates()
    zombie = torch.tensor([name.startswith("zombie@") for name in names], device=frames.device)
    out = zombie[nearest_template(view_tiles(frames), templates)]  # (..., 7, 9)
    out[..., PLAYER_TILE[0], PLAYER_TILE[1]] = False
    return out


def adjacent_zombies(frames: np.ndarray | torch.Tensor) -> np.ndarray:
    """frames (..., 64, 64, 3) uint8 -> (..., 4) bool: a zombie is drawn on each tile of `ORTHOGONAL`
    (`zombie_tiles` of those tiles)."""
    x = rearrange(torch.as_tensor(np.asarray(frames)).float() / 255.0, "... h w c -> ... c h w")
    rows, cols = zip(*ORTHOGONAL, strict=True)
    return zombie_tiles(x)[..., list(rows), list(cols)].numpy()
