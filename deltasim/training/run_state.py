"""Resumable state of a Dyna run: where the loop is (epoch, finished phases) and everything needed to go on.

At every phase boundary inside an epoch (after collecting, after each trainer, after evaluating, after the
checkpoint) the loop writes one safetensors file atomically: module weights, optimizer states, trainer step
counters, sampler counts and RNG states, the progress below, and the number of stored frames at that moment.
A run killed mid-phase (SIGKILL included) resumes from the last finished phase; the collect phase resumes with
only the steps still missing, since what was collected (and flushed) before the kill is in the crash-safe store.
`progress.json` mirrors the progress for people and tests; the safetensors file is the source of truth.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from deltasim.data.atomic_files import atomic_write
from deltasim.training.state import load_training_state, save_training_state

PHASES = ("collect", "tokenizer", "world_model", "agent", "eval", "checkpoint")
"""The phases of one epoch, in order."""

STATE_FILE = "train_state.safetensors"
PROGRESS_FILE = "progress.json"


@dataclass
class RunProgress:
    """Position of the loop and what it has produced so far (JSON-serialisable)."""

    epoch: int = 1
    """The epoch in progress (or the next one to run, when `done` is empty)."""
    done: list[str] = field(default_factory=list)
    """Phases of `epoch` already finished."""
    epochs_completed: int = 0
    """Epochs whose every phase has finished."""
    restarts: int = 0
    """How many times the run was resumed."""
    wall_s: float = 0.0
    """Seconds spent in finished phases, over all processes."""
    phase_seconds: dict[str, float] = field(default_factory=dict)
    """Seconds of each finished phase of the current (or last) epoch."""
    evals: list[dict[str, Any]] = field(default_factory=list)
    """One row per evaluation: epoch, frames, return, length, Crafter score or, for Atari, the human-normalised score."""
    epoch_metrics: dict[str, float] = field(default_factory=dict)
    """Headline numbers of the current (or last) epoch, e.g. the collected and imagined returns."""

    def finish(self, phase: str, seconds: float) -> None:
        """Mark `phase` of the current epoch finished; the last phase completes the epoch."""
        if phase not in PHASES:
            raise ValueError(f"unknown phase {phase!r}; phases are {PHASES}")
        self.done.append(phase)
        self.phase_seconds[phase] = round(seconds, 3)
        self.wall_s += seconds
        if phase == PHASES[-1]:
            self.epochs_completed = self.epoch
            self.epoch += 1
            self.done = []

    def start_epoch(self) -> None:
        """Clear the per-epoch times and metrics when nothing of the current epoch has finished yet."""
        if not self.done:
            self.phase_seconds, self.epoch_metrics = {}, {}

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunProgress:
        """Inverse of `to_dict`."""
        return cls(**data)


def _atomic_write_text(path: Path, text: str) -> None:
    atomic_write(path, [text.encode()])


class RunState:
    """Reads and writes the run state of `run_dir`."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / STATE_FILE
        self.progress_path = self.run_dir / PROGRESS_FILE

    def exists(self) -> bool:
        """Whether a state was written."""
        return self.path.is_file()

    def save(
        self,
        progress: RunProgress,
        modules: dict[str, torch.nn.Module],
        optimizers: dict[str, torch.optim.Optimizer],
        extra: dict[str, Any],
    ) -> None:
        """Write everything atomically (the safetensors file first, then the human-readable progress)."""
        payload = {"progress": progress.to_dict(), **extra}
        save_training_state(self.path, optimizers, payload, modules=modules)
        _atomic_write_text(self.progress_path, json.dumps(progress.to_dict(), indent=1))

    def load(
        self, modules: dict[str, torch.nn.Module], optimizers: dict[str, torch.optim.Optimizer]
    ) -> tuple[RunProgress, dict[str, Any]]:
        """Restore modules and optimizers in place; returns the progress and the other saved values."""
        extra = load_training_state(self.path, optimizers, modules=modules)
        progress = RunProgress.from_dict(extra.pop("progress"))
        return progress, extra


def read_progress(run_dir: str | Path) -> RunProgress | None:
    """The progress mirrored in `run_dir/progress.json`, or None before the first phase finished."""
    path = Path(run_dir) / PROGRESS_FILE
    if not path.is_file():
        return None
    return RunProgress.from_dict(json.loads(path.read_text()))
