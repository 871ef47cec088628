"""Frames drawn given the pay (beyond the paper; `WorldModelConfig.frames_given_pay`).

In the paper's world model a step's reward and its next frame are drawn independently from the action's state:
the reward head pays an unlock while the Δ-tokens, drawn on their own, draw a frame without it (session 36: the
shipped dream's paid unlocks show the count rising 12% of the time, the game 99%). Here the pay is drawn first,
at the action as in the paper, and the Δ-tokens are drawn given it:

    pay p_t = [events of a_t (A bits), rest reward < -0.05, rest reward > +0.05]      (P = A + 2 values)

(`events`: the achievements the action raised, `WorldModelConfig.unlock_targets`'s target: first unlocks, or
every raise with `every`; the rest reward: the reward minus the unlocks, Crafter's health changes). Two zero-
initialised linear maps of p_t enter the block: `query(p)` is added to the action state that the Δ-token head reads
for z^1, and `embed(p)` to z^1's input embedding, so z^2..z^K attend to it too. Training feeds the real pay
(teacher forcing); the dream feeds what it drew (`deltasim.dream.imagination`). Zero maps: a world model warm-
started from a file without them first predicts exactly as the file's.
"""

from __future__ import annotations

import torch
from torch import nn

REST_THRESHOLD = 0.05
"""|rest reward| above this counts as a health change in the pay (Crafter's are multiples of 0.1)."""


def pay_width(num_achievements: int) -> int:
    """P: the achievements' event bits and the two signs of the rest reward."""
    return num_achievements + 2


def real_pays(rest_rewards: torch.Tensor, events: torch.Tensor | None) -> torch.Tensor:
    """Pays of real steps: rest rewards (B, T) float (the reward minus the unlocks; NaN where unknown: no sign
    bits) and events (B, T, A) bool | None (None: no achievement memory) -> (B, T, P) float in {0, 1}."""
    known = ~torch.isnan(rest_rewards)
    rest = torch.where(known, rest_rewards, torch.zeros_like(rest_rewards))
    signs = torch.stack([rest < -REST_THRESHOLD, rest > REST_THRESHOLD], dim=-1)  # (B, T, 2)
    parts = [signs] if events is None else [events, signs]
    return torch.cat(parts, dim=-1).float()


def segment_pays(unlock_targets: str, rest_rewards: torch.Tensor, unlocks: torch.Tensor | None,
                 events: torch.Tensor | None, real: torch.Tensor) -> torch.Tensor:
    """Pays of real steps as the unlock head was trained: rest rewards (B, T) (NaN: unknown), first unlocks
    (B, T, A) bool | None (None: no achievement memory), events (B, T, A) bool | None (every raise; the event bits
    with `unlock_targets="every"`, else, or where None, the unlocks), real (B, T) bool -> (B, T, P), zero where
    the transition is not real."""
    head_events = None
    if unlocks is not None:
        head_events = events if unlock_targets == "every" and events is not None else unlocks
    return real_pays(rest_rewards, head_events) * real.unsqueeze(-1).float()


def drawn_pays(events: torch.Tensor | None, signs: torch.Tensor) -> torch.Tensor:
    """Pays of imagined steps: drawn events (N, A) bool | None and rest-reward signs (N,) in {-1, 0, 1} ->
    (N, P) float."""
    bits = torch.stack([signs < 0, signs > 0], dim=-1)  # (N, 2)
    parts = [bits] if events is None else [events, bits]
    return torch.cat(parts, dim=-1).float()


class PayInput(nn.Module):
    """The two maps of a step's pay (P,) into the world model's embedding space (E,)."""

    def __init__(self, width: int, embed_dim: int) -> None:
        super().__init__()
        self.width = width
        self.query = nn.Linear(width, embed_dim, bias=False)
        """Added to the action state that the Δ-token head reads for z^1."""
        self.embed = nn.Linear(width, embed_dim, bias=False)
        """Added to z^1's input embedding."""

    def zero_(self) -> PayInput:
        """Both maps to zero: the pay changes nothing until trained."""
        nn.init.zeros_(self.query.weight)
        nn.init.zeros_(self.embed.weight)
        return self

    def check(self, pays: torch.Tensor, lead: tuple[int, ...]) -> torch.Tensor:
        """`pays` as float (*lead, P); ValueError for another shape."""
        if tuple(pays.shape) != (*lead, self.width):
            raise ValueError(f"WorldModel: pays must be {(*lead, self.width)} (events and the two rest-reward "
                             f"signs, `deltasim.models.pay_input`), got {tuple(pays.shape)}")
        return pays.float()
