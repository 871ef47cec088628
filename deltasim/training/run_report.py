"""What a Dyna run writes for people: TensorBoard scalars, one `eval/epoch_XXXX.json` per evaluation and a short
`summary.md`, all in the run directory."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from torch.utils.tensorboard import SummaryWriter

from deltasim.eval.atari_score import atari_game, hns
from deltasim.eval.real_eval import RealEvaluation
from deltasim.training.run_state import PHASES, RunProgress


def log_scalars(writer: SummaryWriter, prefix: str, values: Mapping[str, float], step: int) -> None:
    """`prefix/key` for every finite number in `values`."""
    for key, value in values.items():
        if isinstance(value, int | float) and value == value:  # skip NaN
            writer.add_scalar(f"{prefix}/{key}", float(value), step)


def log_evaluation(
    writer: SummaryWriter, evaluation: RealEvaluation, step: int, env_id: str = "crafter"
) -> None:
    """Return and length under `eval/` and `return/`; then Crafter's score and per-achievement success rates,
    or for `atari:<Game>` the human-normalised score of the mean return (an eval episode is a full game)."""
    s = evaluation.summary
    writer.add_scalar("eval/return", s.mean_return, step)
    writer.add_scalar("eval/length", s.mean_length, step)
    game = atari_game(env_id)
    if game is None:
        writer.add_scalar("eval/crafter_score", s.crafter_score_percent, step)
    else:
        writer.add_scalar("eval/human_normalized_score", float(hns(game, s.mean_return)), step)
    writer.add_scalar("return/real_eval", s.mean_return, step)
    writer.add_scalar("return/real_eval_reward_per_step", s.mean_return / max(s.mean_length, 1e-9), step)
    if game is None:
        for name, rate in s.success_rates_percent.items():
            writer.add_scalar(f"eval/success/{name}", rate, step)


def write_json(path: Path, data: Any) -> Path:
    """Write `data` as indented JSON atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, default=str))
    os.replace(tmp, path)
    return path


def eval_path(run_dir: Path, epoch: int) -> Path:
    """`run_dir/eval/epoch_XXXX.json`."""
    return run_dir / "eval" / f"epoch_{epoch:04d}.json"


def epoch_checkpoint_path(run_dir: Path, epoch: int) -> Path:
    """`run_dir/epoch_XXXX.safetensors`: an epoch's checkpoint kept by `DynaConfig.keep_every`."""
    return run_dir / f"epoch_{epoch:04d}.safetensors"


def _fmt(value: Any, spec: str) -> str:
    return "-" if value is None else format(value, spec)


_SCORES = {
    "crafter_score": ("Crafter score %", "Crafter score", ".2f", " %"),
    "human_normalized_score": ("human-normalised score", "human-normalised score", ".3f", ""),
}
"""Eval-row score key -> (column title, name in the best-score line, format, unit)."""


def write_summary(
    run_dir: Path, progress: RunProgress, header: Mapping[str, Any], env_id: str = "crafter"
) -> Path:
    """A short markdown summary: run settings, progress, one row per evaluation, last epoch's phase times.
    The score column is the Crafter score, or the human-normalised score for `atari:<Game>`."""
    score = "crafter_score" if atari_game(env_id) is None else "human_normalized_score"
    column, name, spec, unit = _SCORES[score]
    lines = [f"# Dyna run `{run_dir.name}`", ""]
    lines += [f"- {key}: {value}" for key, value in header.items()]
    lines += [
        f"- epochs completed: {progress.epochs_completed}",
        f"- restarts (resumes): {progress.restarts}",
        f"- wall time in finished phases: {progress.wall_s / 60:.1f} min",
        "",
        "## Evaluations in the real env",
        "",
        f"| epoch | real frames | return | length | {column} | imagined return |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for row in progress.evals:
        lines.append(
            f"| {row['epoch']} | {row['frames']} | {row['return']:.2f} | {row['length']:.0f} | "
            f"{row[score]:{spec}} | {_fmt(row.get('imagined_return'), '.3f')} |"
        )
    if not progress.evals:
        lines.append("| - | - | - | - | - | - |")
    if progress.evals:
        best = max(progress.evals, key=lambda r: r[score])
        lines += ["", f"Best {name} {best[score]:{spec}}{unit} at epoch {best['epoch']}."]
    lines += ["", "## Phase times of the latest epoch (s)", ""]
    lines += [f"- {p}: {progress.phase_seconds[p]:.1f}" for p in PHASES if p in progress.phase_seconds]
    lines += [
        "",
        "Per-epoch curves: `tensorboard --logdir tensorboard` in this folder; evaluations in `eval/`.",
    ]
    path = run_dir / "summary.md"
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)
    return path
