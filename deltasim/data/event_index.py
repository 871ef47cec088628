"""Where a store's rare events happen: achievement unlocks and episode ends, for event-balanced sampling.

Crafter pays +1 for an achievement only the first time an episode unlocks it and ends an episode once, so the
steps a world model's reward, unlock and termination heads must learn are a few percent of the data, and some
kinds (placing a table: 14 first placements in 80k frames of session 12's store) are nearly absent from uniform
batches. `EventIndex` lists every complete episode's events as (episode id, step, kind): kind k < 22 is the
unlock of `ACHIEVEMENTS[k]` by the action of that step (`Episode.unlock_steps`), kind 22 the episode's end
(its last step, where `terminated` is set). `draw` picks events with each *kind* weighted by the square root of
its count (a rare kind is drawn far more often than uniformly, without a single example dominating), then an
event of that kind uniformly: `SegmentSampler.sample(..., event_fraction=f)` centres a share f of a batch's
segments on such draws.
"""

from __future__ import annotations

import numpy as np

from deltasim.data.unlocks import ACHIEVEMENTS, NUM_ACHIEVEMENTS

END_KIND = NUM_ACHIEVEMENTS
"""Kind of an episode's end (after the 22 achievement kinds)."""
KIND_NAMES: tuple[str, ...] = (*ACHIEVEMENTS, "end")
"""Name of each kind."""


class EventIndex:
    """The events of a store split's complete episodes, kept in step with the store (`refresh`)."""

    def __init__(self, store, split: str = "train") -> None:
        """Index `split` of `store` (an `EpisodeStore`); episodes without recorded unlock steps add their end
        only."""
        self.store, self.split = store, split
        self._seen: set[int] = set()
        self._events = np.zeros((0, 3), dtype=np.int64)  # rows: episode id, step, kind
        self._occurrences = np.zeros(len(KIND_NAMES), dtype=np.int64)  # every recorded event step per kind
        self.refresh()

    def refresh(self) -> None:
        """Add the events of complete episodes not indexed yet (each episode is read once: its last step)."""
        ids, lengths = self.store.episode_lengths(self.split)
        new: list[tuple[int, int, int]] = []
        for episode_id, length in zip(ids.tolist(), lengths.tolist(), strict=True):
            if episode_id in self._seen:
                continue
            info = self.store.info(episode_id)
            if not info.complete:
                continue  # still growing: indexed once complete
            self._seen.add(episode_id)
            new += [(episode_id, step, ACHIEVEMENTS.index(name)) for name, step in (info.unlock_steps or {}).items()]
            repeats = info.event_steps if info.event_steps is not None else {
                name: [step] for name, step in (info.unlock_steps or {}).items()}
            for name, steps in repeats.items():
                self._occurrences[ACHIEVEMENTS.index(name)] += len(steps)
            if length > 0 and bool(self.store.read(episode_id, length - 1, length)["terminated"][0]):
                new.append((episode_id, length - 1, END_KIND))
                self._occurrences[END_KIND] += 1
        if new:
            self._events = np.concatenate([self._events, np.asarray(new, dtype=np.int64)])

    @property
    def events(self) -> np.ndarray:
        """(n, 3) int64: episode id, step, kind of every indexed event."""
        return self._events

    def __len__(self) -> int:
        return len(self._events)

    def kind_counts(self) -> dict[str, int]:
        """Events per kind name (kinds with none left out)."""
        counts = np.bincount(self._events[:, 2], minlength=len(KIND_NAMES))
        return {KIND_NAMES[k]: int(c) for k, c in enumerate(counts) if c}

    def probabilities(self, allowed: np.ndarray | None = None) -> np.ndarray:
        """(n,) sampling probability of each event: kind k has total mass proportional to sqrt(count_k), split
        evenly over its events. `allowed` (n,) bool restricts the draw (e.g. to episodes the sampler may use)."""
        keep = np.ones(len(self._events), dtype=bool) if allowed is None else np.asarray(allowed, dtype=bool)
        kinds = self._events[:, 2]
        counts = np.bincount(kinds[keep], minlength=len(KIND_NAMES)).astype(np.float64)
        weight = np.where(keep, 1.0 / np.sqrt(np.maximum(counts[kinds], 1.0)), 0.0)
        total = weight.sum()
        return weight / total if total > 0 else weight

    def batch_rate_ratios(self, event_fraction: float, seq_len: int, every: bool = False) -> dict[str, float]:
        """Per kind name: how many times as often an event of that kind sits at a position of a batch whose share
        `event_fraction` (F) of segments of `seq_len` (T) steps is centred on draws, as at a uniform position:
        r_k = 1 + F q_k / (T p_k), with q_k the kind's share of the draws and p_k its rate per stored step of the
        split. A head trained on such batches learns odds r_k times too high for a rare kind; subtracting log r_k
        from its logit undoes that. `every`: p_k counts every recorded event step of kind k, not only the first
        unlocks (for an unlock head with `unlock_targets="every"`; repeats near a drawn unlock are not counted as
        drawn, so r_k is a slight underestimate there)."""
        _, lengths = self.store.episode_lengths(self.split)
        kinds = self._events[:, 2]
        counts = np.bincount(kinds, minlength=len(KIND_NAMES))  # events per kind
        shares = np.bincount(kinds, weights=self.probabilities(), minlength=len(KIND_NAMES))  # q_k
        rates = (np.maximum(self._occurrences, counts) if every else counts) / float(lengths.sum())  # p_k
        return {KIND_NAMES[k]: 1.0 + event_fraction * float(shares[k]) / (seq_len * float(rates[k]))
                for k in np.flatnonzero(counts)}

    def draw(self, rng: np.random.Generator, n: int, allowed: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) events drawn with replacement by `probabilities`; ValueError if none may be drawn."""
        probs = self.probabilities(allowed)
        if len(probs) == 0 or probs.sum() <= 0:
            raise ValueError(f"{self.store.root}: no recorded events (unlocks or ends) in split {self.split!r}")
        return self._events[rng.choice(len(probs), size=n, p=probs)]
