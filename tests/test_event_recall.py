"""Event recall per state (`deltasim.eval.event_recall`) on constructed cases whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from deltasim.eval.event_recall import (
    event_hits,
    paired_difference,
    recall_by_step,
    recall_intervals,
    state_counts,
)

H = 6


def reference(rewards: list[list[float]], death_at: list[int | None]) -> dict[str, np.ndarray]:
    """Reference rows: rewards (S, H), a death at the given step (or none), valid up to and including it."""
    r = np.asarray(rewards, dtype=np.float32)
    terminated = np.zeros(r.shape, bool)
    valid = np.ones(r.shape, bool)
    for i, t in enumerate(death_at):
        if t is not None:
            terminated[i, t] = True
            valid[i, t + 1:] = False
    return {"rewards": r, "terminated": terminated, "valid": valid}


def ends(at: list[int | None]) -> np.ndarray:
    """Predictor ends (S, H): an end at the given step of each row (or none)."""
    out = np.zeros((len(at), H), bool)
    for i, t in enumerate(at):
        if t is not None:
            out[i, t] = True
    return out


def test_event_hits_same_step_same_sign_and_deaths_within_one_step() -> None:
    ref = reference([[0, 1, 0, -0.5, 0, 0],   # +1 at 1, -0.5 at 3, no death
                     [0, 0, 1, 0, 0, 0],      # +1 at 2, death at 3
                     [0, 0, 0, 0, 0, 1]],     # dies at 1: the +1 at step 5 is after its end, not an event
                    [None, 3, 1])
    imagined = np.array([[0, 1, 0, 0, -0.5, 0],     # positive hit; negative one step late: missed
                         [0, 0, -1, 0, 0, 0],       # wrong sign: missed
                         [0, 0, 0, 0, 0, 0.04]], np.float32)  # below the event threshold anyway
    events = event_hits(imagined, ends([None, 2, 4]), ref)
    real, hit = events["positive"]
    assert real.sum() == 2 and hit.sum() == 1 and hit[0, 1]
    real, hit = events["negative"]
    assert real.sum() == 1 and hit.sum() == 0
    dies, at, found = events["termination"]
    assert dies.tolist() == [False, True, True]
    assert at[1:].tolist() == [3, 1]
    assert found.tolist() == [False, True, False]  # 2 is within one step of 3; 4 is not within one of 1

    by_step = recall_by_step(events)
    assert by_step["positive"]["real"] == [0, 1, 1, 0, 0, 0]
    assert by_step["positive"]["hits"] == [0, 1, 0, 0, 0, 0]
    assert by_step["termination"]["real"] == [0, 1, 0, 1, 0, 0]
    assert by_step["termination"]["hits"] == [0, 0, 0, 1, 0, 0]


def test_deaths_count_at_the_real_step_or_one_early_never_after_the_reference_end() -> None:
    ref = reference([[0] * H], [3])
    found = {t: bool(event_hits(np.zeros((1, H)), ends([t]), ref)["termination"][2][0]) for t in range(H)}
    assert found == {0: False, 1: False, 2: True, 3: True, 4: False, 5: False}


def two_states(hit_rows: list[bool]) -> tuple[dict, np.ndarray]:
    """Four rows (two copies of each of two states), one real +1 per row, hit where `hit_rows` says."""
    ref = reference([[1, 0, 0, 0, 0, 0]] * 4, [None] * 4)
    imagined = np.zeros((4, H), np.float32)
    imagined[np.asarray(hit_rows), 0] = 1.0
    return event_hits(imagined, ends([None] * 4), ref), np.array([7, 7, 3, 3])


def test_state_counts_sum_each_states_copies() -> None:
    events, groups = two_states([True, True, False, True])
    real, hits = state_counts(events, groups)["positive"]
    assert real.tolist() == [2.0, 2.0]   # states in np.unique order: 3, then 7
    assert hits.tolist() == [1.0, 2.0]
    assert state_counts(events, groups)["termination"][0].tolist() == [0.0, 0.0]


def test_recall_intervals_collapse_when_states_agree_and_cover_the_recall_otherwise() -> None:
    events, groups = two_states([True, False, True, False])  # both states recall exactly 1/2
    intervals = recall_intervals(events, groups, seed=0)
    assert intervals["positive_recall"] == [0.5, 0.5]
    assert intervals["negative_recall"] is None and intervals["termination_recall"] is None
    events, groups = two_states([True, True, False, False])  # recall 1 and 0: resampling spreads it
    low, high = recall_intervals(events, groups, seed=0)["positive_recall"]
    assert low == 0.0 and high == 1.0


def test_paired_difference_of_identical_and_of_better_predictors() -> None:
    base = state_counts(*two_states([True, False, False, False]))
    same = paired_difference(base, base)
    assert same["positive"]["difference"] == 0.0 and same["positive"]["interval"] == [0.0, 0.0]
    better = paired_difference(base, state_counts(*two_states([True, True, True, False])))
    assert better["positive"]["base_recall"] == 0.25 and better["positive"]["recall"] == 0.75
    assert better["positive"]["difference"] == 0.5
    low, high = better["positive"]["interval"]
    assert 0.0 < low <= 0.5 <= high  # better on every resampled set of states


def test_paired_difference_refuses_different_reference_events() -> None:
    base = {"positive": (np.array([1.0, 2.0]), np.array([1.0, 0.0]))}
    other = {"positive": (np.array([1.0, 1.0]), np.array([1.0, 0.0]))}
    with pytest.raises(ValueError, match="same reference events"):
        paired_difference(base, other)
    empty = {"positive": (np.zeros(2), np.zeros(2))}
    assert paired_difference(empty, empty) == {"positive": {"real": 0}}
