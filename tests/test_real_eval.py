"""`evaluate_policy` in real Crafter: per-env episode quotas, per-episode records that rebuild the summary."""

from __future__ import annotations

import numpy as np
import pytest

from deltasim.data.policies import RandomPolicy
from deltasim.eval.crafter_score import ACHIEVEMENTS, summarize
from deltasim.eval.real_eval import evaluate_policy


def test_quotas_and_per_episode_records_rebuild_the_summary():
    result = evaluate_policy(RandomPolicy(17, seed=0), "crafter", num_envs=2, num_episodes=3, seed=0, length=12)
    assert len(result.returns) == len(result.lengths) == len(result.achievements) == 3
    assert result.lengths == [12, 12, 12]  # every episode ran to the length limit
    assert result.steps == 2 * 24  # both envs step until env 0 has run its 2 episodes (env 1 needs 1)
    assert all(set(episode) == set(ACHIEVEMENTS) for episode in result.achievements)
    rebuilt = summarize(result.returns, result.lengths, result.achievements)
    assert rebuilt.crafter_score_percent == result.summary.crafter_score_percent
    assert rebuilt.success_rates_percent == result.summary.success_rates_percent
    assert result.to_dict()["achievements"] == result.achievements


def test_bad_arguments_and_no_finished_episode():
    with pytest.raises(ValueError, match="num_episodes"):
        evaluate_policy(RandomPolicy(17), "crafter", num_envs=1, num_episodes=0)
    with pytest.raises(ValueError, match="no episode"):
        evaluate_policy(RandomPolicy(17), "crafter", num_envs=1, num_episodes=1, max_steps=5, length=50)


def test_progress_bar_counts_finished_episodes(capsys):
    evaluate_policy(RandomPolicy(17, seed=0), "crafter", num_envs=2, num_episodes=3, seed=0, length=5, progress=True)
    err = capsys.readouterr().err
    assert "real crafter evaluation episodes" in err and "3/3" in err
    evaluate_policy(RandomPolicy(17, seed=0), "crafter", num_envs=2, num_episodes=3, seed=0, length=5)
    assert "evaluation episodes" not in capsys.readouterr().err  # off by default (library use)


class FirstFrames(RandomPolicy):
    """Random actions; keeps the first frame of every episode of every env, in order (the world it plays)."""

    def __init__(self, seed: int, num_envs: int) -> None:
        super().__init__(17, seed=seed)
        self.starting, self.first = np.ones(num_envs, dtype=bool), [[] for _ in range(num_envs)]

    def reset(self, env_indices) -> None:
        self.starting[env_indices] = True

    def __call__(self, obs):
        for i in np.flatnonzero(self.starting):
            self.first[i].append(obs[i].copy())
        self.starting[:] = False
        return super().__call__(obs)


def test_world_keys_name_the_same_worlds_whatever_the_policy():
    """Episodes are keyed (env index, episode index in that env); two policies with the same seed play the same
    worlds under the same keys (`benchmarks/paired_agents.py` relies on it), another seed other worlds."""
    runs = []
    for policy_seed, env_seed in ((0, 3), (1, 3), (0, 4)):
        policy = FirstFrames(policy_seed, num_envs=2)
        result = evaluate_policy(policy, "crafter", num_envs=2, num_episodes=3, seed=env_seed, length=7 + policy_seed)
        assert sorted(result.worlds) == [(0, 0), (0, 1), (1, 0)] and len(result.worlds) == 3
        assert result.to_dict()["worlds"] == [list(w) for w in result.worlds]
        runs.append({w: policy.first[w[0]][w[1]] for w in result.worlds})
    same, other = runs[1], runs[2]
    assert all(np.array_equal(runs[0][w], same[w]) for w in runs[0])
    assert not any(np.array_equal(runs[0][w], other[w]) for w in runs[0])
