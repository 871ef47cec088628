"""World-model training as its own stage: episode store in, safetensors checkpoint out.

The tokenizer trains first, then the transformer world model on the frozen tokenizer's tokens, both with
count-based segment sampling. Held-out metrics, a reconstruction grid and a resumable training state are
written every `eval_every` updates into the run directory.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from pathlib import Path

import torch
from torch import nn
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from deltasim.checkpoint import save_checkpoint
from deltasim.data.atomic_files import atomic_write
from deltasim.data.event_index import EventIndex
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.data.unlocks import require_event_steps, require_unlock_steps
from deltasim.dream.starts import StartContexts, make_start_bank
from deltasim.eval.rollout_fidelity import (
    RealSegments,
    RolloutFidelity,
    mean_frame,
    rollout_fidelity,
    sample_segments,
)
from deltasim.models.build import WorldModelComponents, build_components
from deltasim.threads import apply_threads
from deltasim.training.component_trainer import ComponentTrainer, TokenizerTrainer, WorldModelTrainer
from deltasim.training.evaluation import (
    heldout_batches,
    save_reconstruction_grid,
    tokenizer_metrics,
    world_model_metrics,
)
from deltasim.training.event_prior import set_event_prior_shift
from deltasim.training.optim import resolve_device
from deltasim.training.state import load_training_state, rng_state, save_training_state, set_rng_state
from deltasim.training.warm_start import load_weights
from deltasim.training.world_model_stage_config import WorldModelStageConfig, resolve_model_config

BEST_METRIC = "world_model/total"
"""Held-out figure (lower is better) that picks `best.safetensors`: the world model's weighted loss."""

__all__ = ["WorldModelStage", "WorldModelStageConfig", "resolve_model_config", "train_world_model"]


HEADS = ("head_rewards", "head_ends", "head_unlocks")
"""The world model's reward, termination and unlock heads (`--world-model-heads-only` trains only these)."""


def freeze_all_but_heads(world_model: nn.Module) -> None:
    """Turn off the gradient of every world-model parameter outside `HEADS` (their optimizer then skips them)."""
    for name, param in world_model.named_parameters():
        param.requires_grad_(name.split(".")[0] in HEADS)


class WorldModelStage:
    """The training run: models, trainers, samplers, logging, state. `run()` does the work."""

    def __init__(self, stage: WorldModelStageConfig) -> None:
        self.stage = stage
        apply_threads(stage.threads)
        self.device = resolve_device(stage.device)
        self.store = EpisodeStore.open(stage.data)
        self.store.require_intact()  # reads every episode once: never train on flipped bytes
        self.config = resolve_model_config(stage, self.store.env_id, self.device)
        if self.config.world_model.num_achievements:
            for split in ("train", "test"):  # the held-out losses read the test split's unlocks too
                require_unlock_steps(self.store, split)
                if self.config.world_model.unlock_targets == "every":
                    require_event_steps(self.store, split)
        events = EventIndex(self.store) if self.config.sampler.event_fraction > 0 else None
        set_event_prior_shift(self.config, events)  # the readout undoes event-balanced batches' prior
        torch.manual_seed(stage.seed)
        self.components: WorldModelComponents = build_components(self.config).to(self.device)
        if stage.init_from is not None:
            self._warm_start(stage.init_from, stage.init_components)
        if stage.world_model_heads_only:
            freeze_all_but_heads(self.components.world_model)
        bf16 = self.config.autocast_bf16
        self.tok_trainer = TokenizerTrainer(
            self.components.tokenizer, self.config.tokenizer_optim, self.device, bf16
        )
        self.wm_trainer = WorldModelTrainer(
            self.components.world_model,
            self.components.tokenizer,
            self.config.world_model_optim,
            self.device,
            bf16,
        )
        self.sampler = SegmentSampler(self.store, "train", alpha=self.config.sampler.alpha, seed=stage.seed)
        split = "test" if self.store.num_episodes("test") > 0 else "train"
        if split == "train":
            print(f"warning: {stage.data} has no test episodes; held-out metrics use training episodes")
        self.eval_split = split
        self.run_dir = stage.resolved_run_dir()
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.state_path = self.run_dir / "train_state.safetensors"
        self.history: list[dict] = []
        self.wall_s = 0.0
        self.best: dict | None = None
        """The held-out evaluation with the lowest world-model loss so far (`best.safetensors`)."""
        if stage.resume and self.state_path.exists():
            self._load_state()
        elif stage.resume:
            print(f"no training state at {self.state_path}; starting fresh")
        (self.run_dir / "config.json").write_text(
            json.dumps(
                {"stage": dataclasses.asdict(stage), "model": json.loads(self.config.to_json())},
                indent=1,
                default=str,
            )
        )

    @property
    def planned(self) -> tuple[int, int]:
        """(tokenizer updates, world-model updates) of the whole run."""
        s = self.stage
        tok = (
            s.tokenizer_steps
            if s.tokenizer_steps is not None
            else self.config.tokenizer_optim.steps_first_epoch
        )
        wm = (
            s.world_model_steps
            if s.world_model_steps is not None
            else self.config.world_model_optim.steps_first_epoch
        )
        return tok, wm

    def _warm_start(self, path: Path, components: tuple[str, ...]) -> None:
        """Load `components` of checkpoint `path` into the fresh models (strict names and shapes)."""
        loaded = load_weights(path, self.components.modules(), self.config, components)
        print(f"warm start: loaded {', '.join(loaded)} from {path}")

    def _trainers(self) -> dict[str, ComponentTrainer]:
        return {"tokenizer": self.tok_trainer, "world_model": self.wm_trainer}

    def _save_state(self) -> None:
        extra = {
            "steps": {name: t.steps for name, t in self._trainers().items()},
            "sampler": self.sampler.state_dict(),
            "rng": rng_state(),
            "history": self.history,
            "wall_s": self.wall_s,
            "best": self.best,
        }
        optimizers = {name: t.optimizer for name, t in self._trainers().items()}
        save_training_state(self.state_path, optimizers, extra, modules=self.components.modules())

    def _load_state(self) -> None:
        optimizers = {name: t.optimizer for name, t in self._trainers().items()}
        extra = load_training_state(self.state_path, optimizers, modules=self.components.modules())
        for name, trainer in self._trainers().items():
            trainer.steps = extra["steps"][name]
        self.sampler.load_state_dict(extra["sampler"])
        set_rng_state(extra["rng"])
        self.history, self.wall_s = extra["history"], extra["wall_s"]
        self.best = extra.get("best")
        print(f"resumed from {self.state_path} at steps {extra['steps']}")

    def evaluate(self) -> dict[str, float]:
        """Held-out metrics on a fixed set of segments; also writes the reconstruction grid."""
        sampler = SegmentSampler(self.store, self.eval_split, alpha=0.0, seed=12345)
        optim = self.config.world_model_optim
        batches = heldout_batches(
            sampler, self.stage.eval_batches, optim.batch_size, optim.seq_len, self.device
        )
        metrics = {
            f"tokenizer/{k}": v for k, v in tokenizer_metrics(self.components.tokenizer, batches).items()
        }
        if self.wm_trainer.steps > 0:
            wm = world_model_metrics(self.wm_trainer, batches)
            metrics.update({f"world_model/{k}": v for k, v in wm.items()})
            if self.stage.eval_rollouts > 0:
                metrics.update({f"rollout/{k}": v for k, v in self._rollouts().summary().items()})
        save_reconstruction_grid(self.components.tokenizer, batches[0], self.run_dir / "reconstructions.png")
        return metrics

    def _rollouts(self) -> RolloutFidelity:
        """Open-loop fidelity on a fixed set of held-out segments (see `deltasim.eval.rollout_fidelity`)."""
        segments, mean = self._rollout_data
        return rollout_fidelity(self.components.tokenizer, self.components.world_model, segments, mean,
                                device=self.device, seed=self.stage.seed)

    @functools.cached_property
    def _rollout_data(self) -> tuple[RealSegments, torch.Tensor]:
        burn_in = self.config.actor_critic.burn_in
        segments = sample_segments(self.store, self.eval_split, self.stage.eval_rollouts, burn_in, 15, seed=12345)
        return segments, mean_frame(self.store, "train", num=500, seed=12345)

    @functools.cached_property
    def start_bank(self) -> StartContexts:
        """The real starting contexts saved in every checkpoint (the store does not change during a stage)."""
        burn_in = self.config.actor_critic.dream_burn_in
        return make_start_bank(self.store, num=32, burn_in=burn_in, seed=self.stage.seed)

    def _checkpoint(self, path: Path) -> None:
        provenance = {
            "data": str(self.stage.data),
            "train_frames": self.store.num_frames("train"),
            "train_episodes": self.store.num_episodes("train"),
            "tokenizer_steps": self.tok_trainer.steps,
            "world_model_steps": self.wm_trainer.steps,
            "init_from": None if self.stage.init_from is None else str(self.stage.init_from),
            "init_components": list(self.stage.init_components) if self.stage.init_from else [],
            "wall_s": round(self.wall_s, 1),
            "eval": self.history[-1] if self.history else {},
        }
        save_checkpoint(
            path,
            self.config,
            self.components.modules(),
            extra_tensors=self.start_bank.to_tensors(),
            provenance=provenance,
        )

    def run(self) -> Path:
        """Train the remaining updates, evaluate, and write the checkpoint; returns its path."""
        tok_total, wm_total = self.planned
        writer = SummaryWriter(str(self.run_dir / "tensorboard"))
        plan = [("tokenizer", self.tok_trainer, tok_total), ("world_model", self.wm_trainer, wm_total)]
        done = self.tok_trainer.steps + self.wm_trainer.steps
        bar = tqdm(
            total=tok_total + wm_total, initial=done, disable=not self.stage.progress, desc="world model"
        )
        self._bar = bar
        for name, trainer, total in plan:
            self._phase = f"{name.replace('_', ' ')} updates"
            bar.set_description(self._phase)
            optim = trainer.config
            trainer.total_steps = total
            if name == "world_model" and self.stage.cache_tokens and trainer.steps < total:
                self.wm_trainer.use_frozen_tokenizer(self.store)
            elif name == "world_model" and self.config.world_model.decoded_frames_fraction > 0:
                print("warning: decoded_frames_fraction needs the token cache (--cache-tokens); real frames only")
            events = self.config.sampler.event_fraction if name == "world_model" else 0.0
            while trainer.steps < total:
                start = time.perf_counter()
                batch = self.sampler.sample(name, optim.batch_size, optim.seq_len, event_fraction=events)
                result = trainer.train_step(batch)
                self.wall_s += time.perf_counter() - start
                done += 1
                bar.update(1)
                bar.set_postfix({name: f"{result.loss:.4f}"})
                if trainer.steps % self.stage.log_every == 0:
                    writer.add_scalar(f"train/{name}/loss", result.loss, done)
                    writer.add_scalar(f"train/{name}/grad_norm", result.grad_norm, done)
                    for key, value in result.metrics.items():
                        writer.add_scalar(f"train/{name}/{key}", value, done)
                if trainer.steps % self.stage.eval_every == 0 or trainer.steps == total:
                    self._evaluate_and_save(writer, done)
        bar.close()
        self._bar = None
        if not self.history or self.history[-1]["step"] != done:
            self._evaluate_and_save(writer, done)
        writer.close()
        best = self.run_dir / "best.safetensors"
        if self.stage.select == "best" and self.best is not None and best.exists():
            print(f"selected the held-out best, update {self.best['step']}: {BEST_METRIC} {self.best['value']:.4f}")
            atomic_write(Path(self.stage.out), [best.read_bytes()])
        else:
            self._checkpoint(self.stage.out)
        return self.stage.out

    def _evaluate_and_save(self, writer: SummaryWriter, step: int) -> None:
        bar = getattr(self, "_bar", None)
        bar = None if bar is None or bar.disable else bar
        if bar is not None:  # the evaluation takes ~20-60 s on CPU: say so on the bar
            bar.set_description(f"held-out evaluation at update {step}")
        metrics = self.evaluate()
        if bar is not None:
            bar.set_description(self._phase)
        for key, value in metrics.items():
            writer.add_scalar(f"eval/{key}", value, step)
        self.history.append({"step": step, **metrics})
        (self.run_dir / "eval.json").write_text(json.dumps(self.history, indent=1))
        self._checkpoint(self.run_dir / "latest.safetensors")
        value = metrics.get(BEST_METRIC)
        if value is not None and (self.best is None or value < self.best["value"]):
            self.best = {"step": step, "value": value}
            self._checkpoint(self.run_dir / "best.safetensors")
        self._save_state()


def train_world_model(stage: WorldModelStageConfig) -> Path:
    """Run the world-model stage described by `stage`; returns the checkpoint path."""
    return WorldModelStage(stage).run()
