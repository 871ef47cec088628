"""Human-normalised Atari scores: the tables, per-game HNS and the aggregates of a published table."""

from __future__ import annotations

import numpy as np
import pytest

from deltasim.eval.atari_score import (
    ATARI_100K_GAMES,
    HUMAN_SCORES,
    RANDOM_SCORES,
    aggregate_hns,
    hns,
    trimmed_mean,
)

# IRIS (Micheli et al. 2023), Table 1: Atari 100k mean returns over 5 runs.
IRIS_SCORES = {
    "Alien": 420.0, "Amidar": 143.0, "Assault": 1524.4, "Asterix": 853.6, "BankHeist": 53.1,
    "BattleZone": 13074.0, "Boxing": 70.1, "Breakout": 83.7, "ChopperCommand": 1565.0, "CrazyClimber": 59324.2,
    "DemonAttack": 2034.4, "Freeway": 31.1, "Frostbite": 259.1, "Gopher": 2236.1, "Hero": 7037.4,
    "Jamesbond": 462.7, "Kangaroo": 838.2, "Krull": 6616.4, "KungFuMaster": 21759.8, "MsPacman": 999.1,
    "Pong": 14.6, "PrivateEye": 100.0, "Qbert": 745.7, "RoadRunner": 9614.6, "Seaquest": 661.3,
    "UpNDown": 3546.2,
}  # fmt: skip

# IRIS's 5 per-run final scores per game (published with the IRIS code as results/data/IRIS.json);
# their means are Table 1 above, and rliable's IQM over these 5 x 26 values is the published 0.501.
IRIS_RUNS = {
    "Alien": [368.7, 452.5, 437.2, 331.7, 510], "Amidar": [196.0, 126, 164.9, 162.9, 65.1],
    "Assault": [1481.3, 928.1, 1121.8, 1556.0, 2534.8], "Asterix": [762.5, 1114, 1082, 716.5, 593],
    "BankHeist": [42.2, 48.8, 68.4, 46.4, 59.6], "BattleZone": [16990, 14570, 11300, 10070, 12440],
    "Boxing": [86.2, 49.3, 55.8, 83.5, 75.5], "Breakout": [104.6, 85.6, 69.7, 70.3, 88.1],
    "ChopperCommand": [1150, 1276, 1659, 2162, 1578], "CrazyClimber": [64101, 66127, 62740, 77066, 26587],
    "DemonAttack": [905, 2011.9, 2888.5, 2613.4, 1753], "Freeway": [30.9, 31.5, 30.5, 30.8, 31.6],
    "Frostbite": [274.3, 250.0, 295, 250, 226.3], "Gopher": [2987.2, 2476.8, 3110.4, 1171.4, 1434.8],
    "Hero": [6916.2, 6933.9, 6740.6, 7881.6, 6714.7], "Jamesbond": [487.5, 394, 486, 464, 482],
    "Kangaroo": [2249, 732, 750, 90, 370], "Krull": [6047.4, 7364.8, 4980.6, 6006.3, 8683],
    "KungFuMaster": [7301, 15949, 34406, 14372, 36771], "MsPacman": [1251.6, 941.5, 590.3, 770.8, 1441.1],
    "Pong": [19.3, 18.5, 16.6, 6.2, 12.4], "PrivateEye": [100, 100, 100, 100, 100],
    "Qbert": [853, 575, 790.2, 1027.2, 483.2], "RoadRunner": [11355, 2033, 17106, 7614, 9965],
    "Seaquest": [752.2, 855.8, 691, 386, 621.6], "UpNDown": [3793, 5367.5, 2943.7, 3637.9, 1988.9],
}  # fmt: skip


def test_tables_cover_the_26_games_of_the_env_module():
    from deltasim.envs.atari import ATARI_100K_GAMES as ENV_GAMES

    assert ATARI_100K_GAMES == ENV_GAMES and len(ATARI_100K_GAMES) == 26
    assert set(RANDOM_SCORES) == set(HUMAN_SCORES) == set(ATARI_100K_GAMES)
    assert all(HUMAN_SCORES[g] > RANDOM_SCORES[g] for g in ATARI_100K_GAMES)
    assert (RANDOM_SCORES["Alien"], HUMAN_SCORES["Alien"]) == (227.8, 7127.7)
    assert (RANDOM_SCORES["Breakout"], HUMAN_SCORES["Breakout"]) == (1.7, 30.5)
    assert (RANDOM_SCORES["Pong"], HUMAN_SCORES["Pong"]) == (-20.7, 14.6)


def test_per_game_hns():
    assert hns("Breakout", 1.7) == pytest.approx(0.0)
    assert hns("Breakout", 30.5) == pytest.approx(1.0)
    assert hns("Pong", 14.6) == pytest.approx(1.0)
    assert hns("Pong", -20.7) == pytest.approx(0.0)
    assert hns("Breakout", 83.7) == pytest.approx((83.7 - 1.7) / 28.8)
    assert isinstance(hns("Alien", 420), float)
    np.testing.assert_allclose(hns("Alien", [227.8, 7127.7]), [0.0, 1.0])
    with pytest.raises(ValueError, match="'Tetris'.*Alien.*UpNDown"):
        hns("Tetris", 1.0)


def test_iris_published_table_reproduces_its_published_aggregates():
    agg = aggregate_hns(IRIS_SCORES)
    assert agg.num_games == 26 and agg.num_runs == 1
    assert round(agg.mean, 3) == 1.046
    assert round(agg.median, 3) == 0.289
    assert agg.superhuman == 10
    assert {g for g, v in agg.per_game.items() if v >= 1} == {
        "Assault", "Boxing", "Breakout", "CrazyClimber", "DemonAttack", "Freeway", "Jamesbond", "Krull",
        "Pong", "RoadRunner",
    }  # fmt: skip
    # One averaged score per game: the middle 14 of 26 (6 cut from each end). The published 0.501 is
    # rliable's IQM over IRIS's 5 x 26 per-run scores (next test), not over the 26 means.
    middle = np.sort(list(agg.per_game.values()))[6:20]
    assert agg.iqm == pytest.approx(middle.mean()) and round(agg.iqm, 3) == 0.543
    assert 0.45 < agg.iqm < 0.6
    assert set(agg.as_dict()) >= {"mean", "median", "iqm", "superhuman"}


def test_iris_per_run_scores_reproduce_the_published_iqm():
    assert {g: round(float(np.mean(v)), 1) for g, v in IRIS_RUNS.items()} == IRIS_SCORES
    agg = aggregate_hns(IRIS_RUNS)
    assert agg.num_runs == 5 and agg.superhuman == 10
    assert round(agg.mean, 3) == 1.046 and round(agg.median, 3) == 0.289
    assert round(agg.iqm, 3) == 0.501  # rliable: trim_mean over all 130 (run, game) values


def test_trimmed_mean_has_trim_mean_semantics():
    assert trimmed_mean(np.arange(10), 0.25) == pytest.approx(4.5)  # cut 2 each end: mean(2..7)
    assert trimmed_mean([1.0, 2.0, 3.0, 1000.0], 0.25) == pytest.approx(2.5)
    assert trimmed_mean([5.0, -100.0, 3.0], 0.25) == pytest.approx(-92 / 3)  # int(0.75) = 0 cut
    assert trimmed_mean([[4.0, 1.0], [3.0, 2.0]], 0.0) == pytest.approx(2.5)
    with pytest.raises(ValueError, match="no values"):
        trimmed_mean([])
    with pytest.raises(ValueError, match="proportion"):
        trimmed_mean([1.0], 0.5)


def test_per_run_scores_follow_rliable():
    rng = np.random.default_rng(0)
    runs = {g: IRIS_SCORES[g] * rng.uniform(0.5, 1.5, size=3) for g in ATARI_100K_GAMES}
    agg = aggregate_hns(runs)
    matrix = np.stack([hns(g, runs[g]) for g in ATARI_100K_GAMES], axis=1)  # (3, 26)
    assert agg.num_runs == 3
    assert agg.mean == pytest.approx(matrix.mean())
    assert agg.median == pytest.approx(np.median(matrix.mean(axis=0)))
    flat = np.sort(matrix.ravel())  # 78 values, int(19.5) = 19 cut from each end
    assert agg.iqm == pytest.approx(flat[19:59].mean())
    assert agg.superhuman == int((matrix.mean(axis=0) >= 1).sum())


def test_bad_tables_are_rejected():
    partial = {g: IRIS_SCORES[g] for g in ("Pong", "Breakout")}
    with pytest.raises(ValueError, match="missing for games.*Alien"):
        aggregate_hns(partial)
    agg = aggregate_hns(partial, require_all_games=False)
    assert agg.num_games == 2 and agg.mean == pytest.approx((1.0 + hns("Breakout", 83.7)) / 2)
    with pytest.raises(ValueError, match="'Tetris'"):
        aggregate_hns({**IRIS_SCORES, "Tetris": 1.0})
    with pytest.raises(ValueError, match="same .*number of runs"):
        aggregate_hns({**IRIS_SCORES, "Pong": [1.0, 2.0]})
    with pytest.raises(ValueError, match="no scores"):
        aggregate_hns({})


def test_atari_report_explains_lives_without_an_ended_game():
    from deltasim.eval.atari_score import summarize_atari

    text = summarize_atari("Breakout", [1.0, 0.0], [50, 40], []).format()
    assert "one per life" in text and "lives of games still running" in text
    ended = summarize_atari("Breakout", [1.0, 0.0], [50, 40], [3.0]).format()
    assert "1 games ended" in ended and "human-normalised score" in ended
