"""`evaluate_policy` in real Crafter: per-env episode quotas, per-episode records that rebuild the summary."""

from __future__ import annotations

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
