"""The agents of the Dyna loop: the native LSTM actor-critic or any Stable-Baselines3 algorithm, both trained in
the dream vector env and acting in the real env through the collector's policy protocol.

An agent exposes the same small surface to the loop (`DreamAgent`): `train_in_dream()` for one epoch's
learning, `policy(num_envs, ...)` to act in real envs, and its modules, optimizers and counters for the
checkpoint and the resumable run state (no pickle: SB3 policies are saved as state dicts, rebuilt on resume).
"""

from __future__ import annotations

import inspect
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from einops import rearrange
from gymnasium.vector import AutoresetMode
from torch import nn

from deltasim.config import DeltaIrisConfig
from deltasim.dream.dream_env import DreamVectorEnv
from deltasim.dream.starts import StoreStarts
from deltasim.models.actor_critic import ActorCritic, LSTMState, frames_from_uint8
from deltasim.training.actor_critic_trainer import ActorCriticTrainer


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

    def arm_burn_in(self, frames: np.ndarray, mask: np.ndarray) -> None:
        """frames uint8 (N, n, 64, 64, 3), mask bool (N, n): burned in before the next action."""
        self._burn_in = (frames, mask)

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
            self.state = self.net.burn_in(past_frames.float() / 255.0, mask_t, self.net.initial_state(n))
        actions, self.state = self.net.act(
            frames, self.state, temperature=self.temperature, generator=self.generator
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

    def train_in_dream(self, update_counts: bool) -> dict[str, float]:
        """`steps_per_epoch` actor-critic updates."""
        self.starts.update_counts = update_counts
        return mean_metrics([self.trainer.train_step() for _ in range(self.config.steps_per_epoch)])

    def policy(self, num_envs: int, temperature: float = 1.0, seed: int = 0) -> ActorCriticPolicy:
        """The online network acting in real envs (sampling at `temperature`)."""
        return ActorCriticPolicy(self.trainer.online, temperature, seed)

    def modules(self) -> dict[str, nn.Module]:
        return {"actor_critic": self.trainer.online}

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


class SB3Policy:
    """An SB3 model's `predict` as a collector policy (sampled actions unless `deterministic`)."""

    def __init__(self, model, deterministic: bool = False) -> None:
        self.model, self.deterministic = model, deterministic

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        actions, _ = self.model.predict(obs, deterministic=self.deterministic)
        return np.asarray(actions, dtype=np.int64)


def sb3_algorithm(name: str):
    """`stable_baselines3.<name>` (e.g. PPO, A2C, DQN); ValueError naming the known algorithms otherwise."""
    import stable_baselines3

    algo = getattr(stable_baselines3, name, None)
    if not (inspect.isclass(algo) and hasattr(algo, "learn")):
        known = [
            n
            for n in dir(stable_baselines3)
            if inspect.isclass(getattr(stable_baselines3, n))
            and hasattr(getattr(stable_baselines3, n), "learn")
        ]
        raise ValueError(f"unknown SB3 algorithm {name!r}; stable_baselines3 has {known}")
    return algo


class SB3Agent:
    """Any SB3 algorithm with `CnnPolicy`, learning in a numpy-mode `DreamVectorEnv` through `SB3VecEnv`."""

    def __init__(
        self,
        algorithm: str,
        config: DeltaIrisConfig,
        tokenizer,
        world_model,
        starts: StoreStarts,
        device,
        seed: int = 0,
        log_dir: Path | None = None,
    ) -> None:
        from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat
        from stable_baselines3.common.vec_env import VecMonitor

        from deltasim.sb3 import SB3VecEnv

        self.name = f"sb3:{algorithm}"
        dyna, ac = config.dyna, config.actor_critic
        self.starts = starts
        self.steps_per_epoch = dyna.sb3_steps_per_epoch or ac.steps_per_epoch * ac.batch_size * ac.horizon
        self.dream = DreamVectorEnv(
            tokenizer,
            world_model,
            starts,
            num_envs=dyna.sb3_num_envs,
            device=device,
            horizon=dyna.sb3_dream_horizon,
            autoreset_mode=AutoresetMode.SAME_STEP,
            render_mode=None,
        )
        self.venv = VecMonitor(SB3VecEnv(self.dream))
        algo = sb3_algorithm(algorithm)
        accepted = inspect.signature(algo.__init__).parameters
        kwargs = {
            "n_steps": dyna.sb3_n_steps,
            "batch_size": dyna.sb3_batch_size,
            "buffer_size": dyna.sb3_buffer_size,
        }
        kwargs = {k: v for k, v in kwargs.items() if k in accepted}
        self.model = algo("CnnPolicy", self.venv, device=device, seed=seed, verbose=0, **kwargs)
        outputs = [] if log_dir is None else [TensorBoardOutputFormat(str(log_dir))]
        self.model.set_logger(Logger(None if log_dir is None else str(log_dir), outputs))

    def train_in_dream(self, update_counts: bool) -> dict[str, float]:
        """`steps_per_epoch` imagined steps of `model.learn`, dream episodes restarted from fresh real starts."""
        self.starts.update_counts = update_counts
        self.model._last_obs = None  # SB3 resets the env on the next learn(): starts from the current model
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e.g. PPO's batch-size divisibility notice
            with self.dream.cnn_layout():  # the models are frozen here: convert the CNN layout once
                self.model.learn(self.steps_per_epoch, reset_num_timesteps=False)
        episodes = list(self.model.ep_info_buffer or [])
        metrics = {"timesteps": float(self.model.num_timesteps)}
        if episodes:
            metrics["imagined_return"] = float(np.mean([e["r"] for e in episodes]))
            metrics["imagined_length"] = float(np.mean([e["l"] for e in episodes]))
        return metrics

    def policy(self, num_envs: int, temperature: float = 1.0, seed: int = 0) -> SB3Policy:
        """`model.predict` on real frames (sampled, or greedy at temperature 0)."""
        return SB3Policy(self.model, deterministic=temperature == 0)

    def modules(self) -> dict[str, nn.Module]:
        return {"sb3_policy": self.model.policy}

    def state_modules(self) -> dict[str, nn.Module]:
        return self.modules()

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        found = {}
        for name, module in self.model.policy.named_modules():
            optimizer = getattr(module, "optimizer", None)
            if isinstance(optimizer, torch.optim.Optimizer):
                found[f"sb3.{name or 'policy'}"] = optimizer
        return found

    @property
    def steps(self) -> int:
        """Imagined timesteps so far."""
        return int(self.model.num_timesteps)

    def state_extra(self) -> dict[str, Any]:
        return {
            "num_timesteps": int(self.model.num_timesteps),
            "n_updates": int(getattr(self.model, "_n_updates", 0)),
            "env_np_random": self.dream.np_random.bit_generator.state,
            "env_generator": self.dream.generator.get_state().tolist(),
        }

    def load_extra(self, extra: dict[str, Any]) -> None:
        self.model.num_timesteps = int(extra["num_timesteps"])
        if hasattr(self.model, "_n_updates"):
            self.model._n_updates = int(extra["n_updates"])
        self.dream.np_random.bit_generator.state = extra["env_np_random"]
        self.dream.generator.set_state(torch.tensor(extra["env_generator"], dtype=torch.uint8))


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

    def __call__(self, obs: np.ndarray) -> int:
        """One uint8 (64, 64, 3) observation -> an action."""
        return int(self.policy(obs[None])[0])

    def reset(self) -> None:
        """Forget the episode (zero the LSTM state)."""
        self.policy.state = None


def native_agent_from_checkpoint(ckpt, device: str | torch.device = "cpu") -> SingleEnvAgent:
    """The native actor-critic of a `Checkpoint` (CheckpointError if it holds none) as a single-env agent."""
    net = ActorCritic(ckpt.config.actor_critic)
    ckpt.load_into("actor_critic", net)
    net.to(device).eval()
    return SingleEnvAgent(ActorCriticPolicy(net))
