"""The full Dyna loop of `train_agent.py` (facts sheet 5.1): per epoch, collect real steps with the current
policy, train the tokenizer, the world model and the agent (in the dream), evaluate in real test envs every k
epochs, checkpoint. Epoch 1 collects with uniformly random actions and does not update sampling counts.

Run directory: `config.json` (resolved), `store/` (the episode store), `tensorboard/`, `latest.safetensors`
(checkpoint; `epoch_XXXX.safetensors` too with `DynaConfig.keep_every`), `train_state.safetensors` +
`progress.json` (resume), `eval/epoch_XXXX.json`, `summary.md`.
"""

from __future__ import annotations

import dataclasses
import json
import random
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.tensorboard import SummaryWriter
from tqdm.auto import tqdm

from deltasim.checkpoint import save_checkpoint
from deltasim.config import DeltaIrisConfig
from deltasim.data.atomic_files import atomic_write
from deltasim.data.collector import Collector
from deltasim.data.event_index import EventIndex
from deltasim.data.policies import RandomPolicy
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.data.unlocks import require_event_steps, require_unlock_steps
from deltasim.dream.starts import StoreStarts, make_start_bank
from deltasim.envs import make_real_vector_env, spawn_env_seeds, split_env_kwargs
from deltasim.eval.real_eval import evaluate_policy
from deltasim.models.build import build_components
from deltasim.threads import apply_threads
from deltasim.training import dyna_records, run_report
from deltasim.training.agents import make_agent, mean_metrics
from deltasim.training.component_trainer import TokenizerTrainer, WorldModelTrainer
from deltasim.training.event_prior import set_event_prior_shift
from deltasim.training.exploration import exploring_policy
from deltasim.training.optim import resolve_device
from deltasim.training.run_config import TrainAgentConfig, resolve_run
from deltasim.training.run_state import PHASES, RunProgress, RunState
from deltasim.training.state import rng_state, set_rng_state
from deltasim.training.warm_start import load_weights, seed_store, seeded_frames


class DynaLoop:
    """One run: store, models, trainers, agent, logging and resumable state. `run()` does the work."""

    def __init__(self, options: TrainAgentConfig, config: DeltaIrisConfig | None = None) -> None:
        """`config` replaces the preset of a fresh run (e.g. a tiny config with fewer steps)."""
        self.options, self.config, self.run_dir, resuming = resolve_run(options, config)
        opts, cfg, dyna = self.options, self.config, self.config.dyna
        apply_threads(opts.threads)
        self.device = resolve_device(opts.device)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        run_report.write_json(
            self.run_dir / "config.json",
            {"run": dataclasses.asdict(opts), "model": json.loads(cfg.to_json())},
        )
        random.seed(opts.seed)
        np.random.seed(opts.seed)
        torch.manual_seed(opts.seed)
        self.store = EpisodeStore.create(
            self.run_dir / "store", env_id=cfg.env_id, exist_ok=True, num_actions=cfg.world_model.num_actions
        )
        self.store.require_intact()  # a resumed run: never train on flipped bytes
        if opts.init_store is not None:  # once; a copy cut short by a kill is redone
            copied = seed_store(self.store, opts.init_store, "train", progress=opts.progress)
            if copied:
                print(f"seeded {self.store.root} with {copied} episodes of {opts.init_store}")
        if self.config.world_model.num_achievements:
            require_unlock_steps(self.store, "train")  # the loop's own collection records them
            if cfg.world_model.unlock_targets == "every":
                require_event_steps(self.store, "train")
        self.warm = opts.init_from is not None
        """Warm-started: epoch 1 is a regular epoch (agent's policy, per-epoch budgets, counts updated)."""
        self.components = build_components(cfg).to(self.device)
        bf16 = cfg.autocast_bf16
        self.tok_trainer = TokenizerTrainer(self.components.tokenizer, cfg.tokenizer_optim, self.device, bf16)
        self.wm_trainer = WorldModelTrainer(
            self.components.world_model, self.components.tokenizer, cfg.world_model_optim, self.device, bf16
        )
        self.sampler = SegmentSampler(self.store, "train", alpha=cfg.sampler.alpha, seed=opts.seed)
        ac = cfg.actor_critic
        self.starts = StoreStarts(self.sampler, burn_in=ac.dream_burn_in, newest=ac.starts_newest_episodes,
                                  late_fraction=ac.late_start_fraction, late_from=ac.late_start_step)
        self.agent = make_agent(
            opts.agent,
            cfg,
            self.components.tokenizer,
            self.components.world_model,
            self.starts,
            self.device,
            opts.seed,
            self.run_dir / "tensorboard" / "sb3",
        )
        self.agent.progress = opts.progress
        if self.warm and not resuming:
            loaded = load_weights(opts.init_from, {**self.components.modules(), **self.agent.modules()}, cfg)
            if "actor_critic" in loaded:
                self.agent.weights_loaded()
            print(f"warm start: loaded {', '.join(loaded)} from {opts.init_from}")
        self.env_kwargs = split_env_kwargs(self.config.env_id, "train", dyna.env_length)
        self.test_env_kwargs = split_env_kwargs(self.config.env_id, "test", dyna.env_length)
        self.state = RunState(self.run_dir)
        self.progress = RunProgress()
        self.frames_at_state = seeded_frames(self.store)  # train frames before this run's first collect
        if resuming and self.state.exists():
            self._load_state()
        self.progress.restarts += int(resuming)
        self.writer = SummaryWriter(str(self.run_dir / "tensorboard"))  # flushed after every phase
        self.collector: Collector | None = None

    # ------------------------------------------------------------------ state
    def _modules(self) -> dict:
        return {**self.components.modules(), **self.agent.state_modules()}

    def _optimizers(self) -> dict:
        return {
            "tokenizer": self.tok_trainer.optimizer,
            "world_model": self.wm_trainer.optimizer,
            **self.agent.optimizers(),
        }

    def _save_state(self) -> None:
        self.frames_at_state = self.store.num_frames("train")
        extra = {
            "agent_name": self.agent.name,
            "steps": {"tokenizer": self.tok_trainer.steps, "world_model": self.wm_trainer.steps},
            "agent": self.agent.state_extra(),
            "sampler": self.sampler.state_dict(),
            "rng": rng_state(),
            "store_frames": self.frames_at_state,
        }
        self.state.save(self.progress, self._modules(), self._optimizers(), extra)

    def _load_state(self) -> None:
        self.progress, extra = self.state.load(self._modules(), self._optimizers())
        if extra["agent_name"] != self.agent.name:
            raise ValueError(
                f"{self.state.path}: saved for agent {extra['agent_name']!r}, not {self.agent.name!r}"
            )
        self.tok_trainer.steps = extra["steps"]["tokenizer"]
        self.wm_trainer.steps = extra["steps"]["world_model"]
        self.agent.load_extra(extra["agent"])
        self.sampler.load_state_dict(extra["sampler"])
        set_rng_state(extra["rng"])
        self.frames_at_state = int(extra["store_frames"])
        print(f"resuming {self.run_dir} at epoch {self.progress.epoch}, finished phases {self.progress.done}")

    # ------------------------------------------------------------------ loop
    def run(self) -> Path:
        """Run the remaining epochs; returns the run directory."""
        try:
            while self.progress.epoch <= self.config.dyna.epochs:
                self._run_epoch(self.progress.epoch)
            self._write_summary()
        finally:
            if self.collector is not None:
                self.collector.env.close()
            self.writer.close()
        return self.run_dir

    def _run_epoch(self, epoch: int) -> None:
        self.progress.start_epoch()
        for phase in PHASES:
            if phase in self.progress.done:
                continue
            start = time.perf_counter()
            getattr(self, f"_{phase}")(epoch)
            seconds = time.perf_counter() - start
            self.writer.add_scalar(f"time/{phase}_s", seconds, epoch)
            self.progress.finish(phase, seconds)
            self._save_state()
            self.writer.flush()

    def _from_scratch(self, epoch: int) -> bool:
        """Epoch 1 of a run not warm-started: random actions, first-epoch budgets, sampling counts untouched."""
        return epoch == 1 and not self.warm

    def _tokenizer_frozen(self) -> bool:
        """No tokenizer update after this epoch's tokenizer phase: the tokens and decodings of an episode can be
        computed once (`TokenCache`, `DecodedFrameCache`, filled lazily as episodes are sampled)."""
        return self.config.tokenizer_optim.steps_per_epoch == 0

    def _seed(self, *keys: int) -> int:
        return int(
            np.random.SeedSequence([self.options.seed, self.progress.restarts, *keys]).generate_state(1)[0]
        )

    def _collect(self, epoch: int) -> None:
        dyna = self.config.dyna
        if dyna.collect_until_epoch is not None and epoch > dyna.collect_until_epoch:
            return
        first = self._from_scratch(epoch)
        target = dyna.collect_steps_first_epoch if first else dyna.collect_steps_per_epoch
        collected = self.store.num_frames("train") - self.frames_at_state  # > 0 after a kill mid-collect
        remaining = target - collected
        if remaining <= 0:
            return
        if self.collector is None:
            seed = spawn_env_seeds(self._seed(0), 1)[0]
            env = make_real_vector_env(
                self.config.env_id,
                dyna.num_train_envs,
                seed=seed,
                vectorization_mode=dyna.vectorization,
                **self.env_kwargs,
            )
            self.collector = Collector(env, self.store, "train", flush_every=dyna.flush_every)
        n, num_actions = dyna.num_train_envs, self.config.actor_critic.num_actions
        if first:
            policy = RandomPolicy(num_actions, seed=self._seed(1, epoch))
        else:
            acting = self.agent.policy(n, seed=self._seed(2, epoch))
            arm = getattr(acting, "arm_burn_in", None)
            if arm is not None and self.collector.total_steps > 0:
                arm(*self.collector.recent_frames(self.config.actor_critic.burn_in))
            policy = exploring_policy(acting, dyna, n, num_actions, seeds=(self._seed(3, epoch), self._seed(4, epoch)))
        report = self.collector.collect(policy, num_steps=remaining, progress=self.options.progress)
        headline = dyna_records.log_collect(self.writer, report, self.store.num_frames("train"), epoch)
        self.progress.epoch_metrics.update(headline)

    def _train_component(self, epoch: int, name: str, trainer, start_epoch: int) -> None:
        if epoch < start_epoch:
            return
        optim = trainer.config
        first = self._from_scratch(epoch)
        steps = optim.steps_first_epoch if first else optim.steps_per_epoch
        results = []
        events = self.config.sampler.event_fraction if name == "world_model" else 0.0
        if name == "world_model":  # the readout undoes the prior of event-balanced batches from this store
            set_event_prior_shift(self.config, EventIndex(self.store) if events > 0 else None)
        for _ in tqdm(range(steps), desc=f"epoch {epoch} {name}", disable=not self.options.progress):
            batch = self.sampler.sample(
                name, optim.batch_size, optim.seq_len, update_counts=not first, event_fraction=events
            )
            results.append(trainer.train_step(batch))
        run_report.log_scalars(self.writer, f"train/{name}", mean_metrics(results), epoch)

    def _tokenizer(self, epoch: int) -> None:
        self._train_component(epoch, "tokenizer", self.tok_trainer, self.config.dyna.tokenizer_start_epoch)

    def _world_model(self, epoch: int) -> None:
        if self._tokenizer_frozen() and self.wm_trainer.token_cache is None:
            self.wm_trainer.use_frozen_tokenizer(self.store)
        self._train_component(epoch, "world_model", self.wm_trainer, self.config.dyna.world_model_start_epoch)

    def _agent(self, epoch: int) -> None:
        if epoch < self.config.dyna.agent_start_epoch:
            return
        metrics = self.agent.train_in_dream(update_counts=not self._from_scratch(epoch))
        real = self.progress.epoch_metrics.get("collect_reward_per_step")
        dyna_records.log_agent(self.writer, metrics, real, epoch)
        if "imagined_return" in metrics:
            self.progress.epoch_metrics["imagined_return"] = metrics["imagined_return"]

    def _eval(self, epoch: int) -> None:
        dyna = self.config.dyna
        if epoch % dyna.eval_every != 0 and epoch != dyna.epochs:
            return
        policy = self.agent.policy(
            dyna.num_test_envs, temperature=dyna.eval_temperature, seed=self._seed(4, epoch)
        )
        evaluation = evaluate_policy(
            policy,
            self.config.env_id,
            dyna.num_test_envs,
            dyna.eval_episodes,
            seed=self._seed(5, epoch),
            vectorization_mode=dyna.vectorization,
            progress=self.options.progress,
            **self.test_env_kwargs,
        )
        frames, env_id = self.store.num_frames("train"), self.config.env_id
        run_report.log_evaluation(self.writer, evaluation, epoch, env_id)
        record = dyna_records.eval_record(env_id, evaluation, epoch, frames, self.agent.name)
        run_report.write_json(run_report.eval_path(self.run_dir, epoch), record)
        imagined = self.progress.epoch_metrics.get("imagined_return")
        self.progress.evals.append(dyna_records.eval_row(env_id, evaluation, epoch, frames, imagined))
        self._write_summary()

    def _checkpoint(self, epoch: int) -> None:
        ac = self.config.actor_critic
        bank = make_start_bank(self.store, num=32, burn_in=ac.dream_burn_in, seed=self.options.seed)
        provenance = {
            "epochs": epoch,
            "train_frames": self.store.num_frames("train"),
            "train_episodes": self.store.num_episodes("train"),
            "agent": self.agent.name,
            "agent_steps": self.agent.steps,
            "tokenizer_steps": self.tok_trainer.steps,
            "world_model_steps": self.wm_trainer.steps,
            "run_dir": str(self.run_dir),
        }
        latest = save_checkpoint(
            self.run_dir / "latest.safetensors",
            self.config,
            {**self.components.modules(), **self.agent.modules()},
            extra_tensors=bank.to_tensors(),
            provenance=provenance,
        )
        keep = self.config.dyna.keep_every
        if keep and (epoch % keep == 0 or epoch == self.config.dyna.epochs):
            atomic_write(run_report.epoch_checkpoint_path(self.run_dir, epoch), [latest.read_bytes()])

    def _write_summary(self) -> None:
        header = {
            "preset": self.config.preset,
            "agent": self.agent.name,
            "env": self.config.env_id,
            "device": str(self.device),
            "seed": self.options.seed,
            "epochs planned": self.config.dyna.epochs,
            "real frames collected": self.store.num_frames("train"),
        }
        run_report.write_summary(self.run_dir, self.progress, header, self.config.env_id)


def train_agent(options: TrainAgentConfig, config: DeltaIrisConfig | None = None) -> Path:
    """Run (or resume) the Dyna loop described by `options`; returns the run directory."""
    return DynaLoop(options, config).run()
