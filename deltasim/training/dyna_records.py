"""The env-aware numbers the Dyna loop records for its collect and eval phases.

Crafter (`"crafter"`): mean return and length, and the Crafter score. Atari (`"atari:<Game>"`): mean return
and length per episode (per life in train mode, where `EpisodicLife` ends an episode at each lost life) and,
when a game ended, the mean game score and its human-normalised score (HNS); no Crafter score. The eval envs
play full games (test mode), so an eval episode is a game and its return is the game's score.
"""

from __future__ import annotations

from typing import Any

from torch.utils.tensorboard import SummaryWriter

from deltasim.data.collector import CollectionReport
from deltasim.eval.atari_score import atari_game, hns
from deltasim.eval.real_eval import RealEvaluation
from deltasim.training import run_report

_CRAFTER_ONLY = ("crafter_score_percent", "success_rates_percent", "achievements")
"""`RealEvaluation.to_dict()` keys that mean nothing outside Crafter."""


def collect_stats(report: CollectionReport, frames_total: int) -> dict[str, float]:
    """The numbers of one collect call, logged under `collect/`: steps, episodes, throughput, stored frames;
    with a finished episode, `return_mean` and `length_mean`; then `crafter_score` (Crafter) or, when a game
    ended, `games`, `game_score_mean` and `human_normalized_score` (Atari)."""
    stats: dict[str, float] = {
        "steps": report.steps,
        "episodes": report.episodes,
        "steps_per_s": report.steps_per_second,
        "frames_total": frames_total,
    }
    s = report.summary
    if s is None:
        return stats
    stats.update(return_mean=s.mean_return, length_mean=s.mean_length)
    if atari_game(report.env_id) is None:
        stats["crafter_score"] = s.crafter_score_percent
    atari = report.atari
    if atari is not None and atari.mean_game_score is not None:
        stats.update(
            games=atari.n_games,
            game_score_mean=atari.mean_game_score,
            human_normalized_score=atari.human_normalized_score,
        )
    return stats


def log_collect(
    writer: SummaryWriter, report: CollectionReport, frames_total: int, step: int
) -> dict[str, float]:
    """Log one collect call (`collect/*`, `return/real_collect*`); returns its headline numbers for
    `RunProgress.epoch_metrics`: `collect_return` and `collect_reward_per_step`, and for Atari
    `collect_game_score` and `collect_hns` when a game ended."""
    stats = collect_stats(report, frames_total)
    headline = {}
    if "return_mean" in stats:
        mean_return = stats["return_mean"]
        writer.add_scalar("return/real_collect", mean_return, step)
        per_step = mean_return / stats["length_mean"]
        writer.add_scalar("return/real_collect_reward_per_step", per_step, step)
        headline.update(collect_return=mean_return, collect_reward_per_step=per_step)
    if "game_score_mean" in stats:
        headline["collect_game_score"] = stats["game_score_mean"]
        headline["collect_hns"] = stats["human_normalized_score"]
    run_report.log_scalars(writer, "collect", stats, step)
    return headline


def eval_record(
    env_id: str, evaluation: RealEvaluation, epoch: int, frames: int, agent: str
) -> dict[str, Any]:
    """The `eval/epoch_XXXX.json` record: epoch, frames, agent and the evaluation; Atari drops the Crafter
    fields and adds `game` and the `human_normalized_score` of the mean return."""
    record = {"epoch": epoch, "frames": frames, "agent": agent, **evaluation.to_dict()}
    game = atari_game(env_id)
    if game is not None:
        for key in _CRAFTER_ONLY:
            record.pop(key)
        record.update(game=game, human_normalized_score=float(hns(game, evaluation.summary.mean_return)))
    return record


def eval_row(
    env_id: str, evaluation: RealEvaluation, epoch: int, frames: int, imagined_return: float | None
) -> dict[str, Any]:
    """One `RunProgress.evals` row (a line of `summary.md`): epoch, frames, return, length, imagined return,
    and `crafter_score` (Crafter) or `human_normalized_score` (Atari)."""
    s = evaluation.summary
    row: dict[str, Any] = {"epoch": epoch, "frames": frames, "return": s.mean_return, "length": s.mean_length}
    game = atari_game(env_id)
    if game is None:
        row["crafter_score"] = s.crafter_score_percent
    else:
        row["human_normalized_score"] = float(hns(game, s.mean_return))
    row["imagined_return"] = imagined_return
    return row


def log_agent(writer: SummaryWriter, metrics: dict[str, float], real_reward_per_step: float | None, epoch: int) -> None:
    """An agent phase's metrics under `train/agent/`; the imagined return and reward per step under `return/`,
    and their ratio to the reward per step the policy earned while collecting (> 1: the dream over-pays)."""
    run_report.log_scalars(writer, "train/agent", metrics, epoch)
    if "imagined_return" in metrics:
        writer.add_scalar("return/imagined", metrics["imagined_return"], epoch)
    imagined = metrics.get("imagined_reward_per_step")
    if imagined is not None:
        writer.add_scalar("return/imagined_reward_per_step", imagined, epoch)
        if real_reward_per_step:
            writer.add_scalar("return/imagined_over_real_reward_per_step", imagined / real_reward_per_step, epoch)
