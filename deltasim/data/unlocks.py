"""Crafter's achievement unlocks per step: what an achievement-aware world model sees and predicts.

Crafter pays +1 the first time each of its 22 achievements is unlocked in an episode (and 0.1 per health point
gained or lost), so its reward is a function of the set unlocked so far. An episode records that set compactly
as `unlock_steps`: achievement name -> the step t whose action a_t first unlocked it (`Episode.unlock_steps`,
written by the collector). From it, for any segment of the episode:

    unlocked[t, a] = unlock_steps[a] < t      (known when frame t is seen, before action t)
    unlocks[t, a]  = unlock_steps[a] == t     (unlocked by action t: part of the reward r_t)

so r_t - unlocks[t].sum() is the health part of the reward. Episodes collected since session 19 also record
`event_steps`: achievement name -> every step whose action raised its count (Crafter counts repeats: a second
drink, a tenth sapling), the first of them its unlock step. From it

    events[t, a]   = t in event_steps[a]      (action t did what achievement a counts, first time or not)

so unlocks = events & ~unlocked. An unlock head can learn the events (many more examples: the shipped agent
drinks 11 times per first drink) and the dream still pays only those of achievements not unlocked yet
(`WorldModelConfig.unlock_targets`). Achievements are indexed in the order of `ACHIEVEMENTS` (sorted names,
the order of the env's `info["achievements_vector"]`).
"""

from __future__ import annotations

import numpy as np

from deltasim.eval.crafter_score import ACHIEVEMENTS

NUM_ACHIEVEMENTS = len(ACHIEVEMENTS)
"""22: the width of the unlock bits."""
NEVER = np.iinfo(np.int64).max
"""The step of an achievement not unlocked in the episode."""


def check_unlock_steps(unlock_steps: dict[str, int], length: int) -> None:
    """ValueError unless every name is a Crafter achievement and every step is in [0, length)."""
    for name, step in unlock_steps.items():
        if name not in ACHIEVEMENTS:
            raise ValueError(f"unlock_steps: {name!r} is not a Crafter achievement")
        if not (isinstance(step, int | np.integer) and 0 <= int(step) < length):
            raise ValueError(f"unlock_steps[{name!r}] = {step!r} is not a step of an episode of {length} steps")


def check_event_steps(event_steps: dict[str, list[int]], length: int,
                      unlock_steps: dict[str, int] | None = None) -> None:
    """ValueError unless every name is a Crafter achievement, every list strictly increases within [0, length),
    and (when `unlock_steps` is given) each list starts at its achievement's unlock step."""
    for name, steps in event_steps.items():
        if name not in ACHIEVEMENTS:
            raise ValueError(f"event_steps: {name!r} is not a Crafter achievement")
        values = [int(s) for s in steps] if isinstance(steps, list | tuple) else None
        if not values or any(not 0 <= s < length for s in values) or np.any(np.diff(values) <= 0):
            raise ValueError(f"event_steps[{name!r}] = {steps!r} is not an increasing list of steps of an episode "
                             f"of {length} steps")
        if unlock_steps is not None and unlock_steps.get(name) != values[0]:
            raise ValueError(f"event_steps[{name!r}] starts at {values[0]}, its unlock step is "
                             f"{unlock_steps.get(name)!r}")
    if unlock_steps is not None and set(unlock_steps) - set(event_steps):
        raise ValueError(f"event_steps: unlocked {sorted(set(unlock_steps) - set(event_steps))} without events")


def counted_events(before: np.ndarray, after: np.ndarray) -> list[str]:
    """Names whose count rose between two `achievements_vector`s (22,): what the step's action did."""
    return [ACHIEVEMENTS[i] for i in np.flatnonzero(np.asarray(after) > np.asarray(before))]


def new_unlocks(before: np.ndarray, after: np.ndarray) -> list[str]:
    """Names whose count went from 0 to > 0 between two `achievements_vector`s (22,)."""
    return [ACHIEVEMENTS[i] for i in np.flatnonzero((np.asarray(before) <= 0) & (np.asarray(after) > 0))]


def step_vector(unlock_steps: dict[str, int]) -> np.ndarray:
    """(22,) int64: the unlock step of each achievement, `NEVER` where it was not unlocked."""
    steps = np.full(NUM_ACHIEVEMENTS, NEVER, dtype=np.int64)
    for name, step in unlock_steps.items():
        steps[ACHIEVEMENTS.index(name)] = int(step)
    return steps


def segment_bits(unlock_steps: dict[str, int], start: int, length: int) -> tuple[np.ndarray, np.ndarray]:
    """(unlocked, unlocks), each (length, 22) bool, for episode steps start .. start + length - 1 (steps
    outside the episode get whatever the formulas give; the caller masks them)."""
    steps = step_vector(unlock_steps)[None, :]  # (1, A)
    t = np.arange(start, start + length, dtype=np.int64)[:, None]  # (L, 1)
    return steps < t, steps == t


def segment_events(event_steps: dict[str, list[int]], start: int, length: int) -> np.ndarray:
    """(length, 22) bool: `events[t, a]` for episode steps start .. start + length - 1."""
    events = np.zeros((length, NUM_ACHIEVEMENTS), dtype=bool)
    for name, steps in event_steps.items():
        t = np.asarray(steps, dtype=np.int64) - start
        events[t[(t >= 0) & (t < length)], ACHIEVEMENTS.index(name)] = True
    return events


def _require_recorded(store, split: str, field: str, what: str, remedy: str) -> None:
    """ValueError unless every episode of `split` in `store` has `EpisodeInfo.<field>` recorded (not None)."""
    ids, _ = store.episode_lengths(split)
    missing = [int(i) for i in ids if getattr(store.info(int(i)), field) is None]
    if missing:
        raise ValueError(
            f"{store.root}: {len(missing)} of {len(ids)} {split!r} episodes (e.g. {missing[:3]}) record no {what}; "
            f"collect them again with this version of deltasim{remedy}")


def require_unlock_steps(store, split: str = "train") -> None:
    """ValueError unless every episode of `split` in `store` (an `EpisodeStore`) records its unlock steps."""
    _require_recorded(store, split, "unlock_steps",
                      "unlock steps, which a world model with achievement memory learns from",
                      " (`python -m deltasim collect`), or train without --achievement-memory")


def require_event_steps(store, split: str = "train") -> None:
    """ValueError unless every episode of `split` in `store` records every step of its achievement events."""
    _require_recorded(store, split, "event_steps",
                      "event steps (every step an achievement's count rose), which an unlock head with "
                      "unlock_targets='every' learns from", ", or keep unlock_targets='first'")


def health_changes(rewards: np.ndarray, unlock_steps: dict[str, int]) -> np.ndarray:
    """(T,) int64: each step's health change in points, from an episode's rewards (T,) and unlock steps
    (Crafter: r_t = unlocks_t + health change / 10)."""
    rewards = np.asarray(rewards, dtype=np.float64)
    _, unlocks = segment_bits(unlock_steps, 0, len(rewards))  # (T, 22) bool: unlocked by action t
    return np.rint(10.0 * (rewards - unlocks.sum(axis=1))).astype(np.int64)

