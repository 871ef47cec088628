"""The collector (real Crafter and Atari vector envs into a real episode store), policies, `collect` CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv

from deltasim.cli import main
from deltasim.data.collector import AtariSummary, Collector, atari_game
from deltasim.data.policies import EpsilonGreedy, RandomBursts, RandomPolicy
from deltasim.data.store import EpisodeStore
from deltasim.envs import make_real_env, make_real_vector_env
from deltasim.envs.crafter import NUM_ACTIONS
from deltasim.eval import atari_score
from deltasim.training.dyna_records import collect_stats


@pytest.fixture
def store(tmp_path):
    return EpisodeStore.create(tmp_path / "store", env_id="crafter")


def _envs(num_envs=2, length=30, seed=0):
    return make_real_vector_env("crafter", num_envs, seed=seed, length=length)


class RecordingPolicy:
    """Random actions; records the env indices passed to reset()."""

    def __init__(self, seed=0):
        self.inner = RandomPolicy(NUM_ACTIONS, seed=seed)
        self.resets: list[list[int]] = []

    def __call__(self, obs):
        return self.inner(obs)

    def reset(self, env_indices):
        self.resets.append(sorted(int(i) for i in env_indices))


def test_collects_complete_episodes_with_consistent_lengths(store):
    envs = _envs(length=30)
    policy = RecordingPolicy()
    report = Collector(envs, store).collect(policy, num_steps=200, progress=False)
    envs.close()
    assert report.steps == 200 and report.episodes >= 6  # 100 steps per env, episodes of <= 30 steps
    assert store.num_frames("train") == 200  # every transition is stored, finished or not
    assert len(report.in_progress_ids) == 2
    assert report.summary is not None and report.summary.n_episodes == report.episodes
    for episode_id, length, ret, ach in zip(
        report.episode_ids, report.lengths, report.returns, report.achievements, strict=True
    ):
        assert store.info(episode_id).complete
        episode = store.load(episode_id)
        assert len(episode) == length <= 30
        assert episode.frames.shape == (length, 64, 64, 3) and episode.frames.dtype == np.uint8
        assert episode.terminated[-1] != episode.truncated[-1]  # exactly one end flag, at the end
        assert episode.truncated[-1] == (length == 30)
        assert not (episode.terminated[:-1].any() or episode.truncated[:-1].any())
        assert np.isclose(episode.rewards.sum(), ret, atol=1e-4)
        assert episode.achievements == ach and len(ach) == 22
        if ach["collect_wood"]:  # a first unlock is rewarded +1
            assert ret > 0.5
        assert not np.array_equal(episode.frames[0], episode.frames[-1])
    # the policy is reset for all envs at the start, then for each env whose episode ended
    assert policy.resets[0] == [0, 1]
    assert sum(len(r) for r in policy.resets[1:]) == report.episodes


def test_in_progress_episodes_are_continued_under_the_same_id(store):
    envs = _envs(length=30)
    collector = Collector(envs, store)
    policy = RandomPolicy(NUM_ACTIONS, seed=1)
    first = collector.collect(policy, num_steps=20, progress=False)  # 10 steps per env, nothing ends
    ids = first.in_progress_ids
    assert first.episodes == 0 and first.summary is None and len(ids) == 2
    assert all(not store.info(i).complete and store.info(i).length == 10 for i in ids)
    early = {i: store.load(i).frames.copy() for i in ids}

    second = collector.collect(policy, num_steps=20, progress=False)
    assert second.in_progress_ids == ids
    assert all(store.info(i).length == 20 for i in ids)

    third = collector.collect(policy, num_steps=40, progress=False)
    envs.close()
    # every first episode ended by step 30 (truncation at the latest) and was completed under its id
    assert set(ids) <= set(third.episode_ids)
    for i in ids:
        episode = store.load(i)
        assert store.info(i).complete and episode.ended and len(episode) <= 30
        np.testing.assert_array_equal(episode.frames[:10], early[i])  # nothing collected is lost
    assert len(third.in_progress_ids) == 2 and set(third.in_progress_ids).isdisjoint(ids)
    assert store.num_frames("train") == 80
    assert collector.total_steps == 80


def test_interrupted_collection_keeps_what_was_collected(store):
    envs = _envs(length=30)
    inner = RandomPolicy(NUM_ACTIONS, seed=3)
    calls = []

    def interrupted(obs):
        calls.append(1)
        if len(calls) > 7:
            raise KeyboardInterrupt
        return inner(obs)

    with pytest.raises(KeyboardInterrupt):
        Collector(envs, store).collect(interrupted, num_steps=100, progress=False)
    envs.close()
    assert store.num_frames("train") == 14  # 7 steps of 2 envs, written as incomplete episodes
    assert all(not store.info(i).complete for i in store.ids("train"))


def test_num_episodes_limit_and_argument_checks(store):
    envs = _envs(length=10)
    collector = Collector(envs, store, split="test")
    report = collector.collect(RandomPolicy(NUM_ACTIONS, seed=2), num_episodes=3, progress=False)
    assert report.episodes >= 3 and report.steps <= 40
    assert store.num_episodes("test") >= 3 and store.num_episodes("train") == 0
    frames, mask = collector.recent_frames(5)
    assert frames.shape == (2, 5, 64, 64, 3) and mask.shape == (2, 5)
    assert not frames[~mask].any()
    with pytest.raises(ValueError, match="num_steps"):
        collector.collect(RandomPolicy(NUM_ACTIONS))
    with pytest.raises(ValueError, match="shape"):
        collector.collect(lambda obs: np.zeros(3, dtype=np.int64), num_steps=2, progress=False)
    envs.close()
    next_step = SyncVectorEnv([lambda: make_real_env("crafter")])  # default NEXT_STEP autoreset
    with pytest.raises(ValueError, match="SAME_STEP"):
        Collector(next_step, store)
    next_step.close()


def test_random_policy():
    obs = np.zeros((5, 64, 64, 3), np.uint8)
    actions = RandomPolicy(NUM_ACTIONS, seed=0)(obs)
    assert actions.shape == (5,) and actions.dtype == np.int64
    assert actions.min() >= 0 and actions.max() < NUM_ACTIONS
    np.testing.assert_array_equal(actions, RandomPolicy(NUM_ACTIONS, seed=0)(obs))
    many = RandomPolicy(NUM_ACTIONS, seed=0)(np.zeros((2000, 1, 1, 3), np.uint8))
    assert len(np.unique(many)) == NUM_ACTIONS


def test_epsilon_greedy_flips_one_coin_per_env():
    obs = np.zeros((4, 64, 64, 3), np.uint8)
    greedy = EpsilonGreedy(lambda o: np.full(len(o), 3, np.int64), epsilon=0.5, n_actions=NUM_ACTIONS, seed=0)
    explores = []
    for _ in range(300):
        actions = greedy(obs)
        assert actions.shape == (4,) and actions.dtype == np.int64
        assert (actions[~greedy.last_explore] == 3).all()
        explores.append(greedy.last_explore.copy())
    explores = np.stack(explores)  # (300, 4)
    rates = explores.mean(axis=0)
    assert ((rates > 0.4) & (rates < 0.6)).all()
    # independent coins: envs disagree on about half the steps (a shared coin would never disagree)
    disagree = (explores != explores[:, :1]).any(axis=1).mean()
    assert disagree > 0.7
    assert abs((explores[:, 0] != explores[:, 1]).mean() - 0.5) < 0.1


def test_epsilon_greedy_per_env_epsilon_and_validation():
    obs = np.zeros((2, 64, 64, 3), np.uint8)
    policy = EpsilonGreedy(lambda o: np.full(len(o), 3, np.int64), epsilon=[0.0, 1.0], n_actions=NUM_ACTIONS)
    actions = np.stack([policy(obs) for _ in range(200)])  # (200, 2)
    assert (actions[:, 0] == 3).all()
    assert len(np.unique(actions[:, 1])) > 10
    with pytest.raises(ValueError, match="epsilon"):
        EpsilonGreedy(policy, epsilon=1.5, n_actions=NUM_ACTIONS)
    with pytest.raises(ValueError, match="per-env epsilon"):
        policy(np.zeros((3, 64, 64, 3), np.uint8))


def test_epsilon_greedy_forwards_reset():
    inner = RecordingPolicy()
    EpsilonGreedy(inner, 0.1, NUM_ACTIONS).reset(np.array([1]))
    assert inner.resets == [[1]]


def test_collect_cli_end_to_end(tmp_path):
    out, report_path = tmp_path / "store", tmp_path / "report.json"
    cmd = [
        sys.executable,
        "-m",
        "deltasim",
        "collect",
        "--out",
        str(out),
        "--steps",
        "300",
        "--num-envs",
        "2",
    ]
    cmd += ["--length", "40", "--vectorization", "async", "--no-progress", "--report-json", str(report_path)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "Crafter score" in result.stdout and "collect_wood" in result.stdout
    store = EpisodeStore.open(out)
    assert store.env_id == "crafter" and store.num_frames("train") == 300
    report = json.loads(report_path.read_text())
    assert report["steps"] == 300 and report["episodes"] >= 6
    assert max(report["lengths"]) <= 40
    assert report["summary"]["n_episodes"] == report["episodes"]

    bad = subprocess.run(
        [sys.executable, "-m", "deltasim", "collect", "--out", str(out), "--steps", "10", "--epsilon", "0.5"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode != 0 and "epsilon" in bad.stderr


def _game_runs(returns, game_scores):
    """Whether `game_scores` are the sums of consecutive runs of `returns` (one env: episodes in order)."""
    total, scores = 0.0, iter(game_scores)
    expected = next(scores, None)
    for ret in returns:
        total += ret
        if expected is not None and np.isclose(total, expected):
            total, expected = 0.0, next(scores, None)
    return expected is None


@pytest.mark.parametrize("mode", ["train", "test"])
def test_atari_report_scores_games_not_crafter(tmp_path, mode):
    store = EpisodeStore.create(tmp_path / "store", env_id="atari:Breakout")
    envs = make_real_vector_env("atari:Breakout", 1, seed=0, mode=mode, max_raw_frames=800)
    collector = Collector(envs, store)
    assert collector.env_id == "atari:Breakout"
    policy = RandomPolicy(4, seed=0)
    first = collector.collect(policy, num_steps=450, progress=False)
    second = collector.collect(policy, num_steps=450, progress=False)  # games span the two calls
    envs.close()
    returns = first.returns + second.returns
    scores = first.game_scores + second.game_scores
    assert sum(returns) > 0 and len(scores) >= 3
    if mode == "test":
        assert scores == returns  # full games: every episode is a game
    else:
        assert len(scores) < len(returns)  # a game spans the episodes of its lives
        assert _game_runs(returns, scores)
    for report in (first, second):
        atari = report.atari
        assert atari is not None and atari.game == "Breakout" and atari.n_episodes == report.episodes
        assert atari.n_games == len(report.game_scores) > 0
        assert np.isclose(atari.mean_return, np.mean(report.returns))
        assert np.isclose(atari.mean_game_score, np.mean(report.game_scores))
        assert np.isclose(atari.human_normalized_score, (atari.mean_game_score - 1.7) / (30.5 - 1.7))
        text = report.format()
        assert "human-normalised score" in text and "Breakout" in text
        assert "Crafter score" not in text and "collect_wood" not in text
        as_dict = report.to_dict()
        assert as_dict["summary"] == atari.to_dict() and as_dict["game_scores"] == report.game_scores
        assert report.summary is not None and np.isclose(report.summary.mean_return, atari.mean_return)
        stats = collect_stats(report, frames_total=store.num_frames("train"))  # what the Dyna loop logs
        assert "crafter_score" not in stats and stats["games"] == atari.n_games
        assert stats["game_score_mean"] == atari.mean_game_score
        assert stats["human_normalized_score"] == atari.human_normalized_score
        assert stats["return_mean"] == atari.mean_return and stats["episodes"] == report.episodes


def test_crafter_report_keeps_the_crafter_score(store):
    envs = _envs(length=20)
    report = Collector(envs, store).collect(RandomPolicy(NUM_ACTIONS, seed=4), num_steps=60, progress=False)
    envs.close()
    assert report.atari is None and report.game_scores == []
    assert "Crafter score" in report.format() and "human-normalised" not in report.format()
    assert report.to_dict()["summary"]["crafter_score_percent"] == report.summary.crafter_score_percent
    stats = collect_stats(report, frames_total=60)
    assert stats["crafter_score"] == report.summary.crafter_score_percent
    assert not {"games", "game_score_mean", "human_normalized_score"} & set(stats)


def test_atari_summary_lives_with_the_atari_score():
    assert AtariSummary is atari_score.AtariSummary and atari_game is atari_score.atari_game  # re-exported
    assert atari_game("atari:breakout") == "Breakout" and atari_game("crafter") is None
    with pytest.raises(ValueError, match="unknown Atari 100k game"):
        atari_game("atari:Tetris")
    s = atari_score.summarize_atari("Pong", [-1.0, -3.0], [10, 30], [-21.0, -19.0])
    assert (s.n_episodes, s.mean_return, s.mean_length, s.n_games, s.mean_game_score) == (2, -2.0, 20.0, 2, -20.0)
    assert np.isclose(s.human_normalized_score, (-20.0 + 20.7) / (14.6 + 20.7))
    no_game = atari_score.summarize_atari("Pong", [1.0], [5], [])
    assert no_game.mean_game_score is None and no_game.human_normalized_score is None
    assert "no whole game ended" in no_game.format()
    with pytest.raises(ValueError, match="zero episodes"):
        atari_score.summarize_atari("Pong", [], [], [])
    with pytest.raises(ValueError, match="differ in length"):
        atari_score.summarize_atari("Pong", [1.0], [], [])
    with pytest.raises(ValueError, match="no random/human scores"):
        atari_score.summarize_atari("Tetris", [1.0], [5], [])


def test_collect_cli_atari_length_is_the_raw_frame_limit(tmp_path, capsys):
    out, report_path = tmp_path / "store", tmp_path / "report.json"
    args = ["collect", "--out", str(out), "--env", "atari:Breakout", "--num-envs", "2", "--no-progress"]
    assert main([*args, "--steps", "400", "--length", "160", "--report-json", str(report_path)]) == 0
    stdout = capsys.readouterr().out
    assert "human-normalised score" in stdout and "Crafter score" not in stdout
    report = json.loads(report_path.read_text())
    assert report["env_id"] == "atari:Breakout" and report["episodes"] >= 4
    assert max(report["lengths"]) <= 40  # 160 raw frames, 4 per agent step, the no-ops included
    store = EpisodeStore.open(out)
    truncated = [store.load(i).truncated[-1] for i in report["episode_ids"]]
    assert any(truncated)  # the limit did end games
    with pytest.raises(SystemExit, match="max_raw_frames must exceed the 30"):
        main([*args, "--steps", "10", "--length", "20"])
    with pytest.raises(SystemExit, match="--length must be positive"):
        main([*args, "--steps", "10", "--length", "0"])


def _runs(flags):
    """Lengths of the complete runs of True in a 1-D bool array (a run still open at the end is left out)."""
    runs, length = [], 0
    for flag in flags:
        if flag:
            length += 1
        elif length:
            runs.append(length)
            length = 0
    return runs


def test_random_bursts_are_runs_of_the_burst_length_at_the_expected_share():
    obs = np.zeros((3, 64, 64, 3), np.uint8)
    bursts = RandomBursts(lambda o: np.full(len(o), 3, np.int64), rate=0.05, length=7, n_actions=NUM_ACTIONS, seed=0)
    explores, actions = [], []
    for _ in range(4000):
        step_actions = bursts(obs)
        assert step_actions.shape == (3,) and step_actions.dtype == np.int64
        explores.append(bursts.last_explore.copy())
        actions.append(step_actions)
    explores, actions = np.stack(explores), np.stack(actions)  # (4000, 3)
    assert (actions[~explores] == 3).all()
    assert len(np.unique(actions[explores])) == NUM_ACTIONS  # bursts are uniform random actions
    for env in range(3):
        runs = _runs(explores[:, env])
        assert len(runs) > 20 and all(run % 7 == 0 for run in runs)  # back-to-back bursts merge
    assert abs(explores.mean() - bursts.random_share) < 0.05
    assert 0.2 < bursts.random_share < 0.3  # 0.35 / (0.35 + 0.95)
    assert (explores[:, 0] != explores[:, 1]).mean() > 0.2  # each env its own coin


def test_random_bursts_end_with_the_episode_and_validate():
    inner = RecordingPolicy()
    bursts = RandomBursts(inner, rate=1.0, length=50, n_actions=NUM_ACTIONS, seed=0)
    obs = np.zeros((2, 64, 64, 3), np.uint8)
    bursts(obs)
    assert bursts.last_explore.all() and (bursts.remaining == 49).all()
    bursts.reset(np.array([1]))
    assert inner.resets == [[1]] and bursts.remaining.tolist() == [49, 0]
    never = RandomBursts(lambda o: np.full(len(o), 2, np.int64), rate=0.0, length=5, n_actions=NUM_ACTIONS)
    assert (np.stack([never(obs) for _ in range(50)]) == 2).all() and never.random_share == 0.0
    for kwargs, match in [({"rate": 1.5}, "rate"), ({"length": 0}, "length"), ({"n_actions": 0}, "n_actions")]:
        with pytest.raises(ValueError, match=match):
            RandomBursts(inner, **{"rate": 0.1, "length": 5, "n_actions": NUM_ACTIONS, **kwargs})


@pytest.mark.parametrize(
    "flags, match",
    [
        (["--burst-length", "30"], "go together"),
        (["--burst-length", "30", "--burst-rate", "0.1"], "interrupt an agent"),
        (["--burst-length", "-1", "--burst-rate", "0.1"], "burst-length"),
    ],
)
def test_collect_cli_rejects_bad_burst_flags(tmp_path, capsys, flags, match):
    with pytest.raises(SystemExit) as exit_info:
        main(["collect", "--out", str(tmp_path / "store"), "--steps", "10", *flags])
    assert match in str(exit_info.value)
