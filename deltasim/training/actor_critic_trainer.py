"""One actor-critic update in imagination (facts sheet 4.2), rolled out in the dream vector env itself.

The trainer owns ONE `DreamVectorEnv` in tensor mode with `num_envs` = the batch size, built on the live
tokenizer and world model (eval mode, no gradient through the env). Per update it samples real segments of
burn_in + 1 frames, resets every dream row from them (`reset(options={"starts": ...})`), burns the online and
target LSTMs in on the first burn_in frames (padding masked), and imagines `horizon` steps from the last,
real frame with `rollout_loss`. With `world_model_burn_in` (beyond the paper) the segments are that long and prime
the world model, and the LSTMs burn in on the last burn_in of them. The target network is Polyak-averaged after the loss and before the Adam step.
There is no second imagination code path: SB3 agents and this trainer step the same env class.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium.vector import AutoresetMode

from deltasim.config import ActorCriticConfig
from deltasim.dream.dream_env import DreamVectorEnv
from deltasim.dream.starts import StartBank, StartContexts, StartSource
from deltasim.models.actor_critic import ActorCritic, frames_from_uint8, make_target_network, polyak_update
from deltasim.models.cnn_inference import training_layout
from deltasim.training.actor_critic_loss import rollout_loss
from deltasim.training.component_trainer import StepResult
from deltasim.training.optim import optimizer_step


class ActorCriticTrainer:
    """Adam on the online actor-critic, a Polyak target, and a tensor-mode dream env of `batch_size` rows."""

    def __init__(
        self,
        actor_critic: ActorCritic,
        tokenizer: torch.nn.Module,
        world_model: torch.nn.Module,
        starts: StartSource,
        config: ActorCriticConfig,
        device: torch.device | str = "cpu",
        seed: int = 0,
    ) -> None:
        if config.horizon < 1 or config.batch_size < 1 or config.burn_in < 0:
            raise ValueError(
                f"ActorCriticTrainer: need horizon >= 1, batch_size >= 1, burn_in >= 0; got {config.horizon}, "
                f"{config.batch_size}, {config.burn_in}"
            )
        max_blocks = world_model.config.transformer.max_blocks
        if config.dream_burn_in < config.burn_in or config.dream_burn_in + 1 > max_blocks:
            raise ValueError(
                f"ActorCriticTrainer: world_model_burn_in ({config.dream_burn_in}) must be at least burn_in "
                f"({config.burn_in}) and leave the world model's context ({max_blocks} blocks) a block to imagine in"
            )
        self.device = torch.device(device)
        self.config = config
        self.online = actor_critic.to(self.device)
        self.target = make_target_network(self.online)
        fast = [] if self.online.unlocked_proj is None else list(self.online.unlocked_proj.parameters())
        rest = [p for p in self.online.parameters() if all(p is not q for q in fast)]
        groups = [{"params": rest}] + ([{"params": fast, "lr": config.lr * config.unlocked_lr_scale}] if fast else [])
        self.optimizer = torch.optim.Adam(groups, lr=config.lr)
        self.starts = starts
        self.tokenizer, self.world_model = tokenizer, world_model
        memory = getattr(world_model, "num_achievements", 0)
        if config.unlocked_input and config.unlocked_input != memory:
            raise ValueError(
                f"ActorCriticTrainer: the actor-critic reads {config.unlocked_input} unlocked achievements but the "
                f"world model's achievement memory tracks {memory} (WorldModelConfig.num_achievements)"
            )
        # horizon + 1: no row is truncated inside a rollout. DISABLED: a terminated row dreams on (its steps
        # after the first end are masked in the loss) instead of re-encoding and re-priming a new start.
        self.env = DreamVectorEnv(
            tokenizer,
            world_model,
            starts,
            num_envs=config.batch_size,
            device=self.device,
            horizon=config.horizon + 1,
            autoreset_mode=AutoresetMode.DISABLED,
            tensor_mode=True,
            render_mode=None,
        )
        self.env.generator.manual_seed(seed)
        self.env.np_random = np.random.default_rng(seed)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed + 1)
        self._rng = np.random.default_rng(seed + 2)
        self.steps = 0
        self.cpu_layout = True
        """On CPU, the actor-critic's encoder trains channels_last with the fused GroupNorm + SiLU kernel
        (`cnn_inference.training_layout`); False: PyTorch's NCHW ops."""

    def sample_contexts(self) -> StartContexts:
        """`batch_size` real contexts of burn_in transitions from the start source."""
        return self.starts.sample(self.config.batch_size, self._rng)

    def train_step(self, contexts: StartContexts | None = None) -> StepResult:
        """One update: imagine from `contexts` (sampled when None), Polyak the target, step Adam."""
        # tokenizer and world model are frozen here: one layout switch; the actor-critic's encoder trains in it
        with self.env.cnn_layout(), training_layout(self.online, self.target, device=self.device,
                                                    enabled=self.cpu_layout):
            return self._train_step(contexts)

    def _train_step(self, contexts: StartContexts | None) -> StepResult:
        config, b = self.config, self.config.batch_size
        contexts = self.sample_contexts() if contexts is None else contexts
        if len(contexts) != b or contexts.burn_in != config.dream_burn_in:
            raise ValueError(
                f"ActorCriticTrainer.train_step: need {b} contexts of {config.dream_burn_in} burn-in transitions, "
                f"got {len(contexts)} of {contexts.burn_in}"
            )
        self.tokenizer.eval()
        self.world_model.eval()
        self.env.starts = StartBank(contexts)
        obs, _ = self.env.reset(options={"starts": contexts})  # (B, 64, 64, 3) uint8: the last, real frame
        lstm_contexts = contexts.last(config.burn_in)  # the LSTMs read the last burn_in of the world model's
        past = lstm_contexts.float_frames(self.device)[:, :-1]  # (B, n, 3, 64, 64)
        past_mask = lstm_contexts.mask[:, :-1].to(self.device)  # (B, n)
        past_unlocked = None
        if config.unlocked_input:  # (B, n, A): unlocked before each burn-in frame's action
            past_unlocked = lstm_contexts.unlocked_bits(config.unlocked_input, self.device)[:, :-1]
        online_state = self.online.burn_in(past, past_mask, self.online.initial_state(b), past_unlocked)
        target_state = self.target.burn_in(past, past_mask, self.target.initial_state(b), past_unlocked)

        imagined = torch.zeros(b, device=self.device)  # undiscounted reward up to the first end
        alive = torch.ones(b, dtype=torch.bool, device=self.device)

        def step_fn(actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
            nonlocal imagined, alive
            next_obs, rewards, terminated, _, _ = self.env.step(actions)
            imagined = imagined + rewards * alive
            alive = alive & ~terminated
            return frames_from_uint8(next_obs, self.device), rewards, terminated

        self.online.train()
        losses = rollout_loss(
            self.online,
            self.target,
            frames_from_uint8(obs, self.device),
            step_fn,
            config.horizon,
            config,
            online_state,
            target_state,
            self.generator,
            (lambda: self.env.dream.unlocked) if config.unlocked_input else None,
        )
        polyak_update(self.target, self.online, config.tau)
        grad_norm = optimizer_step(losses.total, self.online, self.optimizer, config.grad_clip)
        self.online.eval()
        self.steps += 1
        metrics = dict(losses.metrics)
        metrics["imagined_return"] = float(imagined.mean())
        return StepResult(loss=float(losses.total.detach()), grad_norm=grad_norm, metrics=metrics)

    # ------------------------------------------------------------------ resume
    def state_extra(self) -> dict[str, Any]:
        """JSON-serialisable counters and RNG states (the modules and optimizer are saved separately)."""
        return {
            "steps": self.steps,
            "generator": self.generator.get_state().tolist(),
            "env_generator": self.env.generator.get_state().tolist(),
            "env_np_random": self.env.np_random.bit_generator.state,
            "rng": self._rng.bit_generator.state,
        }

    def load_extra(self, extra: dict[str, Any]) -> None:
        """Restore what `state_extra` returned."""
        self.steps = int(extra["steps"])
        self.generator.set_state(torch.tensor(extra["generator"], dtype=torch.uint8))
        self.env.generator.set_state(torch.tensor(extra["env_generator"], dtype=torch.uint8))
        self.env.np_random.bit_generator.state = extra["env_np_random"]
        self._rng.bit_generator.state = extra["rng"]
