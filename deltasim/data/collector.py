"""Collect real experience from a vector env into an `EpisodeStore`, losing nothing between calls.

The vector env must autoreset in SAME_STEP mode (what `make_real_vector_env` builds): then every
`step()` is a real transition for every env, and the final info of an ended episode comes in
`info["final_info"]`. Each env's transitions are buffered; an ended episode is written to the store
as complete. When `collect()` returns (and every `flush_every` steps, if set), every episode still running
is written as *incomplete*; its id is kept, so the next `collect()` continues the same episode and rewrites
it under the same id.

The report is env-aware (the env is the store's `env_id`): Crafter episodes get the Crafter score and
achievements; `atari:<Game>` episodes get mean returns and the human-normalised score of the games' scores
(in train mode an episode is one life, so a game's score sums its episodes; see `AtariSummary`).
`AtariSummary` and `atari_game` live in `deltasim.eval.atari_score`, `CollectionReport` in
`deltasim.data.collection_report`; all three are re-exported here.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode
from tqdm.auto import tqdm

from deltasim.data.collection_report import CollectionReport
from deltasim.data.episode import Episode
from deltasim.data.policies import Policy, observe_infos, reset_policy
from deltasim.data.store import EpisodeStore
from deltasim.data.unlocks import counted_events, new_unlocks
from deltasim.eval.atari_score import AtariSummary, atari_game, summarize_atari
from deltasim.eval.crafter_score import ACHIEVEMENTS, summarize

__all__ = ["AtariSummary", "CollectionReport", "Collector", "atari_game"]


@dataclass
class _Running:
    """The buffered transitions of one env's current episode."""

    frames: list[np.ndarray] = field(default_factory=list)
    actions: list[int] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    achievements: dict[str, int] = field(default_factory=dict)
    unlock_steps: dict[str, int] | None = None  # Crafter: first-unlock step per achievement; None elsewhere
    event_steps: dict[str, list[int]] | None = None  # Crafter: every step each achievement's count rose
    episode_id: int | None = None

    def record_unlocks(self, achievements: dict[str, int]) -> None:
        """After appending step t: note the achievements whose count left 0 (unlock steps) or rose (event
        steps) with `achievements` (the info of the step's result); without achievement info (not Crafter) both
        stay None."""
        if not achievements:
            return
        if self.unlock_steps is None:
            self.unlock_steps = {}
        if self.event_steps is None:
            self.event_steps = {}
        before = np.array([self.achievements.get(a, 0) for a in ACHIEVEMENTS])
        after = np.array([achievements[a] for a in ACHIEVEMENTS])
        step = len(self.actions) - 1
        for name in new_unlocks(before, after):
            self.unlock_steps.setdefault(name, step)
        for name in counted_events(before, after):
            self.event_steps.setdefault(name, []).append(step)

    def episode(self, terminated: bool = False, truncated: bool = False) -> Episode:
        n = len(self.actions)
        end = np.zeros(n, dtype=bool)
        term, trunc = end.copy(), end.copy()
        if n:
            term[-1], trunc[-1] = terminated, truncated
        return Episode.from_arrays(
            frames=np.stack(self.frames),  # (T, H, W, C)
            actions=self.actions,
            rewards=self.rewards,
            terminated=term,
            truncated=trunc,
            achievements=self.achievements,
            unlock_steps=self.unlock_steps,
            event_steps=self.event_steps,
        )


def _achievements(vector: np.ndarray) -> dict[str, int]:
    return {name: int(count) for name, count in zip(ACHIEVEMENTS, vector, strict=True)}


class Collector:
    """Steps a SAME_STEP-autoreset vector env with a policy and writes every transition to `store`.

    The env is reset on the first `collect()` only; later calls continue the running episodes.
    `policy.reset(indices)` (if defined) is called for all envs at the start of each call and for
    each env whose episode ends (it has just started a new one).
    """

    def __init__(
        self,
        vector_env: gymnasium.vector.VectorEnv,
        store: EpisodeStore,
        split: str = "train",
        flush_every: int | None = None,
    ) -> None:
        """`flush_every`: also write the running episodes (incomplete) every that many steps (all envs
        together), so a process killed mid-call loses at most that many steps; None: only at the end."""
        if flush_every is not None and flush_every <= 0:
            raise ValueError(f"Collector: flush_every must be positive or None, got {flush_every}")
        mode = vector_env.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                "Collector needs a vector env with autoreset_mode SAME_STEP "
                f"(make_real_vector_env builds one), got {mode!r}"
            )
        self.env = vector_env
        self.store = store
        self.env_id = store.env_id
        """The env, as the store names it: picks the report's summary."""
        self._game = atari_game(self.env_id)  # Atari 100k game name, None for other envs
        self._game_returns = np.zeros(vector_env.num_envs)  # (N,) Atari: return of each running game so far
        self.split = split
        self.num_envs = vector_env.num_envs
        self._obs: np.ndarray | None = None  # (N, H, W, C) current observation of each env
        self._info: dict = {}  # the env's info dict of `_obs`
        self._running = [_Running() for _ in range(self.num_envs)]
        self.flush_every = flush_every
        self._since_flush = 0
        self.total_steps = 0
        """Real transitions collected over all calls."""

    def collect(
        self,
        policy: Policy,
        num_steps: int | None = None,
        num_episodes: int | None = None,
        progress: bool = True,
    ) -> CollectionReport:
        """Collect until `num_steps` real transitions (rounded up to a multiple of `num_envs`) or
        `num_episodes` finished episodes, whichever comes first; at least one must be given."""
        if num_steps is None and num_episodes is None:
            raise ValueError("Collector.collect: give num_steps, num_episodes or both")
        if (num_steps is not None and num_steps <= 0) or (num_episodes is not None and num_episodes <= 0):
            raise ValueError(f"Collector.collect: limits must be positive, got {num_steps=}, {num_episodes=}")
        start = time.perf_counter()
        if self._obs is None:
            self._obs, self._info = self.env.reset()
            for i, run in enumerate(self._running):
                run.achievements = self._info_achievements(self._info, i)
        reset_policy(policy, np.arange(self.num_envs))
        observe_infos(policy, self._info)
        report = CollectionReport(steps=0, episodes=0, env_id=self.env_id)
        bar = tqdm(
            total=num_steps or num_episodes, unit="step" if num_steps else "episode", disable=not progress
        )
        try:
            with bar:
                while not self._limit_reached(report, num_steps, num_episodes):
                    ended = self._step(policy, report)
                    bar.update(self.num_envs if num_steps else ended)
        finally:  # also on an interrupt: running episodes reach the disk
            report.in_progress_ids = self._write_in_progress()
        report.seconds = time.perf_counter() - start
        if report.episodes:
            report.summary = summarize(report.returns, report.lengths, report.achievements)
            if self._game is not None:
                report.atari = summarize_atari(self._game, report.returns, report.lengths, report.game_scores)
        return report

    def _write_in_progress(self) -> list[int]:
        """Write every running episode as incomplete (same id as before, if any); returns their ids."""
        ids = []
        self._since_flush = 0
        for run in self._running:
            if run.actions:
                run.episode_id = self.store.put(
                    run.episode(), split=self.split, episode_id=run.episode_id, complete=False
                )
                ids.append(run.episode_id)
        return ids

    def recent_frames(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The last `n` frames of each env's running episode, for burning in a recurrent policy.

        Returns frames uint8 `(N, n, H, W, C)`, left-padded with zeros, and a bool mask `(N, n)` of real
        frames.
        """
        if self._obs is None:
            raise RuntimeError("Collector.recent_frames: nothing collected yet")
        frames = np.zeros((self.num_envs, n, *self._obs.shape[1:]), dtype=np.uint8)
        mask = np.zeros((self.num_envs, n), dtype=bool)
        for i, run in enumerate(self._running):
            tail = run.frames[-n:] if n else []
            if tail:
                frames[i, n - len(tail) :] = np.stack(tail)
                mask[i, n - len(tail) :] = True
        return frames, mask

    def _limit_reached(
        self, report: CollectionReport, num_steps: int | None, num_episodes: int | None
    ) -> bool:
        if num_steps is not None and report.steps >= num_steps:
            return True
        return num_episodes is not None and report.episodes >= num_episodes

    def _step(self, policy: Policy, report: CollectionReport) -> int:
        obs = self._obs
        actions = np.asarray(policy(obs), dtype=np.int64)  # (N,)
        if actions.shape != (self.num_envs,):
            raise ValueError(f"policy returned actions of shape {actions.shape}, expected ({self.num_envs},)")
        next_obs, rewards, terminated, truncated, info = self.env.step(actions)
        report.steps += self.num_envs
        self.total_steps += self.num_envs
        ended = []
        for i, run in enumerate(self._running):
            run.frames.append(np.array(obs[i], dtype=np.uint8, copy=True))
            run.actions.append(int(actions[i]))
            run.rewards.append(float(rewards[i]))
            if terminated[i] or truncated[i]:
                final = self._info_achievements(info["final_info"], i)
                run.record_unlocks(final)
                run.achievements = final
                self._finish(i, bool(terminated[i]), bool(truncated[i]), report)
                ended.append(i)
                if self._game is not None:
                    self._end_game_if_reset(i, info, report)
            # after an end, `info` (and the new _Running) belong to the next episode
            current = self._info_achievements(info, i)
            if not (terminated[i] or truncated[i]):
                run.record_unlocks(current)
            self._running[i].achievements = current
        if ended:
            reset_policy(policy, ended)
        observe_infos(policy, info)  # same-step autoreset: `info` is that of `next_obs`
        self._obs, self._info = next_obs, info
        self._since_flush += self.num_envs
        if self.flush_every is not None and self._since_flush >= self.flush_every:
            self._write_in_progress()
        return len(ended)

    def _finish(self, i: int, terminated: bool, truncated: bool, report: CollectionReport) -> None:
        run = self._running[i]
        episode = run.episode(terminated=terminated, truncated=truncated)
        episode_id = self.store.put(episode, split=self.split, episode_id=run.episode_id, complete=True)
        report.episodes += 1
        report.returns.append(float(np.sum(episode.rewards, dtype=np.float64)))
        report.lengths.append(len(episode))
        report.achievements.append(dict(episode.achievements))
        report.episode_ids.append(episode_id)
        self._running[i] = _Running()

    def _end_game_if_reset(self, i: int, info: dict[str, Any], report: CollectionReport) -> None:
        """Add env i's just finished episode to its game; score the game if the autoreset really reset it
        (`NoopReset` no-ops taken; 0 when `EpisodicLife` continues the game after a lost life)."""
        self._game_returns[i] += report.returns[-1]
        noops, mask = info.get("noops"), info.get("_noops")
        if noops is None or (mask is not None and not mask[i]) or noops[i] > 0:
            report.game_scores.append(float(self._game_returns[i]))
            self._game_returns[i] = 0.0

    @staticmethod
    def _info_achievements(info: dict[str, Any], i: int) -> dict[str, int]:
        vector = info.get("achievements_vector")
        if vector is None:
            return {}
        return _achievements(vector[i])
