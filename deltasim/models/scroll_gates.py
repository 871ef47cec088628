"""Beyond the paper: scroll gates let the Delta-tokenizer's decoder copy the previous frame moved one tile.

When the Crafter player walks, the whole local view moves one tile the other way; the paper's decoder has to
redraw it, and a small one redraws it blurred (session 26: no tree survives one decoding step after a scroll).
`ScrollGates` mixes the decoder's output D with the previous frame moved `px` pixels each way:

    x_hat = D + sum_d g_d * (shift_d(x_t) - D),        d in (right, left, down, up)

Each gate g_d (N, 64, 64) is the sum of a per-pixel term read from the decoder's last features, a per-action
term and a per-frame term read from the tokens and the action, times a fixed mask of the pixels where a scroll
can be right: the scrolling region (Crafter's local view, not the inventory below it) less the strip the scroll uncovers
and the player's tile, which stays in the middle, and the tile its old sprite lands on. Every term starts at
zero, so at init the decoder computes exactly what it did without the gates. With `still=True` a fifth gate
mixes in the previous frame unmoved, on every pixel (most of a frame does not change from one step to the next;
the decoder redraws it, and a tree it drew a little wrong drifts away over a few steps). With `target=True` the
per-action term of direction d is scaled by (1 + f(tile_d)), f read from the previous frame's tile next to the
player on the side it walks to: Crafter moves the player (and scrolls the view) only if that tile is free grass,
sand or path, and a move into a tree, water or a cow leaves the view where it was (session 27: without the
factor the gates opened as far after such a move as after a real scroll; the tokens term did not learn to tell).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import Tensor, nn

from deltasim.models.token_grid import FRAME_SIZE

TOKEN_HIDDEN = 64
"""Hidden units of the per-frame term's MLP (tokens and action -> 4 gates)."""
TARGET_HIDDEN = 32
"""Hidden units of the optional target term's MLP (one tile -> how free it is)."""


def scrolled_copies(frames: Tensor, px: int) -> Tensor:
    """(N, C, H, W) -> (N, 4C, H, W): the frames moved `px` pixels right, left, down and up, the uncovered
    border zero (what the view shows when the player moves one tile left, right, up and down)."""
    h, w = frames.shape[-2:]
    padded = F.pad(frames, (px, px, px, px))  # (N, C, H + 2px, W + 2px)
    right = padded[..., px : px + h, :w]  # content moved right by px
    left = padded[..., px : px + h, 2 * px :]
    down = padded[..., :h, px : px + w]
    up = padded[..., 2 * px :, px : px + w]
    return torch.cat([right, left, down, up], dim=1)


def scroll_masks(px: int, region: tuple[int, int, int, int], still: tuple[int, int, int, int]) -> Tensor:
    """(4, 64, 64) bool: per direction (right, left, down, up), the pixels where the previous frame moved `px`
    that way can show the next frame: inside `region` (top, bottom, left, right), less the strip of `region`
    the move uncovers, less the `still` box (the player's tile) and that box moved `px` (its old sprite)."""
    top, bottom, left, right = region
    s_top, s_bottom, s_left, s_right = still
    masks = torch.zeros(4, FRAME_SIZE, FRAME_SIZE, dtype=torch.bool)
    masks[:, top:bottom, left:right] = True
    masks[0, top:bottom, left : left + px] = False  # content moved right: the left strip is new
    masks[1, top:bottom, right - px : right] = False
    masks[2, top : top + px, left:right] = False
    masks[3, bottom - px : bottom, left:right] = False
    offsets = ((0, px), (0, -px), (px, 0), (-px, 0))  # (rows, columns) each direction moves content
    for d, (dy, dx) in enumerate(offsets):
        masks[d, s_top:s_bottom, s_left:s_right] = False
        masks[d, max(s_top + dy, 0) : s_bottom + dy, max(s_left + dx, 0) : s_right + dx] = False
    return masks


class ScrollGates(nn.Module):
    """The gates and the mix; see the module docstring. Every term is zero-initialised; `still`, `target` and
    `gains` are `TokenizerConfig.scroll_still_gate`, `scroll_target_gate` and `scroll_gains`."""

    def __init__(
        self,
        feature_width: int,
        num_actions: int,
        token_features: int,
        px: int,
        region: tuple[int, int, int, int],
        still_box: tuple[int, int, int, int],
        still: bool,
        target: bool,
        gains: tuple[float, float, float, float],
    ) -> None:
        super().__init__()
        self.px, self.num_actions, self.still = px, num_actions, still
        self.pixel_gain, self.action_gain, self.token_gain, self.target_gain = gains  # `TokenizerConfig.scroll_gains`
        n = 5 if still else 4  # right, left, down, up [, unmoved]
        self.pixel = nn.Conv2d(feature_width, n, 3, padding=1)  # one gate per direction, per pixel
        self.action = nn.Embedding(num_actions, n)  # a move scrolls one way
        self.tokens = nn.Sequential(  # per frame from the tokens (session 27: it learnt next to nothing)
            nn.Linear(token_features + num_actions, TOKEN_HIDDEN), nn.SiLU(), nn.Linear(TOKEN_HIDDEN, n)
        )
        masks = scroll_masks(px, region, still_box)  # (4, 64, 64)
        if still:
            masks = torch.cat([masks, torch.ones_like(masks[:1])])  # the unmoved frame may be right anywhere
        self.register_buffer("masks", masks.float(), persistent=False)
        top, bottom, left, right = still_box
        self.neighbours = [(top + dy, bottom + dy, left + dx, right + dx)  # the tiles a move walks to
                           for dy, dx in ((0, -px), (0, px), (-px, 0), (px, 0))]
        self.target: nn.Sequential | None = None
        if target:  # whether the move happens: is the tile it walks to free (one classifier for the four tiles)
            tile = 3 * (bottom - top) * (right - left)
            self.target = nn.Sequential(nn.Linear(tile, TARGET_HIDDEN), nn.SiLU(), nn.Linear(TARGET_HIDDEN, 1))

    def zero_(self) -> ScrollGates:
        """Close every gate (the terms' output weights to zero); the decoder then computes as without them."""
        outputs = [self.pixel, self.tokens[2]] + ([self.target[2]] if self.target is not None else [])
        for tensor in [self.action.weight] + [t for layer in outputs for t in (layer.weight, layer.bias)]:
            nn.init.zeros_(tensor)
        return self

    def copies(self, prev: Tensor) -> Tensor:
        """prev (N, C, 64, 64) -> (N, 4 [+ 1], C, 64, 64): the frame moved right, left, down, up [, unmoved]."""
        copies = scrolled_copies(prev, self.px)  # (N, 4C, 64, 64)
        if self.still:
            copies = torch.cat([copies, prev], dim=1)  # (N, 5C, 64, 64)
        return rearrange(copies, "n (d c) h w -> n d c h w", c=prev.shape[1])

    def gates(self, prev: Tensor, features: Tensor, action: Tensor, q: Tensor) -> Tensor:
        """prev (N, 3, 64, 64), features (N, F, 64, 64), action (N,), q (N, K, token_dim) -> gates
        (N, 4 [+ 1], 64, 64)."""
        one_hot = F.one_hot(action, self.num_actions).to(q.dtype)
        per_frame = self.token_gain * self.tokens(torch.cat([rearrange(q, "n k e -> n (k e)"), one_hot], dim=1))
        per_action = self.action_gain * self.action(action).to(q.dtype)  # (N, 4 [+ 1])
        if self.target is not None:  # scaled by how free the tile walked to is, per direction
            tiles = torch.stack([prev[:, :, t:b, l:r].flatten(1) - 0.5 for t, b, l, r in self.neighbours], 1)
            free = self.target_gain * self.target(tiles.to(q.dtype)).squeeze(-1)  # (N, 4): left, right, up, down
            free = F.pad(free, (0, per_action.shape[1] - 4))  # the unmoved copy's gate is not scaled
            per_action = per_action * (1 + free)
        per_frame = per_frame + per_action
        raw = self.pixel_gain * self.pixel(features) + rearrange(per_frame, "n d -> n d 1 1").to(features.dtype)
        return raw * self.masks.to(raw.dtype)

    def forward(self, decoded: Tensor, prev: Tensor, features: Tensor, action: Tensor, q: Tensor) -> Tensor:
        """decoded D and prev (N, 3, 64, 64), features (N, F, 64, 64), action (N,), q (N, K, token_dim) ->
        x_hat (N, 3, 64, 64) = D + sum_d g_d (shift_d(prev) - D)."""
        gates = rearrange(self.gates(prev, features, action, q), "n d h w -> n d 1 h w")
        moved = self.copies(prev).to(decoded.dtype)  # (N, 4 [+ 1], 3, 64, 64)
        return decoded + (gates * (moved - decoded.unsqueeze(1))).sum(1)  # a gate of 1: the scroll
