"""Acting policies for data collection: a batched callable `policy(obs) -> actions`.

A policy takes a batch of observations uint8 `(N, H, W, C)` and returns int64 actions `(N,)`. It may
define `reset(env_indices)`, which the collector calls when those envs start a new episode (and for
all envs at the start of each `collect()` call), so recurrent policies can clear their state, and
`observe_infos(infos)`, which the collector and the real evaluation call with the env's info dict of the
observations the policy acts on next.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    """A batched policy: uint8 observations `(N, H, W, C)` -> int64 actions `(N,)`."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions for a batch of observations."""
        ...


def reset_policy(policy: Policy, env_indices: Sequence[int] | np.ndarray) -> None:
    """Call `policy.reset(env_indices)` if the policy has a reset hook."""
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset(np.asarray(env_indices, dtype=np.int64))


def observe_infos(policy: Policy, infos: dict) -> None:
    """Call `policy.observe_infos(infos)` if the policy has that hook: the vector env's info dict of the
    observations it acts on next (after a reset and after every step; e.g. the achievements unlocked so far,
    `infos["achievements_vector"]` (N, A), which an actor-critic may read)."""
    observe = getattr(policy, "observe_infos", None)
    if callable(observe):
        observe(infos)


class RandomPolicy:
    """Uniformly random actions, each env drawing independently from one seeded generator."""

    def __init__(self, n_actions: int, seed: int | None = None) -> None:
        if n_actions <= 0:
            raise ValueError(f"RandomPolicy: n_actions must be positive, got {n_actions}")
        self.n_actions = n_actions
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """One uniform action per observation in the batch."""
        return self.rng.integers(0, self.n_actions, size=len(obs), dtype=np.int64)  # (N,)

    def reset(self, env_indices: np.ndarray) -> None:
        """Stateless: nothing to reset."""


class EpsilonGreedy:
    """Follow `policy`, but each env independently takes a uniform random action with probability epsilon.

    Every env flips its own coin every step (one coin for the whole batch would make all envs explore
    at the same steps). `epsilon` is a float or a per-env array `(N,)` in [0, 1]. The wrapped policy is
    called on every step, even for envs that explore, so a recurrent policy sees every frame.
    `last_explore` holds the previous call's coin flips, bool `(N,)`.
    """

    def __init__(
        self,
        policy: Policy,
        epsilon: float | Sequence[float] | np.ndarray,
        n_actions: int,
        seed: int | None = None,
    ) -> None:
        eps = np.asarray(epsilon, dtype=np.float64)
        if eps.ndim > 1 or np.any(eps < 0) or np.any(eps > 1) or np.any(np.isnan(eps)):
            raise ValueError(
                f"EpsilonGreedy: epsilon must be a float or 1-D array in [0, 1], got {epsilon!r}"
            )
        if n_actions <= 0:
            raise ValueError(f"EpsilonGreedy: n_actions must be positive, got {n_actions}")
        self.policy = policy
        self.epsilon = eps
        self.n_actions = n_actions
        self.rng = np.random.default_rng(seed)
        self.last_explore: np.ndarray | None = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The wrapped policy's actions, replaced per env by a random action with probability epsilon."""
        n = len(obs)
        if self.epsilon.ndim == 1 and self.epsilon.shape != (n,):
            raise ValueError(
                f"EpsilonGreedy: per-env epsilon has shape {self.epsilon.shape}, batch has {n} envs"
            )
        greedy = np.asarray(self.policy(obs), dtype=np.int64)  # (N,)
        if greedy.shape != (n,):
            raise ValueError(f"EpsilonGreedy: wrapped policy returned shape {greedy.shape}, expected ({n},)")
        explore = self.rng.random(n) < self.epsilon  # (N,) one coin per env
        random_actions = self.rng.integers(0, self.n_actions, size=n, dtype=np.int64)  # (N,)
        self.last_explore = explore
        return np.where(explore, random_actions, greedy)

    def reset(self, env_indices: np.ndarray) -> None:
        """Forward to the wrapped policy's reset hook, if any."""
        reset_policy(self.policy, env_indices)

    def observe_infos(self, infos: dict) -> None:
        """Forward to the wrapped policy's `observe_infos` hook, if any."""
        observe_infos(self.policy, infos)


class RandomBursts:
    """Follow `policy`, but each env now and then plays a *burst* of `length` uniform random actions.

    While following the policy, each env starts a burst with probability `rate` per step (its own coin); a
    burst then replaces the policy's next `length` actions by uniform random ones. Bursts explore from the
    states the policy reaches, where single random actions (`EpsilonGreedy`) rarely string together a new
    behaviour (`benchmarks/option_pay.py`: 30 random steps from the shipped Crafter agent's states place a
    first table about 5 times per 100). Over a long episode a share `rate * length / (rate * length + 1 -
    rate)` of the actions is random (`random_share`). A new episode ends that env's burst. The wrapped
    policy is called on every step, so a recurrent policy sees every frame. `last_explore` holds the
    previous call's random rows, bool `(N,)`.
    """

    def __init__(self, policy: Policy, rate: float, length: int, n_actions: int, seed: int | None = None) -> None:
        if not 0.0 <= rate <= 1.0:
            raise ValueError(f"RandomBursts: rate must be in [0, 1], got {rate}")
        if length <= 0:
            raise ValueError(f"RandomBursts: length must be positive, got {length}")
        if n_actions <= 0:
            raise ValueError(f"RandomBursts: n_actions must be positive, got {n_actions}")
        self.policy = policy
        self.rate = float(rate)
        self.length = int(length)
        self.n_actions = n_actions
        self.rng = np.random.default_rng(seed)
        self.remaining: np.ndarray | None = None  # (N,) random steps left in each env's burst
        self.last_explore: np.ndarray | None = None

    @property
    def random_share(self) -> float:
        """Expected share of random actions over a long episode."""
        return self.rate * self.length / (self.rate * self.length + 1.0 - self.rate)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The wrapped policy's actions, replaced by random ones in the envs that are in a burst."""
        n = len(obs)
        if self.remaining is None or self.remaining.shape != (n,):
            self.remaining = np.zeros(n, dtype=np.int64)
        greedy = np.asarray(self.policy(obs), dtype=np.int64)  # (N,)
        if greedy.shape != (n,):
            raise ValueError(f"RandomBursts: wrapped policy returned shape {greedy.shape}, expected ({n},)")
        start = (self.remaining == 0) & (self.rng.random(n) < self.rate)  # (N,) one coin per idle env
        self.remaining[start] = self.length
        explore = self.remaining > 0  # (N,)
        self.remaining[explore] -= 1
        random_actions = self.rng.integers(0, self.n_actions, size=n, dtype=np.int64)  # (N,)
        self.last_explore = explore
        return np.where(explore, random_actions, greedy)

    def reset(self, env_indices: np.ndarray) -> None:
        """End the bursts of the envs that start a new episode; forward to the wrapped policy's reset hook."""
        if self.remaining is not None:
            self.remaining[np.asarray(env_indices, dtype=np.int64)] = 0
        reset_policy(self.policy, env_indices)

    def observe_infos(self, infos: dict) -> None:
        """Forward to the wrapped policy's `observe_infos` hook, if any."""
        observe_infos(self.policy, infos)
