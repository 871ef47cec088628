"""The agents of the Dyna loop: the native LSTM actor-critic or any Stable-Baselines3 algorithm, both trained in
the dream vector env and acting in the real env through the collector's policy protocol.

An agent exposes the same small surface to the loop (`DreamAgent`): `train_in_dream()` for one epoch's
learning, `policy(num_envs, ...)` to act in real envs, and its modules, optimizers and counters for the
checkpoint and the resumable run state (no pickle: SB3 policies are saved as state dicts, rebuilt on resume).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from einops import rearrange
from torch import nn
from tqdm.auto import tqdm

from deltasim.config import DeltaIrisConfig
from deltasim.dream.starts import StoreStarts
from deltasim.models.actor_critic import ActorCritic, LSTMState, frames_from_uint8
from deltasim.training.actor_critic_trainer import ActorCriticTrainer
from deltasim.training.sb3_agent import SB3Agent, SB3Policy, sb3_algorithm  # noqa: F401  (re-exported)


class DreamAgent(Protocol):
    """What the Dyna loop needs from an agent."""

    name: str
    """`native` or `sb3:<Algorithm>`."""

    def train_in_dream(self, update_counts: bool) -> dict[str, float]:
        """One epoch of learning in imagination; returns averaged metrics (`imagined_return` among them)."""
        ...

    def policy(self, num_envs: int, temperature: float = 1.0, seed: int = 0):
        """A collector policy `(N, 64, 64, 3) uint8 -> (N,) int64` acting in real envs."""
        ...

    def modules(self) -> dict[str, nn.Module]:
        """Modules for the checkpoint, by prefix."""
        ...

    def state_modules(self) -> dict[str, nn.Module]:
        """Modules for the run state (the checkpoint's plus e.g. a target network)."""
        ...

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """Optimizers for the run state, by name."""
        ...

    def state_extra(self) -> dict[str, Any]:
        """JSON-serialisable counters and RNG states."""
        ...

    def load_extra(self, extra: dict[str, Any]) -> None:
        """Restore `state_extra()`."""
        ...


class ActorCriticPolicy:
    """The LSTM actor-critic acting on raw real frames, one LSTM step per env step (facts sheet 4.3).

    `arm_burn_in(frames, mask)` makes the next call first burn the zeroed state in on those frames (the last
    stored frames of each running episode); `reset(indices)` zeroes the rows of envs that start an episode.
    """

    def __init__(self, net: ActorCritic, temperature: float = 1.0, seed: int = 0) -> None:
        self.net, self.temperature = net, temperature
        self.device = net.device
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed)
        self.state: LSTMState | None = None
        self._burn_in: tuple[np.ndarray, np.ndarray] | None = None
        self.unlocked: torch.Tensor | None = None
        """(N, A) bool: each env's unlocked achievements, from `observe_infos` (nets with `unlocked_input`)."""

    def arm_burn_in(self, frames: np.ndarray, mask: np.ndarray) -> None:
        """frames uint8 (N, n, 64, 64, 3), mask bool (N, n): burned in before the next action."""
        self._burn_in = (frames, mask)

    def observe_infos(self, infos: dict) -> None:
        """Read each env's unlocked achievements (`infos["achievements_vector"]` (N, A) counts > 0) for a net
        that reads them; a no-op for a frames-only net."""
        if not self.net.reads_unlocked:
            return
        vector = infos.get("achievements_vector")
        if vector is None:
            raise ValueError("ActorCriticPolicy: this actor-critic reads the unlocked achievements, but the env's "
                             "info has no 'achievements_vector'")
        self.unlocked = torch.as_tensor(np.asarray(vector) > 0, device=self.device)

    def _unlocked_for(self, n: int) -> torch.Tensor | None:
        if not self.net.reads_unlocked:
            return None
        if self.unlocked is None or self.unlocked.shape[0] != n:
            raise ValueError(f"ActorCriticPolicy: this actor-critic reads the unlocked achievements; call "
                             f"observe_infos with the env's info of these {n} observations first")
        return self.unlocked

    def reset(self, env_indices: np.ndarray) -> None:
        """Zero the LSTM rows of `env_indices`."""
        if self.state is None:
            return
        mask = torch.zeros(self.state.batch_size, dtype=torch.bool, device=self.device)
        mask[torch.as_tensor(env_indices, dtype=torch.long, device=self.device)] = True
        self.state = self.net.reset_rows(self.state, mask)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Sampled actions (N,) for observations (N, 64, 64, 3) uint8."""
        frames = frames_from_uint8(obs, self.device)  # (N, 3, 64, 64)
        n = frames.shape[0]
        if self.state is None or self.state.batch_size != n:
            self.state = self.net.initial_state(n)
        unlocked = self._unlocked_for(n)  # (N, A) | None
        if self._burn_in is not None:
            past, mask = self._burn_in
            self._burn_in = None
            if past.shape[:2] != (n, mask.shape[1]) or mask.shape[0] != n:
                raise ValueError(
                    f"ActorCriticPolicy: burn-in frames {past.shape} / mask {mask.shape} do not "
                    f"match {n} envs"
                )
            past_frames = rearrange(torch.as_tensor(past, device=self.device), "b t h w c -> b t c h w")
            mask_t = torch.as_tensor(mask, device=self.device)
            past_unlocked = None if unlocked is None else unlocked.unsqueeze(1).expand(-1, mask.shape[1], -1)
            self.state = self.net.burn_in(past_frames.float() / 255.0, mask_t, self.net.initial_state(n),
                                          past_unlocked)  # the current unlocked set stands in for the past's
        actions, self.state = self.net.act(
            frames, self.state, temperature=self.temperature, generator=self.generator, unlocked=unlocked
        )
        return actions.cpu().numpy()


def mean_metrics(results) -> dict[str, float]:
    """Average loss, grad norm and metrics over a list of `StepResult`s."""
    sums: dict[str, float] = defaultdict(float)
    for r in results:
        sums["loss"] += r.loss
        sums["grad_norm"] += r.grad_norm
        for k, v in r.metrics.items():
            sums[k] += v
    return {k: v / max(len(results), 1) for k, v in sums.items()}


class NativeAgent:
    """The paper's CNN + LSTM actor-critic, trained by `ActorCriticTrainer` in the tensor-mode dream env."""

    name = "native"

    def __init__(
        self, config: DeltaIrisConfig, tokenizer, world_model, starts: StoreStarts, device, seed: int = 0
    ):
        self.config = config.actor_critic
        net = ActorCritic(self.config)
        self.trainer = ActorCriticTrainer(net, tokenizer, world_model, starts, self.config, device, seed)
        self.starts = starts
        self.progress = False
        """Show a progress bar over each epoch's updates (the Dyna loop sets it from --progress)."""

    def train_in_dream(self, update_counts: bool) -> dict[str, float]:
        """`steps_per_epoch` actor-critic updates."""
        self.starts.update_counts = update_counts
        steps = tqdm(range(self.config.steps_per_epoch), desc="actor-critic updates in the dream",
                     disable=not self.progress, leave=False)
        return mean_metrics([self.trainer.train_step() for _ in steps])

    def policy(self, num_envs: int, temperature: float = 1.0, seed: int = 0) -> ActorCriticPolicy:
        """The online network acting in real envs (sampling at `temperature`)."""
        return ActorCriticPolicy(self.trainer.online, temperature, seed)

    def modules(self) -> dict[str, nn.Module]:
        return {"actor_critic": self.trainer.online}

    def weights_loaded(self) -> None:
        """Call after loading weights into `modules()`: the target network restarts as a copy of them."""
        self.trainer.target.load_state_dict(self.trainer.online.state_dict())

    def state_modules(self) -> dict[str, nn.Module]:
        return {"actor_critic": self.trainer.online, "actor_critic_target": self.trainer.target}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor_critic": self.trainer.optimizer}

    @property
    def steps(self) -> int:
        """Updates so far."""
        return self.trainer.steps

    def state_extra(self) -> dict[str, Any]:
        return self.trainer.state_extra()

    def load_extra(self, extra: dict[str, Any]) -> None:
        self.trainer.load_extra(extra)


def make_agent(
    spec: str,
    config: DeltaIrisConfig,
    tokenizer,
    world_model,
    starts: StoreStarts,
    device,
    seed: int = 0,
    log_dir: Path | None = None,
) -> NativeAgent | SB3Agent:
    """`native` or `sb3:<Algorithm>` (any SB3 algorithm by name, e.g. `sb3:PPO`, `sb3:A2C`, `sb3:DQN`)."""
    if spec == "native":
        return NativeAgent(config, tokenizer, world_model, starts, device, seed)
    kind, _, algorithm = spec.partition(":")
    if kind != "sb3" or not algorithm:
        raise ValueError(f"unknown agent {spec!r}; use 'native' or 'sb3:<Algorithm>' (e.g. sb3:PPO)")
    return SB3Agent(algorithm, config, tokenizer, world_model, starts, device, seed, log_dir)


class SingleEnvAgent:
    """A checkpoint's actor-critic acting on one env's observations (for `python -m deltasim play --agent`)."""

    def __init__(self, policy: ActorCriticPolicy) -> None:
        self.policy = policy

    def __call__(self, obs: np.ndarray, info: dict | None = None) -> int:
        """One uint8 (64, 64, 3) observation -> an action. `info`: the env's info of that observation (what
        `reset` / `step` returned with it; a net with `unlocked_input` needs it, or `observe_info` first)."""
        if info is not None:
            self.observe_info(info)
        return int(self.policy(obs[None])[0])

    def reset(self) -> None:
        """Forget the episode (zero the LSTM state)."""
        self.policy.state = None

    def observe_info(self, info: dict) -> None:
        """The env's info of the observation acted on next (a net with `unlocked_input` reads
        `info["achievements_vector"]` (A,) from it)."""
        if "achievements_vector" in info:
            self.policy.observe_infos({"achievements_vector": np.asarray(info["achievements_vector"])[None]})
        else:
            self.policy.observe_infos({})


def native_agent_from_checkpoint(ckpt, device: str | torch.device = "cpu", seed: int = 0) -> SingleEnvAgent:
    """The native actor-critic of a `Checkpoint` (CheckpointError if it holds none) as a single-env agent;
    its `.policy` is the batched `ActorCriticPolicy` (temperature 1, sampling generator seeded by `seed`)."""
    net = ActorCritic(ckpt.config.actor_critic)
    ckpt.load_into("actor_critic", net)
    net.to(device).eval()
    return SingleEnvAgent(ActorCriticPolicy(net, seed=seed))
