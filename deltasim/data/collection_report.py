"""`CollectionReport`: what one `Collector.collect()` call did, with an env-aware summary.

Crafter episodes get the Crafter score and achievements; `atari:<Game>` episodes get mean returns and the
human-normalised score of the games' scores (see `deltasim.eval.atari_score.AtariSummary`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from deltasim.eval.atari_score import AtariSummary, atari_game
from deltasim.eval.crafter_score import CrafterSummary


@dataclass
class CollectionReport:
    """What one `collect()` call did. Per-episode lists cover the episodes that *finished* in the call."""

    steps: int
    """Real env transitions taken (all envs together)."""
    episodes: int
    """Episodes finished (terminated or truncated) during the call."""
    returns: list[float] = field(default_factory=list)
    """Undiscounted return of each finished episode (including steps taken in earlier calls)."""
    lengths: list[int] = field(default_factory=list)
    """Length of each finished episode."""
    achievements: list[dict[str, int]] = field(default_factory=list)
    """Final cumulative achievement counts of each finished episode."""
    episode_ids: list[int] = field(default_factory=list)
    """Store ids of the finished episodes."""
    in_progress_ids: list[int] = field(default_factory=list)
    """Store ids of the episodes written incomplete at the end of the call."""
    seconds: float = 0.0
    """Wall-clock duration of the call."""
    env_id: str = "crafter"
    """The store's env: which summary `format()` and `to_dict()` report."""
    summary: CrafterSummary | None = None
    """Return/length summary of the finished episodes (None if none finished), for every env; its Crafter
    score and achievement rates mean something for `crafter` only."""
    atari: AtariSummary | None = None
    """Atari returns and human-normalised score (`atari:<Game>` envs with a finished episode, else None)."""
    game_scores: list[float] = field(default_factory=list)
    """Atari: score of each game that ended during the call (a game spans its lives' episodes)."""

    @property
    def steps_per_second(self) -> float:
        """Collection throughput."""
        return self.steps / self.seconds if self.seconds > 0 else float("nan")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict."""
        return {
            "steps": self.steps,
            "episodes": self.episodes,
            "returns": self.returns,
            "lengths": self.lengths,
            "achievements": self.achievements,
            "episode_ids": self.episode_ids,
            "in_progress_ids": self.in_progress_ids,
            "seconds": self.seconds,
            "env_id": self.env_id,
            "game_scores": self.game_scores,
            "summary": None if self._env_summary is None else self._env_summary.to_dict(),
        }

    @property
    def _env_summary(self) -> CrafterSummary | AtariSummary | None:
        return self.atari if atari_game(self.env_id) else self.summary

    def format(self) -> str:
        """A printable report."""
        head = (
            f"collected {self.steps} steps in {self.seconds:.1f} s ({self.steps_per_second:.0f} steps/s); "
            f"{self.episodes} episodes finished, {len(self.in_progress_ids)} in progress"
        )
        summary = self._env_summary
        if summary is None:
            return head + "\n(no finished episode to score)"
        if isinstance(summary, CrafterSummary) and self.env_id != "crafter":  # a Crafter score means nothing
            s = summary
            return (
                f"{head}\nepisodes: {s.n_episodes}\nreturn:   {s.mean_return:.3f} +- {s.std_return:.3f}\n"
                f"length:   {s.mean_length:.1f} +- {s.std_length:.1f}"
            )
        return head + "\n" + summary.format()
