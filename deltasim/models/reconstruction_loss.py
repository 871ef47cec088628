"""The tokenizer's reconstruction terms (facts sheet 2.4), with an optional focus region (beyond the paper).

The paper's loss is a uniform mean over pixels: L1 + L2 + a worst-pixel term. With `TokenizerConfig.focus_weight`
w != 1 the L1 and L2 terms weight the pixels of `focus_box` w times the others, the weight map scaled to mean 1
so the loss keeps its size. In Crafter the default box is the player and the tiles it can face: whether a tree
or water lies there decides an unlock, and it is 11% of the frame. With `TokenizerConfig.zombie_weight` w != 1
(Crafter) the tiles of the target frame where a zombie is drawn weigh w times more (`crafter_creatures.zombie_tiles`),
the whole batch's map again scaled to mean 1. With `TokenizerConfig.inventory_weight` w != 1 (Crafter) the inventory
strip below the local view (`INVENTORY_ROWS`: the items' icons and counts) weighs w times more, on top of the focus
box. Reported errors stay unweighted.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from deltasim.config import TokenizerConfig

INVENTORY_ROWS = (49, 63)
"""[first, last) pixel rows of Crafter's inventory strip: two rows of 7 px slots below the 7 rows of view tiles."""


def focus_map(config: TokenizerConfig, device: torch.device | str, size: int = 64) -> Tensor | None:
    """(1, 1, size, size) per-pixel weights of `config.focus_weight` inside `config.focus_box` times
    `config.inventory_weight` on the inventory rows, mean 1; None for the uniform loss (both 1)."""
    if config.focus_weight == 1.0 and config.inventory_weight == 1.0:
        return None
    top, bottom, left, right = config.focus_box
    weights = torch.ones(1, 1, size, size, device=device)
    weights[..., top:bottom, left:right] = config.focus_weight
    weights[..., INVENTORY_ROWS[0]:INVENTORY_ROWS[1], :] *= config.inventory_weight
    return weights / weights.mean()


@dataclass
class ReconstructionTerms:
    """Unweighted errors (for logging) and the L1 / L2 terms the loss uses (focus-weighted, before the config's
    l1_weight / l2_weight)."""

    l1_error: Tensor
    mse: Tensor
    worst_pixel: Tensor
    l1_loss: Tensor
    l2_loss: Tensor


def zombie_map(target: Tensor, weight: float) -> Tensor:
    """(M, 1, 64, 64) per-pixel weights: `weight` on the 7 px tiles of target (M, 3, 64, 64) where a zombie is drawn
    (Crafter's local view), 1 elsewhere (not normalised)."""
    from deltasim.envs.crafter_creatures import UNIT, zombie_tiles  # noqa: PLC0415  (Crafter's textures, on use)

    tiles = zombie_tiles(target.detach().float()).float()  # (M, 7, 9)
    pixels = 1 + (weight - 1) * tiles.repeat_interleave(UNIT, dim=1).repeat_interleave(UNIT, dim=2)  # (M, 49, 63)
    out = torch.ones(target.shape[0], 1, *target.shape[-2:], device=target.device)
    out[:, 0, : pixels.shape[1], : pixels.shape[2]] = pixels
    return out


def reconstruction_terms(target: Tensor, recon: Tensor, config: TokenizerConfig) -> ReconstructionTerms:
    """Terms for target, recon (M, 3, 64, 64) (recon may be low precision; computed in fp32)."""
    delta = target - recon.float()  # (M, 3, 64, 64)
    sq = delta.pow(2)
    l1_error, mse = delta.abs().mean(), sq.mean()
    worst = sq.flatten(1).max(dim=1).values.mean()
    weights = focus_map(config, delta.device, delta.shape[-1])
    if config.zombie_weight != 1.0:
        zombies = zombie_map(target, config.zombie_weight)
        weights = zombies * (1.0 if weights is None else weights)
        weights = weights / weights.mean()
    if weights is None:
        return ReconstructionTerms(l1_error, mse, worst, l1_error, mse)
    return ReconstructionTerms(l1_error, mse, worst, (delta.abs() * weights).mean(), (sq * weights).mean())
