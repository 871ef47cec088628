"""The Crafter score formula, checked against the committed random-agent baseline."""

import json
import math
from pathlib import Path

import crafter.constants
import pytest

from deltasim.eval.crafter_score import (
    ACHIEVEMENTS,
    crafter_score,
    paired_score_difference,
    score_interval,
    summarize,
)

BASELINE = Path(__file__).resolve().parents[1] / "benchmarks" / "baselines" / "crafter_random_1000.json"


def _baseline() -> dict:
    return json.loads(BASELINE.read_text())


def test_achievement_list_matches_crafter():
    assert ACHIEVEMENTS == tuple(sorted(crafter.constants.achievements))


def test_score_formula_hand_values():
    assert crafter_score([0.0] * 22) == pytest.approx(0.0)
    assert crafter_score([100.0] * 22) == pytest.approx(100.0)
    # One achievement at 100 %, the rest 0: exp(ln(101)/22) - 1.
    rates = [0.0] * 21 + [100.0]
    assert crafter_score(rates) == pytest.approx(math.exp(math.log(101) / 22) - 1)


def test_score_rejects_bad_input():
    with pytest.raises(ValueError, match="22"):
        crafter_score([1.0] * 21)
    with pytest.raises(ValueError, match="missing"):
        crafter_score({"wake_up": 50.0})
    with pytest.raises(ValueError, match="percentages"):
        crafter_score([150.0] * 22)


def test_summary_recomputes_random_baseline():
    data = _baseline()
    episodes = data["episodes"]
    summary = summarize(
        [e["return_"] for e in episodes],
        [e["length"] for e in episodes],
        [e["achievements_count"] for e in episodes],
    )
    expected = data["summary"]
    assert summary.n_episodes == expected["n_episodes"]
    assert summary.mean_return == pytest.approx(expected["mean_return"])
    assert summary.std_return == pytest.approx(expected["std_return"])
    assert summary.mean_length == pytest.approx(expected["mean_length"])
    assert summary.std_length == pytest.approx(expected["std_length"])
    for name in ACHIEVEMENTS:
        assert summary.success_rates_percent[name] == pytest.approx(expected["success_rates_percent"][name])
    assert summary.crafter_score_percent == pytest.approx(expected["crafter_score_percent"], rel=1e-9)
    assert "Crafter score" in summary.format()


def test_summary_counts_unlocks_not_counts():
    # An achievement unlocked 5 times in one episode counts once.
    summary = summarize([1.0, 0.0], [10, 20], [{"wake_up": 5}, {}])
    assert summary.success_rates_percent["wake_up"] == pytest.approx(50.0)
    with pytest.raises(ValueError, match="unknown"):
        summarize([1.0], [1], [{"fly": 1}])


def test_score_interval_on_a_case_with_a_known_answer():
    # One achievement unlocked in half of 400 episodes: the bootstrap rate is Binomial(400, 0.5) / 400, whose
    # 2.5% / 97.5% quantiles are 50 -/+ 1.96 * 2.5 percent, so the score interval is f(45.1)..f(54.9).
    def f(percent: float) -> float:
        return math.exp(math.log1p(percent) / 22) - 1

    episodes = [{"wake_up": int(i % 2 == 0)} for i in range(400)]
    low, high = score_interval(episodes, rounds=4000, seed=1)
    assert f(45.1 - 0.8) < low < f(45.1 + 0.8) and f(54.9 - 0.8) < high < f(54.9 + 0.8)
    assert low < summarize([0.0] * 400, [1] * 400, episodes).crafter_score_percent < high
    same = [{"collect_wood": 1, "place_table": 2}] * 50  # no episode-to-episode variation: no width
    assert score_interval(same)[0] == pytest.approx(score_interval(same)[1])
    quarter_data = episodes[:100]  # a quarter of the episodes: about twice as wide
    ratio = (lambda lo, hi: hi - lo)(*score_interval(quarter_data, rounds=4000)) / (high - low)
    assert 1.6 < ratio < 2.4
    with pytest.raises(ValueError, match="zero episodes"):
        score_interval([])


def test_paired_difference_cancels_what_the_worlds_share():
    # Wood can be had in every other world, and both agents take it there; the second agent also wakes up in
    # every world. The point difference is the two scores' difference; resampled in pairs, the shared wood
    # spread cancels, so the interval is far narrower than the two agents' own intervals combined.
    first = [{"collect_wood": int(i % 2 == 0)} for i in range(400)]
    second = [{**ep, "wake_up": 1} for ep in first]

    def score(eps):
        return summarize([0.0] * len(eps), [1] * len(eps), eps).crafter_score_percent

    point, low, high = paired_score_difference(first, second, rounds=4000, seed=1)
    assert point == pytest.approx(score(second) - score(first)) and low < point < high and low > 0
    width_first = (lambda lo, hi: hi - lo)(*score_interval(first, rounds=4000))
    width_second = (lambda lo, hi: hi - lo)(*score_interval(second, rounds=4000))
    assert high - low < 0.5 * math.hypot(width_first, width_second)
    assert paired_score_difference(first, first) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="equal, non-empty"):
        paired_score_difference(first, second[:-1])
