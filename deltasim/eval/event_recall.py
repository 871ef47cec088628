"""Reward and death recall per state, with bootstrap intervals: how often a predictor finds the real events.

A predictor (a dream, or the game replayed with fresh random draws) is run from S rows of real states under the
rows' reference actions for H steps, and scored against the reference future as `rollout_fidelity` scores
it: a real reward event (|r| > `REWARD_EVENT`) is found when the predictor's reward at the same step has the
same sign and is an event too; a real death is found when the predictor's first end lies within one step of it.
Predictor ends past the reference's end are masked (`valid`), so "within one step" counts an end at the real
death's step or the step before it, never after (measured on session 21's arrays: an end one step late would
have added no hit).

Rows come in groups (several samples of the same state): intervals resample whole states, so a state's copies
stay together, and two predictors scored on the same rows can be compared *paired* (the same resampled states
for both), which is much tighter than comparing two independent intervals.

Arrays, as every function here takes them: predictor rewards `imagined_r` (S, H) float, predictor ends
`imagined_end` (S, H) bool, and a reference dict with `rewards` (S, H) float, `terminated` (S, H) bool and
`valid` (S, H) bool (False after the reference's end).
"""

from __future__ import annotations

import numpy as np

REWARD_EVENT = 0.05
"""|reward| above this is a reward event (Crafter's smallest real reward is a 0.1 health change)."""

KINDS = ("positive", "negative", "termination")


def reward_events(rewards: np.ndarray, sign: float, valid: np.ndarray) -> np.ndarray:
    """(S, H) bool: the reward events of one sign (+1 or -1; |r| > `REWARD_EVENT`) at valid steps."""
    return (np.sign(rewards) == sign) & (np.abs(rewards) > REWARD_EVENT) & valid


def first_end_hits(imagined_end: np.ndarray, terminated: np.ndarray,
                   valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Four (S,) arrays: whether the row's reference ends, at which step (H + 10 where it does not), whether the
    predictor ends at a valid step, and whether its first such end lies within one step of the real end."""
    h = valid.shape[1]
    real_any, dream_any = terminated.any(axis=1), (imagined_end & valid).any(axis=1)
    real_at = np.where(real_any, terminated.argmax(axis=1), h + 10)
    dream_at = np.where(dream_any, (imagined_end & valid).argmax(axis=1), -h - 10)
    return real_any, real_at, dream_any, real_any & dream_any & (np.abs(real_at - dream_at) <= 1)


def event_hits(imagined_r: np.ndarray, imagined_end: np.ndarray, ref: dict[str, np.ndarray]) -> dict:
    """The events behind the recalls. Per sign (`positive`, `negative`): a pair of (S, H) bool arrays, the real
    reward events and the hits (same step, same sign). `termination`: three (S,) arrays: whether the row's
    reference dies, at which step (H + 10 where it does not), and whether the predictor's first end is within
    one step of the real death."""
    valid, out = ref["valid"], {}
    for name, sign in (("positive", 1.0), ("negative", -1.0)):
        real = reward_events(ref["rewards"], sign, valid)
        out[name] = (real, real & reward_events(imagined_r, sign, valid))
    real_any, real_at, _, hit = first_end_hits(imagined_end, ref["terminated"], valid)
    out["termination"] = (real_any, real_at, hit)
    return out


def recall_by_step(events: dict) -> dict[str, dict[str, list[int]]]:
    """Per kind and future step h = 1..H, from `event_hits`: real events and hits (a death counted at the real
    death's step)."""
    out = {name: {"real": real.sum(axis=0).tolist(), "hits": hit.sum(axis=0).tolist()}
           for name, (real, hit) in ((k, events[k]) for k in ("positive", "negative"))}
    real_any, real_at, hit = events["termination"]
    h = events["positive"][0].shape[1]
    out["termination"] = {"real": np.bincount(real_at[real_any], minlength=h).tolist(),
                          "hits": np.bincount(real_at[hit], minlength=h).tolist()}
    return out


def state_counts(events: dict, groups: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per kind: real events and hits summed over each state's rows (`groups`: (S,) each row's state), two
    (states,) float arrays in the order of `np.unique(groups)`."""
    kinds = {name: (events[name][0].sum(axis=1), events[name][1].sum(axis=1)) for name in ("positive", "negative")}
    real_any, _, hit = events["termination"]
    kinds["termination"] = (real_any, hit)
    states, row_state = np.unique(groups, return_inverse=True)
    return {name: (np.bincount(row_state, real.astype(float), len(states)),
                   np.bincount(row_state, hits.astype(float), len(states))) for name, (real, hits) in kinds.items()}


def _resampled_states(states: int, rounds: int, seed: int) -> np.ndarray:
    """(rounds, states) state indices drawn with replacement: the bootstrap's resampled state sets."""
    return np.random.default_rng(seed).integers(0, states, size=(rounds, states))


def recall_intervals(events: dict, groups: np.ndarray, seed: int, rounds: int = 1000) -> dict[str, list[float] | None]:
    """95% bootstrap intervals over states of the three recalls (`{kind}_recall`), from `event_hits`; None for a
    kind without real events. Draws without any real event of a kind are left out of that kind's interval."""
    counts = state_counts(events, groups)
    picks = _resampled_states(len(counts["positive"][0]), rounds, seed)
    return {f"{kind}_recall": _ratio_interval(per_real, per_hit, picks) for kind, (per_real, per_hit) in counts.items()}


def _ratio_interval(per_real: np.ndarray, per_hit: np.ndarray, picks: np.ndarray) -> list[float] | None:
    """95% interval of sum(hits) / sum(real) over the resampled state sets `picks` (rounds, states), rounded to
    3 decimals; draws without a real event are left out, None when no draw has one."""
    den = per_real[picks].sum(axis=1)
    if not den.any():
        return None
    boot = np.where(den > 0, per_hit[picks].sum(axis=1) / np.maximum(den, 1), np.nan)
    return [round(float(q), 3) for q in np.nanpercentile(boot, [2.5, 97.5])]


def state_recall_interval(real: np.ndarray, hits: np.ndarray, groups: np.ndarray, seed: int = 0,
                          rounds: int = 1000) -> list[float] | None:
    """`recall_intervals` for any one kind of event: real events and hits (rows, H) bool, `groups` (rows,) each
    row's state; the 95% bootstrap interval over states of the recall."""
    _, row_state = np.unique(groups, return_inverse=True)
    per_real = np.bincount(row_state, real.sum(axis=1).astype(float))  # (states,)
    per_hit = np.bincount(row_state, hits.sum(axis=1).astype(float), len(per_real))
    return _ratio_interval(per_real, per_hit, _resampled_states(len(per_real), rounds, seed))


def paired_difference(base: dict, other: dict, rounds: int = 1000, seed: int = 0) -> dict[str, dict]:
    """Per kind, from two predictors' `state_counts` on the same rows: both recalls, `recall(other) -
    recall(base)` and its 95% paired bootstrap interval (both recalls recomputed on the same resampled states);
    only `{"real": 0}` for a kind without real events. Raises ValueError when the two were not scored against
    the same real events."""
    picks = _resampled_states(len(next(iter(base.values()))[0]), rounds, seed)
    out = {}
    for name in base:
        (real_b, hit_b), (real_o, hit_o) = base[name], other[name]
        if not np.array_equal(real_b, real_o):
            raise ValueError(f"{name}: the two predictors were not scored against the same reference events")
        total = real_b.sum()
        if total == 0:
            out[name] = {"real": 0}
            continue
        den = real_b[picks].sum(axis=1)
        diff = (hit_o[picks].sum(axis=1) - hit_b[picks].sum(axis=1)) / np.maximum(den, 1)
        out[name] = {"real": int(total), "base_recall": round(float(hit_b.sum() / total), 3),
                     "recall": round(float(hit_o.sum() / total), 3),
                     "difference": round(float((hit_o.sum() - hit_b.sum()) / total), 3),
                     "interval": [round(float(q), 3) for q in np.percentile(diff, [2.5, 97.5])]}
    return out
