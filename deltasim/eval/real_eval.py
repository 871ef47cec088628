"""Evaluate a policy for K episodes in real test envs: return, length, per-achievement success, Crafter score.

Every env runs a fixed quota of episodes (K split as evenly as possible over the envs), so short episodes are
not over-represented the way "the first K episodes to finish" would be. Nothing is written to a store.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from tqdm.auto import tqdm

from deltasim.data.policies import Policy, observe_infos, reset_policy
from deltasim.eval.crafter_score import ACHIEVEMENTS, CrafterSummary, summarize


@dataclass
class RealEvaluation:
    """The outcome of `evaluate_policy`."""

    summary: CrafterSummary
    """Mean/std return and length, success rate per achievement, Crafter score."""
    returns: list[float] = field(default_factory=list)
    """Undiscounted return of each episode."""
    lengths: list[int] = field(default_factory=list)
    """Length of each episode."""
    achievements: list[dict[str, int]] = field(default_factory=list)
    """Each episode's achievement counts (empty dicts for envs without achievements)."""
    worlds: list[tuple[int, int]] = field(default_factory=list)
    """Each episode's (env index, episode index in that env): with the same `seed`, `num_envs` and
    `num_episodes` two policies play the same worlds under the same keys, so they can be compared paired."""
    steps: int = 0
    """Env steps taken, all envs together (including those of envs that had finished their quota)."""
    seconds: float = 0.0
    """Wall-clock duration."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable: the summary's fields plus the per-episode lists and timing."""
        return {
            **self.summary.to_dict(),
            "returns": self.returns,
            "lengths": self.lengths,
            "achievements": self.achievements,
            "worlds": [list(w) for w in self.worlds],
            "steps": self.steps,
            "seconds": self.seconds,
        }


def _quotas(num_episodes: int, num_envs: int) -> np.ndarray:
    base, extra = divmod(num_episodes, num_envs)
    return np.array([base + (i < extra) for i in range(num_envs)], dtype=np.int64)  # (N,)


def evaluate_policy(
    policy: Policy,
    env_id: str = "crafter",
    num_envs: int = 8,
    num_episodes: int = 16,
    seed: int = 0,
    vectorization_mode: Literal["sync", "async"] = "sync",
    max_steps: int | None = None,
    progress: bool = False,
    **env_kwargs: Any,
) -> RealEvaluation:
    """Run `policy` in `num_envs` real envs (seeded from `seed`) until `num_episodes` episodes have finished.

    `max_steps` (all envs together) is a safety limit; ValueError if it stops the evaluation before any
    episode finished. `env_kwargs` go to the env (e.g. `length=` for shorter Crafter episodes). `progress`
    shows a bar over the finished episodes.
    """
    if num_envs < 1 or num_episodes < 1:
        raise ValueError(
            f"evaluate_policy: need num_envs >= 1 and num_episodes >= 1, got {num_envs}, {num_episodes}"
        )
    from deltasim.envs import make_real_vector_env

    num_envs = min(num_envs, num_episodes)
    quotas = _quotas(num_episodes, num_envs)
    done = np.zeros(num_envs, dtype=np.int64)
    running_return = np.zeros(num_envs, dtype=np.float64)
    running_length = np.zeros(num_envs, dtype=np.int64)
    returns: list[float] = []
    lengths: list[int] = []
    achievements: list[dict[str, int]] = []
    worlds: list[tuple[int, int]] = []
    start, steps = time.perf_counter(), 0
    env = make_real_vector_env(
        env_id, num_envs, seed=seed, vectorization_mode=vectorization_mode, **env_kwargs
    )
    bar = tqdm(total=num_episodes, desc=f"real {env_id} evaluation episodes", disable=not progress, leave=False)
    try:
        obs, info = env.reset()
        reset_policy(policy, np.arange(num_envs))
        observe_infos(policy, info)
        while np.any(done < quotas) and (max_steps is None or steps < max_steps):
            actions = np.asarray(policy(obs), dtype=np.int64)  # (N,)
            obs, rewards, terminated, truncated, info = env.step(actions)
            steps += num_envs
            running_return += rewards
            running_length += 1
            ended = np.flatnonzero(np.logical_or(terminated, truncated))
            for i in ended:
                if done[i] < quotas[i]:
                    vector = info.get("final_info", {}).get("achievements_vector")
                    achievements.append(
                        {} if vector is None else dict(zip(ACHIEVEMENTS, map(int, vector[i]), strict=True))
                    )
                    returns.append(float(running_return[i]))
                    lengths.append(int(running_length[i]))
                    worlds.append((int(i), int(done[i])))
                    done[i] += 1
                    bar.update(1)
                running_return[i], running_length[i] = 0.0, 0
            if len(ended):
                reset_policy(policy, ended)
            observe_infos(policy, info)  # same-step autoreset: `info` is that of `obs`, new episodes included
    finally:
        bar.close()
        env.close()
    if not returns:
        raise ValueError(f"evaluate_policy: no episode of {env_id!r} finished within max_steps={max_steps}")
    return RealEvaluation(
        summary=summarize(returns, lengths, achievements),
        returns=returns,
        lengths=lengths,
        achievements=achievements,
        worlds=worlds,
        steps=steps,
        seconds=time.perf_counter() - start,
    )
