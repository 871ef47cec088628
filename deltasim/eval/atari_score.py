"""Human-normalised scores (HNS) on the 26 Atari 100k games and their aggregates over games.

HNS = (score - random) / (human - random). The random-agent and human scores are the standard tables of
the Atari literature: they originate from Mnih et al. 2015 ("Human-level control through deep
reinforcement learning", Nature; random and professional-human-tester scores under the no-op-starts
protocol) and are tabulated for all 57 games in Badia et al. 2020 ("Agent57: Outperforming the Atari
human benchmark", ICML, appendix); the same numbers are used by SimPLe, IRIS, DreamerV3 and rliable
for Atari 100k. Check: IRIS's published Table 1 scores (Micheli et al. 2023) give mean HNS 1.046,
median 0.289 and 10 superhuman games with these tables (tests/test_atari_score.py).

Aggregates follow rliable (Agarwal et al. 2021): the mean and median are over the games' run-averaged
HNS; the IQM is the 25%-trimmed mean of all (run, game) HNS values (`scipy.stats.trim_mean(x, 0.25)`
over the flattened runs x games matrix: `int(0.25 * n)` values cut from each end). Published IQMs
are computed over per-run scores (IRIS's 5 runs per game give its published IQM 0.501, checked in the
tests); one averaged score per game gives a different IQM (0.543 for IRIS's Table 1), so compare
IQMs only at equal numbers of runs.

`AtariSummary` (built by `summarize_atari`) is the Atari counterpart of `deltasim.eval.crafter_score`'s
`CrafterSummary`: mean episode returns and lengths plus the mean score and HNS of the games that ended.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

RANDOM_SCORES: dict[str, float] = {
    "Alien": 227.8, "Amidar": 5.8, "Assault": 222.4, "Asterix": 210.0, "BankHeist": 14.2,
    "BattleZone": 2360.0, "Boxing": 0.1, "Breakout": 1.7, "ChopperCommand": 811.0, "CrazyClimber": 10780.5,
    "DemonAttack": 152.1, "Freeway": 0.0, "Frostbite": 65.2, "Gopher": 257.6, "Hero": 1027.0,
    "Jamesbond": 29.0, "Kangaroo": 52.0, "Krull": 1598.0, "KungFuMaster": 258.5, "MsPacman": 307.3,
    "Pong": -20.7, "PrivateEye": 24.9, "Qbert": 163.9, "RoadRunner": 11.5, "Seaquest": 68.4,
    "UpNDown": 533.4,
}  # fmt: skip
"""Uniform-random-policy score per Atari 100k game (Mnih et al. 2015; Badia et al. 2020)."""

HUMAN_SCORES: dict[str, float] = {
    "Alien": 7127.7, "Amidar": 1719.5, "Assault": 742.0, "Asterix": 8503.3, "BankHeist": 753.1,
    "BattleZone": 37187.5, "Boxing": 12.1, "Breakout": 30.5, "ChopperCommand": 7387.8, "CrazyClimber": 35829.4,
    "DemonAttack": 1971.0, "Freeway": 29.6, "Frostbite": 4334.7, "Gopher": 2412.5, "Hero": 30826.4,
    "Jamesbond": 302.8, "Kangaroo": 3035.0, "Krull": 2665.5, "KungFuMaster": 22736.3, "MsPacman": 6951.6,
    "Pong": 14.6, "PrivateEye": 69571.3, "Qbert": 13455.0, "RoadRunner": 7845.0, "Seaquest": 42054.7,
    "UpNDown": 11693.2,
}  # fmt: skip
"""Human score per Atari 100k game (Mnih et al. 2015; Badia et al. 2020)."""

ATARI_100K_GAMES: tuple[str, ...] = tuple(RANDOM_SCORES)
"""The 26 games (same order as `deltasim.envs.atari.ATARI_100K_GAMES`; kept here so that scoring does
not import ale-py)."""


def _game(game: str) -> str:
    if game not in RANDOM_SCORES:
        raise ValueError(
            f"no random/human scores for game {game!r}; known games: {', '.join(ATARI_100K_GAMES)}"
        )
    return game


def atari_game(env_id: str) -> str | None:
    """The Atari 100k game of an `atari:<Game>` env id (case-insensitive), or None for another env."""
    family, _, variant = env_id.partition(":")
    if family != "atari":
        return None
    by_lower = {g.lower(): g for g in ATARI_100K_GAMES}
    if variant.lower() not in by_lower:
        raise ValueError(f"env id {env_id!r}: unknown Atari 100k game; known: {', '.join(ATARI_100K_GAMES)}")
    return by_lower[variant.lower()]


def hns(game: str, score: float | Sequence[float] | np.ndarray) -> float | np.ndarray:
    """Human-normalised score of `score` (a float, or an array of e.g. per-run scores) on `game`."""
    game = _game(game)
    random, human = RANDOM_SCORES[game], HUMAN_SCORES[game]
    if np.isscalar(score):
        return (float(score) - random) / (human - random)
    return (np.asarray(score, dtype=np.float64) - random) / (human - random)


def trimmed_mean(values: Sequence[float] | np.ndarray, proportion: float = 0.25) -> float:
    """Mean after cutting `int(proportion * n)` values from each end of the sorted values
    (`scipy.stats.trim_mean` semantics; proportion 0.25 gives the interquartile mean)."""
    x = np.sort(np.asarray(values, dtype=np.float64).ravel())
    if x.size == 0:
        raise ValueError("trimmed_mean of no values")
    if not 0.0 <= proportion < 0.5:
        raise ValueError(f"trimmed_mean: proportion must be in [0, 0.5), got {proportion}")
    cut = int(proportion * x.size)
    return float(x[cut : x.size - cut].mean())


@dataclass
class HnsAggregates:
    """HNS aggregates over games (rliable conventions, see the module docstring)."""

    mean: float
    median: float
    iqm: float
    superhuman: int  # games whose run-averaged HNS >= 1
    num_games: int
    num_runs: int
    per_game: dict[str, float]  # run-averaged HNS per game

    def as_dict(self) -> dict[str, object]:
        """Plain dict (for JSON / logging)."""
        return asdict(self)


def aggregate_hns(
    scores: Mapping[str, float | Sequence[float] | np.ndarray], require_all_games: bool = True
) -> HnsAggregates:
    """Aggregates of the HNS of `scores` (game -> raw score, or game -> per-run raw scores).

    Every game must have the same number of runs (rliable's runs x games matrix). With
    `require_all_games` (default) all 26 Atari 100k games must be present, so that a partial table
    cannot be mistaken for an Atari 100k result.
    """
    if not scores:
        raise ValueError("aggregate_hns: no scores")
    for game in scores:
        _game(game)
    missing = [g for g in ATARI_100K_GAMES if g not in scores]
    if require_all_games and missing:
        raise ValueError(f"aggregate_hns: scores missing for games {missing} (pass require_all_games=False)")
    games = [g for g in ATARI_100K_GAMES if g in scores]
    per_run = {g: np.atleast_1d(hns(g, scores[g])) for g in games}  # game -> (R,)
    runs = {g: v.size for g, v in per_run.items()}
    if len(set(runs.values())) != 1 or 0 in runs.values():
        raise ValueError(f"aggregate_hns: every game needs the same (non-zero) number of runs, got {runs}")
    matrix = np.stack([per_run[g] for g in games], axis=1)  # (R, G)
    per_game = matrix.mean(axis=0)  # (G,)
    return HnsAggregates(
        mean=float(per_game.mean()),
        median=float(np.median(per_game)),
        iqm=trimmed_mean(matrix, 0.25),
        superhuman=int((per_game >= 1.0).sum()),
        num_games=len(games),
        num_runs=int(matrix.shape[0]),
        per_game={g: float(v) for g, v in zip(games, per_game, strict=True)},
    )


@dataclass
class AtariSummary:
    """Returns of Atari episodes and scores of Atari games. A game ends at a real game reset (game over
    or time limit); in train mode each life is an episode, so a game's score is the sum of its episodes'
    returns (`EpisodicLife`), and only games ended in the call are scored."""

    game: str
    n_episodes: int
    mean_return: float
    """Mean undiscounted episode return (per life in train mode)."""
    mean_length: float
    """Mean episode length in agent steps."""
    n_games: int
    """Games that ended during the call (their earlier lives' episodes may come from earlier calls)."""
    mean_game_score: float | None
    """Mean score of those games; None if no game ended."""
    human_normalized_score: float | None
    """HNS of `mean_game_score` (`hns`); None if no game ended."""

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict."""
        return asdict(self)

    def format(self) -> str:
        """A human-readable multi-line report."""
        lines = [
            f"episodes: {self.n_episodes} (in train mode one per life: losing a life ends an episode)",
            f"return:   {self.mean_return:.3f} (mean per episode)",
            f"length:   {self.mean_length:.1f}",
        ]
        if self.mean_game_score is None:
            lines.append(
                f"{self.game}: no whole game ended in this call (its {self.n_episodes} episodes are lives of games "
                "still running; a game ends at game over or the time limit): no human-normalised score yet"
            )
        else:
            lines.append(
                f"{self.game}: {self.n_games} games ended, mean score {self.mean_game_score:.2f}, "
                f"human-normalised score {self.human_normalized_score:.3f}"
            )
        return "\n".join(lines)


def summarize_atari(
    game: str, returns: Sequence[float], lengths: Sequence[int], game_scores: Sequence[float]
) -> AtariSummary:
    """Summarise Atari episodes (their returns and lengths) and the games that ended (their scores)."""
    game = _game(game)
    if len(returns) != len(lengths):
        raise ValueError(f"returns and lengths differ in length: {len(returns)}, {len(lengths)}")
    if not returns:
        raise ValueError("cannot summarise zero episodes")
    mean_score = float(np.mean(game_scores)) if len(game_scores) else None
    return AtariSummary(
        game=game,
        n_episodes=len(returns),
        mean_return=float(np.mean(returns)),
        mean_length=float(np.mean(lengths)),
        n_games=len(game_scores),
        mean_game_score=mean_score,
        human_normalized_score=None if mean_score is None else float(hns(game, mean_score)),
    )
