"""Where dream episodes start: short real contexts (burn-in frames and actions) from real data.

A `StartContexts` batch holds n+1 real frames and the n actions between them; the dream env encodes the n
transitions with the tokenizer, feeds them through the transformer to prime its KV cache, and the last
frame becomes the first observation. Contexts come from a bank saved inside the checkpoint (so a
checkpoint alone is enough to dream) or are sampled from an episode store (what the Dyna loop uses).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from einops import rearrange

from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.models.pay_input import segment_pays


@dataclass
class StartContexts:
    """S starting contexts of n burn-in transitions; the last frame of each is real."""

    frames: torch.Tensor  # (S, n+1, 64, 64, 3) uint8
    actions: torch.Tensor  # (S, n) int64
    mask: torch.Tensor  # (S, n+1) bool, False on left padding
    unlocked: torch.Tensor | None = None
    """(S, n+1, A) bool: achievements unlocked before each frame's action (`deltasim.data.unlocks`), for world
    models with achievement memory; None: unknown, read as nothing unlocked."""
    rewards: torch.Tensor | None = None
    """(S, n) float: the reward each burn-in action earned, for world models that draw frames given the pay
    (`WorldModelConfig.frames_given_pay`); None: unknown, read as no health change."""
    events: torch.Tensor | None = None
    """(S, n, A) bool: the achievements each burn-in action raised, first time or not (`unlock_targets="every"`
    pays); None: unknown, read as the first unlocks that `unlocked` shows."""

    def __post_init__(self) -> None:
        s, n1 = self.frames.shape[:2]
        if self.frames.dtype != torch.uint8 or self.frames.ndim != 5:
            raise ValueError(f"StartContexts: frames must be uint8 (S, n+1, H, W, C), got {self.frames.dtype} "
                             f"{tuple(self.frames.shape)}")
        if tuple(self.actions.shape) != (s, n1 - 1) or tuple(self.mask.shape) != (s, n1):
            raise ValueError(f"StartContexts: actions must be {(s, n1 - 1)} and mask {(s, n1)}, got "
                             f"{tuple(self.actions.shape)} and {tuple(self.mask.shape)}")
        if self.unlocked is not None and (self.unlocked.dtype != torch.bool or self.unlocked.ndim != 3
                                          or tuple(self.unlocked.shape[:2]) != (s, n1)):
            raise ValueError(f"StartContexts: unlocked must be bool {(s, n1)} + (A,), got {self.unlocked.dtype} "
                             f"{tuple(self.unlocked.shape)}")
        if self.rewards is not None and tuple(self.rewards.shape) != (s, n1 - 1):
            raise ValueError(f"StartContexts: rewards must be {(s, n1 - 1)}, got {tuple(self.rewards.shape)}")
        if self.events is not None and (self.events.dtype != torch.bool or self.events.ndim != 3
                                        or tuple(self.events.shape[:2]) != (s, n1 - 1)):
            raise ValueError(f"StartContexts: events must be bool {(s, n1 - 1)} + (A,), got {self.events.dtype} "
                             f"{tuple(self.events.shape)}")
        if s and not bool(self.mask[:, -1].all()):
            raise ValueError("StartContexts: the last frame of every context must be real (mask True)")

    def __len__(self) -> int:
        return self.frames.shape[0]

    @property
    def burn_in(self) -> int:
        """n: transitions per context."""
        return self.actions.shape[1]

    def select(self, index: torch.Tensor | np.ndarray) -> StartContexts:
        """The contexts at `index`."""
        index = torch.as_tensor(index, dtype=torch.long)
        pick = [None if x is None else x[index] for x in (self.unlocked, self.rewards, self.events)]
        return StartContexts(self.frames[index], self.actions[index], self.mask[index], *pick)

    def last(self, k: int) -> StartContexts:
        """The contexts cut to their last k transitions (k + 1 frames, the same last frame); 0 <= k <= n."""
        if not 0 <= k <= self.burn_in:
            raise ValueError(f"StartContexts.last: k must be in [0, {self.burn_in}], got {k}")
        unlocked = None if self.unlocked is None else self.unlocked[:, -(k + 1):]
        rewards, events = (None if x is None else x[:, self.burn_in - k:] for x in (self.rewards, self.events))
        return StartContexts(self.frames[:, -(k + 1):], self.actions[:, self.burn_in - k:], self.mask[:, -(k + 1):],
                             unlocked, rewards, events)

    def unlocked_bits(self, width: int, device: torch.device | str) -> torch.Tensor:
        """(S, n+1, width) bool on `device`: `unlocked` (zeros where None or padded; width 0 for a world model
        without achievement memory, which ignores them); ValueError for another width than the contexts carry."""
        if self.unlocked is None or width == 0:
            return torch.zeros(*self.mask.shape, width, dtype=torch.bool, device=device)
        if self.unlocked.shape[-1] != width:
            raise ValueError(f"StartContexts: the world model tracks {width} achievements, the contexts "
                             f"{self.unlocked.shape[-1]}")
        return (self.unlocked & self.mask.unsqueeze(-1)).to(device)

    def pays(self, num_achievements: int, unlock_targets: str, device: torch.device | str) -> torch.Tensor:
        """(S, n, P) float on `device`: what each burn-in transition paid (`deltasim.models.pay_input.real_pays`),
        from `rewards`, `events` and the first unlocks `unlocked` shows; unknown parts read as nothing paid."""
        unlocked = self.unlocked_bits(num_achievements, device)  # (S, n+1, A)
        unlocks = unlocked[:, 1:] & ~unlocked[:, :-1]  # (S, n, A) first unlocks
        events = self.events.to(device) | unlocks if num_achievements and self.events is not None else None
        if self.rewards is None:
            rest = torch.full(self.actions.shape, float("nan"), device=device)
        else:
            rest = self.rewards.to(device).float() - unlocks.sum(-1).float()
        real = (self.mask[:, :-1] & self.mask[:, 1:]).to(device)  # (S, n)
        return segment_pays(unlock_targets, rest, unlocks if num_achievements else None, events, real)

    def float_frames(self, device: torch.device | str) -> torch.Tensor:
        """(S, n+1, 3, 64, 64) float in [0, 1] on `device`."""
        return rearrange(self.frames.to(device), "s t h w c -> s t c h w").float() / 255.0

    def to_tensors(self, prefix: str = "start_bank") -> dict[str, torch.Tensor]:
        """Checkpoint tensors (prefix.frames / .actions / .mask, and .unlocked where known)."""
        tensors = {f"{prefix}.frames": self.frames, f"{prefix}.actions": self.actions, f"{prefix}.mask": self.mask}
        for name in ("unlocked", "rewards", "events"):
            if getattr(self, name) is not None:
                tensors[f"{prefix}.{name}"] = getattr(self, name)
        return tensors

    @classmethod
    def from_tensors(cls, tensors: dict[str, torch.Tensor], prefix: str = "start_bank") -> StartContexts:
        """Inverse of `to_tensors`; KeyError if the bank is absent."""
        optional = [tensors.get(f"{prefix}.{name}") for name in ("unlocked", "rewards", "events")]
        return cls(
            tensors[f"{prefix}.frames"].cpu(), tensors[f"{prefix}.actions"].cpu(), tensors[f"{prefix}.mask"].cpu(),
            *(None if x is None else x.cpu() for x in optional),
        )


class StartSource(Protocol):
    """Anything that draws starting contexts."""

    def sample(self, num: int, rng: np.random.Generator) -> StartContexts:
        """`num` contexts."""
        ...


class StartBank:
    """Uniform draws from a fixed set of contexts (the bank saved in a checkpoint)."""

    def __init__(self, contexts: StartContexts) -> None:
        if len(contexts) == 0:
            raise ValueError("StartBank: the bank holds no contexts")
        self.contexts = contexts

    @property
    def burn_in(self) -> int:
        """Transitions per context."""
        return self.contexts.burn_in

    def sample(self, num: int, rng: np.random.Generator) -> StartContexts:
        """`num` contexts drawn uniformly with replacement."""
        return self.contexts.select(rng.integers(0, len(self.contexts), size=num))


class StoreStarts:
    """Contexts sampled from an episode store with count-based segment sampling (left padding only)."""

    def __init__(self, sampler: SegmentSampler, burn_in: int = 5, component: str = "actor_critic",
                 update_counts: bool = True, newest: int = 0, late_fraction: float = 0.0,
                 late_from: int = 150) -> None:
        """`newest` > 0: contexts only from the newest that many episodes (`SegmentSampler.sample`).
        `late_fraction` of each batch (beyond the paper; `ActorCriticConfig.late_start_fraction`) ends at an
        episode step >= `late_from` (`SegmentSampler.sample(min_step=...)`), the rest anywhere; while no episode
        is that long the whole batch is drawn anywhere."""
        if not 0.0 <= late_fraction <= 1.0 or late_from < 1:
            raise ValueError(f"StoreStarts: late_fraction must be in [0, 1] and late_from >= 1, got "
                             f"{late_fraction} and {late_from}")
        self.sampler, self.burn_in, self.component, self.update_counts = sampler, burn_in, component, update_counts
        self.newest, self.late_fraction, self.late_from = newest, late_fraction, late_from

    def sample(self, num: int, rng: np.random.Generator) -> StartContexts:
        """`num` segments of burn_in + 1 frames ending on a real frame (the sampler's own RNG is used); the late
        ones first."""
        late = round(self.late_fraction * num) if self._has_late_episodes() else 0
        parts = [self._draw(n, m) for n, m in ((late, self.late_from), (num - late, 0)) if n] or [self._draw(num, 0)]
        if len(parts) == 1:
            return parts[0]
        optional = [None if any(getattr(p, name) is None for p in parts) else torch.cat([getattr(p, name) for p in parts])
                    for name in ("unlocked", "rewards", "events")]
        return StartContexts(torch.cat([p.frames for p in parts]), torch.cat([p.actions for p in parts]),
                             torch.cat([p.mask for p in parts]), *optional)

    def _has_late_episodes(self) -> bool:
        if self.late_fraction == 0.0:
            return False
        ids, lengths = self.sampler.store.episode_lengths(self.sampler.split)
        if self.newest:
            lengths = lengths[ids >= np.sort(ids)[-min(self.newest, len(ids))]] if len(ids) else lengths
        return bool((lengths > self.late_from).any())

    def _draw(self, num: int, min_step: int) -> StartContexts:
        batch = self.sampler.sample(self.component, num, self.burn_in + 1, pad="left",
                                    update_counts=self.update_counts, newest=self.newest, min_step=min_step)
        frames = rearrange(batch.frames, "b t c h w -> b t h w c").contiguous()
        unlocked = batch.unlocked if bool(batch.unlocks_known.all()) else None
        events = batch.events[:, :-1].contiguous() if bool(batch.events_known.all()) else None
        return StartContexts(frames, batch.actions[:, :-1].contiguous(), batch.mask, unlocked,
                             batch.rewards[:, :-1].float().contiguous(), events)


def make_start_bank(store: EpisodeStore, num: int = 32, burn_in: int = 5, seed: int = 0,
                    split: str = "train") -> StartContexts:
    """A fixed bank of `num` real contexts from `store`, uniformly over episodes, for a checkpoint."""
    sampler = SegmentSampler(store, split, alpha=0.0, seed=seed)
    return StoreStarts(sampler, burn_in, update_counts=False).sample(num, np.random.default_rng(seed))
