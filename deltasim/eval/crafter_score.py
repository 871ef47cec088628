"""The Crafter score (Hafner, 2021) and a per-episode summary of returns, lengths and achievements.

s_i is the percentage (0-100) of episodes in which achievement i was unlocked at least once, over all 22
achievements; the score is the geometric mean with a +1% offset: S = exp(mean_i ln(1 + s_i)) - 1.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

ACHIEVEMENTS: tuple[str, ...] = (
    "collect_coal",
    "collect_diamond",
    "collect_drink",
    "collect_iron",
    "collect_sapling",
    "collect_stone",
    "collect_wood",
    "defeat_skeleton",
    "defeat_zombie",
    "eat_cow",
    "eat_plant",
    "make_iron_pickaxe",
    "make_iron_sword",
    "make_stone_pickaxe",
    "make_stone_sword",
    "make_wood_pickaxe",
    "make_wood_sword",
    "place_furnace",
    "place_plant",
    "place_stone",
    "place_table",
    "wake_up",
)
"""The 22 Crafter achievements, sorted by name."""


def crafter_score(success_rates_percent: Mapping[str, float] | Sequence[float] | np.ndarray) -> float:
    """S = exp(mean_i ln(1 + s_i)) - 1 over all 22 achievements, s_i in percent; returns percent.

    A mapping must name every achievement (a missing one would silently raise the score).
    """
    if isinstance(success_rates_percent, Mapping):
        missing = [a for a in ACHIEVEMENTS if a not in success_rates_percent]
        if missing:
            raise ValueError(f"success rates missing for achievements {missing}")
        rates = np.array([success_rates_percent[a] for a in ACHIEVEMENTS], dtype=np.float64)
    else:
        rates = np.asarray(success_rates_percent, dtype=np.float64)
        if rates.shape != (len(ACHIEVEMENTS),):
            raise ValueError(f"expected {len(ACHIEVEMENTS)} success rates, got shape {rates.shape}")
    if np.any(rates < 0) or np.any(rates > 100):
        raise ValueError(f"success rates must be percentages in [0, 100], got {rates}")
    return float(np.exp(np.mean(np.log1p(rates))) - 1.0)


@dataclass
class CrafterSummary:
    """Aggregate evaluation of a set of Crafter episodes."""

    n_episodes: int
    """Episodes summarised."""
    mean_return: float
    """Mean undiscounted episode return."""
    std_return: float
    """Population standard deviation of the returns."""
    mean_length: float
    """Mean episode length in env steps."""
    std_length: float
    """Population standard deviation of the lengths."""
    success_rates_percent: dict[str, float]
    """Per achievement, the percentage of episodes in which it was unlocked at least once."""
    crafter_score_percent: float
    """The Crafter score S, in percent."""

    def to_dict(self) -> dict:
        """A JSON-serialisable dict."""
        return asdict(self)

    def format(self) -> str:
        """A human-readable multi-line report."""
        lines = [
            f"episodes: {self.n_episodes}",
            f"return:   {self.mean_return:.3f} +- {self.std_return:.3f}",
            f"length:   {self.mean_length:.1f} +- {self.std_length:.1f}",
            f"Crafter score: {self.crafter_score_percent:.3f} %",
            "success rates (% of episodes):",
        ]
        width = max(len(a) for a in ACHIEVEMENTS)
        lines += [f"  {a:<{width}}  {self.success_rates_percent[a]:6.2f}" for a in ACHIEVEMENTS]
        return "\n".join(lines)


def _unlocked(achievements: Sequence[Mapping[str, int]]) -> np.ndarray:
    """(n, 22) bool: whether each episode unlocked each achievement at least once."""
    return np.array([[ach.get(a, 0) > 0 for a in ACHIEVEMENTS] for ach in achievements])


def summarize(
    returns: Sequence[float], lengths: Sequence[int], achievements: Sequence[Mapping[str, int]]
) -> CrafterSummary:
    """Summarise episodes from their returns, lengths and final cumulative achievement counts."""
    n = len(returns)
    if not (n == len(lengths) == len(achievements)):
        raise ValueError(
            f"returns, lengths and achievements differ in length: {n}, {len(lengths)}, {len(achievements)}"
        )
    if n == 0:
        raise ValueError("cannot summarise zero episodes")
    unknown = {k for ach in achievements for k in ach} - set(ACHIEVEMENTS)
    if unknown:
        raise ValueError(f"unknown achievements {sorted(unknown)}")
    unlocked = _unlocked(achievements)  # (n, 22)
    rates = 100.0 * unlocked.mean(axis=0)
    returns_arr, lengths_arr = np.asarray(returns, np.float64), np.asarray(lengths, np.float64)
    return CrafterSummary(
        n_episodes=n,
        mean_return=float(returns_arr.mean()),
        std_return=float(returns_arr.std()),
        mean_length=float(lengths_arr.mean()),
        std_length=float(lengths_arr.std()),
        success_rates_percent={a: float(r) for a, r in zip(ACHIEVEMENTS, rates, strict=True)},
        crafter_score_percent=crafter_score(rates),
    )


IntervalMethod = Literal["bayes", "bootstrap"]
"""How a score interval resamples: `bayes` (default) draws each achievement's rate from its posterior under a
weak Beta(PRIOR_COUNT, PRIOR_COUNT) prior, episodes weighted together (`posterior_rates`); `bootstrap` resamples
episodes with replacement, which takes an achievement no episode unlocked as certainly never unlocked."""

PRIOR_COUNT = 0.1
"""Pseudo-hits and pseudo-misses per achievement of the `bayes` interval. In `benchmarks/score_interval_coverage.py`
(simulated evaluations of 96 and 288 episodes by agents with measured rates or episodes) its 95% intervals held the
true score in 83-97% of evaluations, against 69-91% for the episode bootstrap (mostly wholly below the truth) and
23-87% for Jeffreys' 0.5 (which credits every never-seen achievement ~0.5 / n and lifts whole intervals above it)."""


def score_interval(
    achievements: Sequence[Mapping[str, int]], rounds: int = 2000, level: float = 0.95, seed: int = 0,
    method: IntervalMethod = "bayes", prior: float = PRIOR_COUNT, groups: Sequence[int] | None = None,
) -> tuple[float, float]:
    """Central `level` interval (percent) of the Crafter score of the agent that played these episodes.

    The score is a nonlinear function of per-achievement rates, so episodes (not achievements) are the unit:
    each round reweights (`bayes`, `posterior_rates` with `prior`) or resamples (`bootstrap`) all episodes together,
    and recomputes every success rate, so achievements that go together (wood, table) keep going together.
    `groups`: one id per episode; episodes of one group (e.g. several runs' episodes in the same world) share
    their weight or are drawn together, so the interval is over groups (None: every episode its own)."""
    if len(achievements) == 0:
        raise ValueError("cannot bootstrap zero episodes")
    _check_bootstrap("score_interval", rounds, level, method, prior)
    unlocked = _unlocked(achievements).astype(np.float64)  # (n, 22)
    if groups is None:
        index = np.arange(len(unlocked))
    elif len(groups) != len(unlocked):
        raise ValueError(f"score_interval: {len(groups)} groups for {len(unlocked)} episodes")
    else:
        index = np.unique(np.asarray(groups), return_inverse=True)[1].reshape(-1)  # (n,) group of each episode
    rng = np.random.default_rng(seed)
    weights = _round_weights(rng, rounds, index, method)  # (R, n)
    return _percentile_interval(_score_of_rates(_round_rates(unlocked, weights, rng, method, prior)), level)


def _round_weights(rng: np.random.Generator, rounds: int, index: np.ndarray, method: str) -> np.ndarray:
    """(R, n) weight of each episode in each round, one draw per group (`index` (n,): the group of each episode):
    `bootstrap` how often its group was drawn among as many draws as groups, `bayes` its group's Exp(1) weight."""
    num_groups = int(index.max()) + 1
    if method == "bootstrap":
        picks = rng.integers(0, num_groups, size=(rounds, num_groups))  # (R, G)
        counts = np.zeros((rounds, num_groups))
        np.add.at(counts, (np.arange(rounds)[:, None], picks), 1.0)
    else:
        counts = rng.standard_exponential((rounds, num_groups))
    return counts[:, index]


def _round_rates(unlocked: np.ndarray, weights: np.ndarray, rng: np.random.Generator, method: str,
                 prior: float) -> np.ndarray:
    """Success rates (percent) of each round: unlocked (n, 22), weights (R, n) -> (R, 22); the weighted rates
    (`bootstrap`) or draws from their posteriors (`bayes`, `posterior_rates`)."""
    if method == "bootstrap":
        return 100.0 * (weights @ unlocked) / weights.sum(axis=1, keepdims=True)
    return posterior_rates(unlocked, weights, rng, prior)


def posterior_rates(unlocked: np.ndarray, weights: np.ndarray, rng: np.random.Generator,
                    prior: float = PRIOR_COUNT) -> np.ndarray:
    """Success rates (percent) drawn from their posterior under a Beta(prior, prior) prior: unlocked (n, 22) 0/1
    and weights (R, n) i.i.d. Exp(1) (a Bayesian bootstrap's Dirichlet(1, ..., 1) before normalisation) -> (R, 22).

    An achievement unlocked in k of n episodes gets hits = weights @ unlocked ~ Gamma(k) and misses ~ Gamma(n - k),
    plus its own Gamma(prior) pseudo-hit a and pseudo-miss b: rate = (hits + a) / (hits + misses + a + b) is then
    exactly Beta(k + prior, n - k + prior), so k = 0 is no longer certain, while the shared episode weights keep
    achievements that go together (wood and table; stone, furnace and placed stone) correlated."""
    hits = weights @ unlocked  # (R, 22)
    total = weights.sum(axis=1, keepdims=True)  # (R, 1)
    prior_hit = rng.standard_gamma(prior, size=hits.shape)  # (R, 22)
    prior_miss = rng.standard_gamma(prior, size=hits.shape)
    return 100.0 * (hits + prior_hit) / (total + prior_hit + prior_miss)


def _check_bootstrap(name: str, rounds: int, level: float, method: str, prior: float) -> None:
    if rounds < 1 or not 0.0 < level < 1.0:
        raise ValueError(f"{name}: need rounds >= 1 and 0 < level < 1, got {rounds}, {level}")
    if method not in ("bayes", "bootstrap") or not prior > 0:
        raise ValueError(f"{name}: method must be 'bayes' or 'bootstrap' and prior > 0, got {method!r}, {prior}")


def _percentile_interval(draws: np.ndarray, level: float) -> tuple[float, float]:
    """The central `level` percentile interval of bootstrap draws (R,)."""
    tail = 100.0 * (1.0 - level) / 2.0
    return float(np.percentile(draws, tail)), float(np.percentile(draws, 100.0 - tail))


def _score_of_rates(rates: np.ndarray) -> np.ndarray:
    """Crafter scores (percent) of rates (R, 22) in percent -> (R,)."""
    return np.exp(np.log1p(rates).mean(axis=1)) - 1.0


def paired_score_difference(
    first: Sequence[Mapping[str, int]], second: Sequence[Mapping[str, int]], rounds: int = 2000,
    level: float = 0.95, seed: int = 0, method: IntervalMethod = "bayes", prior: float = PRIOR_COUNT,
) -> tuple[float, float, float]:
    """Score of `second` minus score of `first` (percentage points) with a central `level` interval, for two
    agents' episodes in the same worlds: `first[i]` and `second[i]` were played in one world, and each round
    weights (or, `bootstrap`, resamples) worlds, both agents' episodes together, so the world-to-world spread they
    share cancels; under `bayes` each agent's rates also carry their own prior draws (`posterior_rates`), so
    two agents that never unlock an achievement are not taken as certainly equal on it."""
    if len(first) != len(second) or len(first) == 0:
        raise ValueError(f"paired_score_difference: need two equal, non-empty lists, got {len(first)}, {len(second)}")
    _check_bootstrap("paired_score_difference", rounds, level, method, prior)
    a, b = _unlocked(first).astype(np.float64), _unlocked(second).astype(np.float64)  # (n, 22)
    rng = np.random.default_rng(seed)
    weights = _round_weights(rng, rounds, np.arange(len(a)), method)  # (R, n), shared by both agents
    draws = (_score_of_rates(_round_rates(b, weights, rng, method, prior))
             - _score_of_rates(_round_rates(a, weights, rng, method, prior)))
    low, high = _percentile_interval(draws, level)
    point = crafter_score(100.0 * b.mean(axis=0)) - crafter_score(100.0 * a.mean(axis=0))
    return point, low, high
