"""The Crafter score formula, checked against the committed random-agent baseline."""

import json
import math
from pathlib import Path

import crafter.constants
import numpy as np
import pytest

from deltasim.eval.crafter_score import (
    ACHIEVEMENTS,
    crafter_score,
    paired_score_difference,
    posterior_rates,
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
    low, high = score_interval(episodes, rounds=4000, seed=1, method="bootstrap")
    assert f(45.1 - 0.8) < low < f(45.1 + 0.8) and f(54.9 - 0.8) < high < f(54.9 + 0.8)
    assert low < summarize([0.0] * 400, [1] * 400, episodes).crafter_score_percent < high
    same = [{"collect_wood": 1, "place_table": 2}] * 50  # no episode-to-episode variation: no width
    assert score_interval(same, method="bootstrap")[0] == pytest.approx(score_interval(same, method="bootstrap")[1])
    quarter_data = episodes[:100]  # a quarter of the episodes: about twice as wide
    ratio = (lambda lo, hi: hi - lo)(*score_interval(quarter_data, rounds=4000, method="bootstrap")) / (high - low)
    assert 1.6 < ratio < 2.4
    with pytest.raises(ValueError, match="zero episodes"):
        score_interval([])


def test_posterior_rates_are_beta_posteriors_that_keep_episodes_together():
    # 3 of 60 episodes unlock wood and table together, none unlocks anything else: each rate must be
    # Beta(k + a, n - k + a) (mean (k + a) / (n + 2a), variance mean (1 - mean) / (n + 2a + 1)), and wood and
    # table, unlocked in the same episodes, must move together while a never-seen rate moves on its own.
    n, a = 60, 0.1
    unlocked = np.zeros((n, 22))
    wood, table, diamond = (ACHIEVEMENTS.index(x) for x in ("collect_wood", "place_table", "collect_diamond"))
    unlocked[:3, [wood, table]] = 1
    rng = np.random.default_rng(0)
    rates = posterior_rates(unlocked, rng.standard_exponential((200_000, n)), rng, prior=a) / 100.0  # (R, 22)
    for k, column in ((3, wood), (0, diamond)):
        mean = (k + a) / (n + 2 * a)
        assert rates[:, column].mean() == pytest.approx(mean, rel=0.02)
        assert rates[:, column].var() == pytest.approx(mean * (1 - mean) / (n + 2 * a + 1), rel=0.05)
    assert (rates[:, diamond] > 0).all()  # never seen, never certain
    assert np.corrcoef(rates[:, wood], rates[:, table])[0, 1] > 0.9
    assert abs(np.corrcoef(rates[:, wood], rates[:, diamond])[0, 1]) < 0.05


def test_the_bayes_interval_knows_a_never_seen_achievement_may_happen():
    # No episode unlocks anything: the bootstrap calls the score certainly 0; under the Beta(a, a) prior each
    # rate is Beta(a, n + a), so the interval must match the score of 22 such draws (sampled here directly).
    n, a = 288, 0.1
    nothing = [{}] * n
    assert score_interval(nothing, method="bootstrap") == (0.0, 0.0)
    low, high = score_interval(nothing, rounds=20_000, seed=2, prior=a)
    draws = 100.0 * np.random.default_rng(3).beta(a, n + a, size=(20_000, 22))
    direct = np.percentile(np.exp(np.log1p(draws).mean(axis=1)) - 1.0, [2.5, 97.5])
    assert low == pytest.approx(direct[0], abs=0.002) and high == pytest.approx(direct[1], rel=0.05)
    assert 0.0 <= low < high
    # Achievements that always go together swing the score together: far wider than the same rates apart.
    together = [dict.fromkeys(ACHIEVEMENTS, 1) if i % 2 == 0 else {} for i in range(200)]
    apart = [dict.fromkeys(ACHIEVEMENTS[i % 2::2], 1) for i in range(200)]
    width = [(lambda lo, hi: hi - lo)(*score_interval(eps, rounds=4000)) for eps in (together, apart)]
    assert width[0] > 5 * width[1]
    with pytest.raises(ValueError, match="method"):
        score_interval(nothing, method="jackknife")
    with pytest.raises(ValueError, match="prior"):
        score_interval(nothing, prior=0.0)


def test_paired_difference_cancels_what_the_worlds_share():
    # Wood can be had in every other world, and both agents take it there; the second agent also wakes up in
    # every world. The point difference is the two scores' difference; resampled in pairs, the shared wood
    # spread cancels, so the interval is far narrower than the two agents' own intervals combined.
    first = [{"collect_wood": int(i % 2 == 0)} for i in range(400)]
    second = [{**ep, "wake_up": 1} for ep in first]

    def score(eps):
        return summarize([0.0] * len(eps), [1] * len(eps), eps).crafter_score_percent

    point, low, high = paired_score_difference(first, second, rounds=4000, seed=1, method="bootstrap")
    assert point == pytest.approx(score(second) - score(first)) and low < point < high and low > 0
    width_first = (lambda lo, hi: hi - lo)(*score_interval(first, rounds=4000, method="bootstrap"))
    width_second = (lambda lo, hi: hi - lo)(*score_interval(second, rounds=4000, method="bootstrap"))
    assert high - low < 0.5 * math.hypot(width_first, width_second)
    assert paired_score_difference(first, first, method="bootstrap") == (0.0, 0.0, 0.0)
    # Under the prior the 20 achievements neither agent unlocks are uncertain for each agent on its own: the
    # same episodes twice differ by 0 at the point, with an interval around it.
    same, low, high = paired_score_difference(first, first, rounds=4000)
    assert same == 0.0 and low < 0.0 < high
    point, low, high = paired_score_difference(first, second, rounds=4000, seed=1)
    assert low < point < high and low > 0  # waking up in every world still shows
    with pytest.raises(ValueError, match="equal, non-empty"):
        paired_score_difference(first, second[:-1])


def test_groups_make_the_interval_one_over_groups():
    # Each world played four times with the same outcome: resampled as groups, the 400 episodes are the 100
    # worlds (the same interval as the 100 episodes alone, same draws); as episodes, they look like 400 and the
    # interval is about half as wide.
    worlds = [{"wake_up": int(i % 2 == 0), "collect_wood": int(i % 3 == 0)} for i in range(100)]
    four = [ep for ep in worlds for _ in range(4)]
    groups = [i for i in range(100) for _ in range(4)]
    alone = score_interval(worlds, rounds=4000, seed=1, method="bootstrap")
    assert score_interval(four, rounds=4000, seed=1, method="bootstrap", groups=groups) == pytest.approx(alone)
    for method in ("bootstrap", "bayes"):  # every achievement seen, so the prior's own spread is small
        seen = [{**ep, **dict.fromkeys(ACHIEVEMENTS[2:], int(i // 4 % 3 == 1))} for i, ep in enumerate(four)]
        width = [(lambda lo, hi: hi - lo)(*score_interval(seen, rounds=4000, seed=1, method=method, groups=g))
                 for g in (groups, None)]
        assert 1.6 < width[0] / width[1] < 2.4, method
    with pytest.raises(ValueError, match="groups"):
        score_interval(four, groups=groups[:-1])
