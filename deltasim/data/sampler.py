"""Count-based prioritised segment sampling from an episode store (facts sheet 5.3)."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from einops import rearrange

from deltasim.data.atomic_files import atomic_write
from deltasim.data.event_index import EventIndex
from deltasim.data.store import EpisodeStore, StoreError, check_split
from deltasim.data.unlocks import NUM_ACHIEVEMENTS, segment_bits, segment_events

COMPONENTS = ("tokenizer", "world_model", "actor_critic")
"""Components that keep separate sampling counts."""
PAD_MODES = ("both", "left")
"""'both': padding may appear at either end; 'left': only at the start, the last frame is real."""
STATE_FORMAT = "deltasim-sampler"


@dataclass
class Batch:
    """A batch of fixed-length segments; padded steps are zero with mask False."""

    frames: torch.Tensor  # (B, T, C, H, W) uint8, channel-first
    actions: torch.Tensor  # (B, T) int64
    rewards: torch.Tensor  # (B, T) float32
    terminated: torch.Tensor  # (B, T) bool
    truncated: torch.Tensor  # (B, T) bool
    mask: torch.Tensor  # (B, T) bool, True where the step is real (not padding)
    episode_ids: torch.Tensor  # (B,) int64
    starts: torch.Tensor  # (B,) int64 episode step of each segment's first position (< 0 with left padding)
    unlocked: torch.Tensor  # (B, T, 22) bool, achievements unlocked before action t (`deltasim.data.unlocks`)
    unlocks: torch.Tensor  # (B, T, 22) bool, achievements first unlocked by action t
    unlocks_known: torch.Tensor  # (B,) bool, False where the episode has no recorded unlock steps
    events: torch.Tensor  # (B, T, 22) bool, achievements whose count action t raised (first time or not)
    events_known: torch.Tensor  # (B,) bool, False where the episode has no recorded event steps

    def to(self, device: torch.device | str, non_blocking: bool = False) -> Batch:
        """Copy of the batch with every tensor on `device`."""
        moved = {
            f.name: getattr(self, f.name).to(device, non_blocking=non_blocking)
            for f in dataclasses.fields(self)
        }
        return Batch(**moved)

    def float_frames(self) -> torch.Tensor:
        """Frames as float32 in [0, 1]."""
        return self.frames.float().div_(255.0)  # (B, T, C, H, W)


def _check_component(component: str) -> str:
    if component not in COMPONENTS:
        raise ValueError(f"unknown component {component!r}; expected one of {COMPONENTS}")
    return component


class SegmentSampler:
    """Samples segments: episode e with P ∝ (1 / (1 + n_e))^alpha per component, then a uniform timestep.

    Counts n_e are kept per component and updated after each batch (if update_counts), so the
    probabilities are recomputed for every batch. Episodes added to the store (including in-progress ones,
    and in-progress ones that grew) are picked up automatically at the next sample.
    """

    def __init__(self, store: EpisodeStore, split: str = "train", alpha: float = 5.0, seed: int = 0):
        """Sample from `split` of `store` with priority exponent `alpha` and a numpy RNG seeded by `seed`."""
        if not (math.isfinite(alpha) and alpha >= 0):
            raise ValueError(f"alpha must be a finite number >= 0, got {alpha}")
        self.store = store
        self.split = check_split(split)
        self.alpha = float(alpha)
        self._rng = np.random.default_rng(seed)
        self._counts = {c: np.zeros(0, dtype=np.int64) for c in COMPONENTS}  # dense, indexed by episode id
        self._ids = np.zeros(0, dtype=np.int64)
        self._lengths = np.zeros(0, dtype=np.int64)
        self._events: EventIndex | None = None  # built on the first event-balanced draw
        self.refresh()

    def refresh(self) -> None:
        """Sync with the store's in-RAM index (cheap; call `store.refresh()` for other processes' writes)."""
        self._ids, self._lengths = self.store.episode_lengths(self.split)
        self._grow(int(self._ids.max()) + 1 if len(self._ids) else 0)

    def _grow(self, size: int) -> None:
        for c, counts in self._counts.items():
            if len(counts) < size:
                self._counts[c] = np.concatenate([counts, np.zeros(size - len(counts), dtype=np.int64)])

    def probabilities(self, component: str) -> tuple[np.ndarray, np.ndarray]:
        """(episode ids, probabilities) of the current episodes of the split for `component`."""
        _check_component(component)
        self.refresh()
        if len(self._ids) == 0:
            return self._ids.copy(), np.zeros(0)
        n = self._counts[component][self._ids]
        logw = -self.alpha * np.log1p(n.astype(np.float64))  # log of (1 / (1 + n)) ** alpha
        w = np.exp(logw - logw.max())
        return self._ids.copy(), w / w.sum()

    def counts(self, component: str) -> dict[int, int]:
        """Visit count of every current episode of the split for `component`."""
        _check_component(component)
        self.refresh()
        return {int(i): int(n) for i, n in zip(self._ids, self._counts[component][self._ids], strict=True)}

    def sample(
        self,
        component: str,
        batch_size: int,
        seq_len: int,
        pad: str | None = None,
        update_counts: bool = True,
        newest: int = 0,
        event_fraction: float = 0.0,
        min_step: int = 0,
    ) -> Batch:
        """Draw `batch_size` segments of `seq_len` steps for `component`.

        pad None means 'both' for tokenizer/world_model and 'left' for actor_critic. `newest` > 0 draws only
        from the `newest` episodes with the highest ids (the most recently added), with the count-based
        probabilities renormalised over them. `event_fraction` (beyond the paper; `SamplerConfig`): that share
        of the segments, at random rows, holds a recorded event (an unlock or an episode's end, drawn by
        `EventIndex`: kinds balanced by the square root of their counts) at a uniform position instead of a
        uniform timestep; the rest are drawn as above. With no events to draw all segments are uniform.
        `min_step` > 0 (beyond the paper; `ActorCriticConfig.late_start_fraction`): the uniform timestep is drawn
        from episode steps >= min_step only, in the episodes that long (probabilities renormalised over them;
        StoreError if there are none), so with pad 'left' every segment ends at step >= min_step.
        """
        _check_component(component)
        pad = pad if pad is not None else ("left" if component == "actor_critic" else "both")
        if pad not in PAD_MODES:
            raise ValueError(f"unknown pad mode {pad!r}; expected one of {PAD_MODES} or None")
        if batch_size < 1 or seq_len < 1:
            raise ValueError(f"batch_size and seq_len must be >= 1, got {batch_size} and {seq_len}")
        if newest < 0:
            raise ValueError(f"newest must be >= 0, got {newest}")
        if not 0.0 <= event_fraction <= 1.0:
            raise ValueError(f"event_fraction must be in [0, 1], got {event_fraction}")
        if min_step < 0 or (min_step and event_fraction):
            raise ValueError(f"min_step must be >= 0 and cannot be combined with event_fraction, got {min_step} "
                             f"and {event_fraction}")
        ids, probs = self.probabilities(component)
        if len(ids) == 0:
            raise StoreError(f"{self.store.root}: no episodes in split {self.split!r} to sample from")
        if newest:
            probs = np.where(ids >= np.sort(ids)[-min(newest, len(ids))], probs, 0.0)
            probs = probs / probs.sum()
        if min_step:
            probs = np.where(self._lengths > min_step, probs, 0.0)
            if probs.sum() <= 0:
                raise StoreError(f"{self.store.root}: no episode of split {self.split!r} is longer than {min_step} "
                                 f"steps{f' among the newest {newest}' if newest else ''}")
            probs = probs / probs.sum()
        rng = self._rng
        pick = rng.choice(len(ids), size=batch_size, p=probs)  # (B,)
        episode_ids, lengths = ids[pick], self._lengths[pick]
        t = rng.integers(min_step, lengths)  # (B,) uniform timestep within each episode (from min_step)
        n_events = round(event_fraction * batch_size)
        if n_events:
            rows, where, steps = self._event_rows(rng, ids, probs, n_events, batch_size)
            pick[rows], t[rows] = where, steps
            episode_ids, lengths = ids[pick], self._lengths[pick]
        offset = rng.integers(0, seq_len, size=batch_size)  # (B,)
        if pad == "both":
            start = t - offset
        else:
            start = np.minimum(lengths, t + 1 + offset) - seq_len
        stop = start + seq_len
        lo, hi = np.maximum(start, 0), np.minimum(stop, lengths)  # real part [lo, hi)

        h, w, c = self.store.frame_shape
        frames = np.zeros((batch_size, seq_len, c, h, w), dtype=np.uint8)
        actions = np.zeros((batch_size, seq_len), dtype=np.int64)
        rewards = np.zeros((batch_size, seq_len), dtype=np.float32)
        terminated = np.zeros((batch_size, seq_len), dtype=bool)
        truncated = np.zeros((batch_size, seq_len), dtype=bool)
        mask = np.zeros((batch_size, seq_len), dtype=bool)
        unlocked = np.zeros((batch_size, seq_len, NUM_ACHIEVEMENTS), dtype=bool)
        unlocks = np.zeros((batch_size, seq_len, NUM_ACHIEVEMENTS), dtype=bool)
        known = np.zeros(batch_size, dtype=bool)
        events = np.zeros((batch_size, seq_len, NUM_ACHIEVEMENTS), dtype=bool)
        events_known = np.zeros(batch_size, dtype=bool)
        for b in range(batch_size):
            data = self.store.read(int(episode_ids[b]), int(lo[b]), int(hi[b]))
            k, n = int(lo[b] - start[b]), int(hi[b] - lo[b])
            frames[b, k : k + n] = rearrange(data["frames"], "t h w c -> t c h w")
            actions[b, k : k + n] = data["actions"]
            rewards[b, k : k + n] = data["rewards"]
            terminated[b, k : k + n] = data["terminated"]
            truncated[b, k : k + n] = data["truncated"]
            mask[b, k : k + n] = True
            info = self.store.info(int(episode_ids[b]))
            if info.unlock_steps is not None:
                known[b] = True
                before, now = segment_bits(info.unlock_steps, int(lo[b]), n)
                unlocked[b, k : k + n], unlocks[b, k : k + n] = before, now
            if info.event_steps is not None:
                events_known[b] = True
                events[b, k : k + n] = segment_events(info.event_steps, int(lo[b]), n)
        if update_counts:
            np.add.at(self._counts[component], episode_ids, 1)
        return Batch(
            frames=torch.from_numpy(frames),
            actions=torch.from_numpy(actions),
            rewards=torch.from_numpy(rewards),
            terminated=torch.from_numpy(terminated),
            truncated=torch.from_numpy(truncated),
            mask=torch.from_numpy(mask),
            episode_ids=torch.from_numpy(episode_ids.copy()),
            starts=torch.from_numpy(start.astype(np.int64)),
            unlocked=torch.from_numpy(unlocked),
            unlocks=torch.from_numpy(unlocks),
            unlocks_known=torch.from_numpy(known),
            events=torch.from_numpy(events),
            events_known=torch.from_numpy(events_known),
        )

    def _event_rows(self, rng, ids, probs, n, batch_size) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows of the batch to centre on events, the events' positions in `ids` and their steps (all empty
        when no event lies in an episode that may be drawn)."""
        if self._events is None:
            self._events = EventIndex(self.store, self.split)
        else:
            self._events.refresh()
        events = self._events.events
        where = np.searchsorted(ids, events[:, 0])  # ids are sorted
        allowed = (where < len(ids)) & (ids[np.minimum(where, len(ids) - 1)] == events[:, 0])
        allowed &= probs[np.minimum(where, len(ids) - 1)] > 0  # e.g. outside `newest`
        if not allowed.any():
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, empty
        drawn = self._events.draw(rng, n, allowed)  # (n, 3)
        return rng.permutation(batch_size)[:n], np.searchsorted(ids, drawn[:, 0]), drawn[:, 1]

    def state_dict(self) -> dict:
        """JSON-serialisable state: non-zero counts per component and the RNG state."""
        return {
            "format": STATE_FORMAT,
            "version": 1,
            "split": self.split,
            "alpha": self.alpha,
            "counts": {
                c: {str(i): int(counts[i]) for i in np.flatnonzero(counts)}
                for c, counts in self._counts.items()
            },
            "rng": self._rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore counts and RNG state from `state_dict()` output; ValueError if malformed."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise ValueError(
                f"not a sampler state (format {state.get('format') if isinstance(state, dict) else state!r})"
            )
        counts = state.get("counts")
        if not isinstance(counts, dict) or set(counts) != set(COMPONENTS):
            raise ValueError(f"sampler state counts must have exactly the components {COMPONENTS}")
        try:
            parsed = {c: {int(i): int(n) for i, n in counts[c].items()} for c in COMPONENTS}
            rng = np.random.default_rng()
            rng.bit_generator.state = state["rng"]
        except (KeyError, ValueError, TypeError, AttributeError) as e:
            raise ValueError(f"malformed sampler state ({type(e).__name__}: {e})") from None
        if any(i < 0 or n < 0 for p in parsed.values() for i, n in p.items()):
            raise ValueError("sampler state has negative episode ids or counts")
        size = max([len(self._counts[COMPONENTS[0]])] + [i + 1 for p in parsed.values() for i in p])
        for c in COMPONENTS:
            dense = np.zeros(size, dtype=np.int64)
            if parsed[c]:
                dense[list(parsed[c])] = list(parsed[c].values())
            self._counts[c] = dense
        self._rng = rng

    def save(self, path: str | Path) -> None:
        """Write the state as JSON atomically (temp file, fsync, rename)."""
        atomic_write(Path(path), [json.dumps(self.state_dict()).encode()])

    def load(self, path: str | Path) -> None:
        """Restore the state written by `save`; ValueError naming the path if it is unreadable."""
        path = Path(path)
        try:
            state = json.loads(path.read_text())
            self.load_state_dict(state)
        except (OSError, json.JSONDecodeError, ValueError) as e:
            raise ValueError(f"cannot load sampler state from {path}: {e}") from None
