"""The CNN + LSTM actor-critic that learns in imagination (facts sheet 4.1).

Frames in [0, 1] go through a FrameEncoder (half the tokenizer's width), are flattened (h w c) and fed,
one frame per step, to an LSTMCell. Two linear heads read the hidden state: the actor (action logits) and
the critic (two-hot logits over symlog values, or a scalar for the Atari variant), the critic zero-initialised
so that every value starts at 0. The recurrent state is explicit and batched (`LSTMState`): the module keeps
no hidden state of its own, so the same network serves real-env acting, burn-in and imagined rollouts.
The target network is a frozen deep copy updated by Polyak averaging (`make_target_network`, `polyak_update`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
from einops import rearrange
from torch import nn

from deltasim.config import PRESETS, ActorCriticConfig, make_config
from deltasim.models.conv import FrameEncoder
from deltasim.models.sampling import sample_categorical
from deltasim.models.two_hot import TwoHot

FRAME_SHAPE = (3, 64, 64)
"""(C, H, W) of one input frame."""


def actor_critic_preset(preset: str) -> ActorCriticConfig:
    """The actor-critic config of a preset: `paper` (reference sizes), `cpu` (8-wide CNN, LSTM 256) or `tiny`."""
    if preset not in PRESETS:
        raise ValueError(f"unknown actor-critic preset {preset!r}; choose one of {sorted(PRESETS)}")
    return make_config(preset).actor_critic


@dataclass
class LSTMState:
    """Batched LSTMCell state; each row is one environment."""

    hx: torch.Tensor
    """Hidden state (B, D); the heads read it."""
    cx: torch.Tensor
    """Cell state (B, D)."""

    @property
    def batch_size(self) -> int:
        """Number of rows B."""
        return self.hx.shape[0]

    def detach(self) -> LSTMState:
        """The same values, cut from the autograd graph."""
        return LSTMState(self.hx.detach(), self.cx.detach())


@dataclass
class ActorCriticOutput:
    """One step of the network."""

    logits: torch.Tensor
    """Action logits (B, A)."""
    value_logits: torch.Tensor
    """Critic outputs (B, 255) two-hot logits, or (B, 1) for the scalar critic."""
    value: torch.Tensor
    """Decoded value estimate (B,)."""
    state: LSTMState
    """The LSTM state after reading this frame."""


def frames_from_uint8(obs: np.ndarray | torch.Tensor, device: torch.device | str = "cpu") -> torch.Tensor:
    """Real-env observations uint8 (B, 64, 64, 3) -> float frames (B, 3, 64, 64) in [0, 1] on `device`."""
    x = torch.as_tensor(obs, device=device)
    if x.dtype != torch.uint8 or x.ndim != 4 or tuple(x.shape[1:]) != (64, 64, 3):
        raise ValueError(f"frames_from_uint8: expected uint8 (B, 64, 64, 3), got {x.dtype} {tuple(x.shape)}")
    return rearrange(x, "b h w c -> b c h w").float().div_(255.0)


def _check_frames(frames: torch.Tensor, leading: int, where: str) -> None:
    if not frames.is_floating_point():
        raise ValueError(
            f"{where}: frames must be float in [0, 1], got {frames.dtype} (use frames_from_uint8)"
        )
    if frames.ndim != leading + 3 or tuple(frames.shape[leading:]) != FRAME_SHAPE:
        dims = "(B, 3, 64, 64)" if leading == 1 else "(B, n, 3, 64, 64)"
        raise ValueError(f"{where}: frames must be {dims}, got {tuple(frames.shape)}")


class ActorCritic(nn.Module):
    """Pixels -> FrameEncoder -> LSTMCell -> (actor logits, critic logits); the state is passed explicitly."""

    def __init__(self, config: ActorCriticConfig) -> None:
        super().__init__()
        if config.num_actions < 1:
            raise ValueError(f"ActorCritic: num_actions must be >= 1, got {config.num_actions}")
        if config.critic not in ("two_hot", "scalar"):
            raise ValueError(f"ActorCritic: critic must be 'two_hot' or 'scalar', got {config.critic!r}")
        self.config = config
        self.encoder = FrameEncoder(FRAME_SHAPE[0], config.encoder_latent_dim, config.encoder)
        side = FRAME_SHAPE[1] // 2 ** sum(config.encoder.downsample)
        self.feature_dim = side * side * config.encoder_latent_dim
        if config.unlocked_input < 0:
            raise ValueError(f"ActorCritic: unlocked_input must be >= 0, got {config.unlocked_input}")
        self.unlocked_proj: nn.Linear | None = None
        if config.unlocked_input:  # beyond the paper: the episode's unlocked achievements, added to the features
            self.unlocked_proj = nn.Linear(config.unlocked_input, self.feature_dim)
            nn.init.zeros_(self.unlocked_proj.weight)
            nn.init.zeros_(self.unlocked_proj.bias)
        self.lstm = nn.LSTMCell(self.feature_dim, config.lstm_dim)
        self.actor = nn.Linear(config.lstm_dim, config.num_actions)
        critic_out = config.value_bins if config.critic == "two_hot" else 1
        self.critic = nn.Linear(config.lstm_dim, critic_out)
        nn.init.zeros_(self.critic.weight)
        nn.init.zeros_(self.critic.bias)
        self.two_hot = TwoHot(config.value_bins, *config.value_range)

    @property
    def device(self) -> torch.device:
        """Where the parameters live."""
        return self.actor.weight.device

    def initial_state(self, batch_size: int, device: torch.device | str | None = None) -> LSTMState:
        """All-zero state for `batch_size` rows (on the parameters' device unless given)."""
        device = self.device if device is None else device
        zeros = torch.zeros(batch_size, self.config.lstm_dim, device=device)
        return LSTMState(zeros, zeros.clone())

    def reset_rows(self, state: LSTMState, mask: torch.Tensor) -> LSTMState:
        """Zero the rows where `mask` (B,) is True (finished episodes); the others are kept."""
        if mask.shape != (state.batch_size,):
            raise ValueError(f"reset_rows: mask must be ({state.batch_size},), got {tuple(mask.shape)}")
        keep = (~mask.bool()).unsqueeze(1).to(state.hx.dtype)  # (B, 1)
        return LSTMState(state.hx * keep, state.cx * keep)

    def decode_value(self, value_logits: torch.Tensor) -> torch.Tensor:
        """Critic outputs (..., 255 | 1) -> scalar values (...)."""
        if self.config.critic == "two_hot":
            return self.two_hot.decode(value_logits)
        return value_logits.squeeze(-1)

    def _step(self, features: torch.Tensor, state: LSTMState) -> LSTMState:
        hx, cx = self.lstm(features, (state.hx, state.cx))
        return LSTMState(hx, cx)

    def _encode(self, frames: torch.Tensor) -> torch.Tensor:  # (N, 3, 64, 64) -> (N, feature_dim)
        return rearrange(self.encoder(frames), "n c h w -> n (h w c)")

    @property
    def reads_unlocked(self) -> bool:
        """Whether the policy reads the episode's unlocked achievements (`ActorCriticConfig.unlocked_input`)."""
        return self.unlocked_proj is not None

    def _unlocked_features(self, unlocked: torch.Tensor | None, lead: tuple[int, ...], where: str) -> torch.Tensor | None:
        """unlocked (*lead, A) bool/float -> (*lead, feature_dim), or None for a frames-only net (bits ignored)."""
        if self.unlocked_proj is None:
            return None
        a = self.config.unlocked_input
        if unlocked is None:
            raise ValueError(f"{where}: this actor-critic reads the unlocked achievements (unlocked_input={a}); "
                             f"pass unlocked {lead + (a,)}")
        if tuple(unlocked.shape) != lead + (a,):
            raise ValueError(f"{where}: unlocked must be {lead + (a,)}, got {tuple(unlocked.shape)}")
        return self.unlocked_proj(unlocked.to(self.unlocked_proj.weight.dtype))

    def forward(
        self, frames: torch.Tensor, state: LSTMState, unlocked: torch.Tensor | None = None
    ) -> ActorCriticOutput:
        """Read one frame per row: frames (B, 3, 64, 64) float in [0, 1] -> logits, values, new state.
        `unlocked` (B, A): the achievements each row's episode has unlocked before this frame's action (needed
        when the net reads them, ignored otherwise)."""
        _check_frames(frames, 1, "ActorCritic.forward")
        if frames.shape[0] != state.batch_size:
            raise ValueError(
                f"ActorCritic.forward: {frames.shape[0]} frames but the state has {state.batch_size} rows"
            )
        features = self._encode(frames)  # (B, F)
        extra = self._unlocked_features(unlocked, (frames.shape[0],), "ActorCritic.forward")
        state = self._step(features if extra is None else features + extra, state)
        value_logits = self.critic(state.hx)  # (B, 255 | 1)
        return ActorCriticOutput(self.actor(state.hx), value_logits, self.decode_value(value_logits), state)

    @torch.no_grad()
    def burn_in(
        self, frames: torch.Tensor, mask: torch.Tensor | None, state: LSTMState, unlocked: torch.Tensor | None = None
    ) -> LSTMState:
        """Feed n real frames (B, n, 3, 64, 64) in order; where mask (B, n) is False (padding) the row's
        state is left unchanged; `unlocked` (B, n, A) as in `forward`. No gradient."""
        _check_frames(frames, 2, "ActorCritic.burn_in")
        b, n = frames.shape[:2]
        if b != state.batch_size:
            raise ValueError(f"ActorCritic.burn_in: {b} rows of frames but the state has {state.batch_size}")
        if mask is not None and mask.shape != (b, n):
            raise ValueError(f"ActorCritic.burn_in: mask must be ({b}, {n}), got {tuple(mask.shape)}")
        if n == 0:
            return state
        features = rearrange(
            self._encode(rearrange(frames, "b n c h w -> (b n) c h w")), "(b n) f -> b n f", b=b
        )  # (B, n, F)
        extra = self._unlocked_features(unlocked, (b, n), "ActorCritic.burn_in")
        if extra is not None:
            features = features + extra
        for i in range(n):
            new = self._step(features[:, i], state)
            if mask is None:
                state = new
            else:
                real = mask[:, i].bool().unsqueeze(1)  # (B, 1)
                state = LSTMState(torch.where(real, new.hx, state.hx), torch.where(real, new.cx, state.cx))
        return state

    @torch.no_grad()
    def act(
        self,
        frames: torch.Tensor,
        state: LSTMState,
        epsilon: float = 0.0,
        temperature: float = 1.0,
        greedy: bool = False,
        generator: torch.Generator | None = None,
        unlocked: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, LSTMState]:
        """Actions (B,) int64 for the real env and the new state. Sampled from softmax(logits / temperature)
        (argmax when `greedy`); each row independently takes a uniform random action with probability epsilon.
        `unlocked` (B, A) as in `forward`."""
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"act: epsilon must be in [0, 1], got {epsilon}")
        if not greedy and temperature <= 0:
            raise ValueError(f"act: temperature must be > 0 (or use greedy=True), got {temperature}")
        out = self(frames, state, unlocked)
        if greedy:
            actions = out.logits.argmax(dim=-1)
        else:
            actions = sample_categorical(out.logits / temperature, generator)  # (B,), no host sync
        if epsilon > 0:
            b, device = actions.shape[0], actions.device
            rng_device = generator.device if generator is not None else device
            explore = torch.rand(b, generator=generator, device=rng_device).to(device) < epsilon
            random = torch.randint(self.config.num_actions, (b,), generator=generator, device=rng_device)
            actions = torch.where(explore, random.to(device), actions)
        return actions, out.state


def make_target_network(online: ActorCritic) -> ActorCritic:
    """A deep copy of `online` (CNN, LSTM, both heads) with requires_grad off, for baselines and bootstraps."""
    target = copy.deepcopy(online)
    target.requires_grad_(False)
    return target


@torch.no_grad()
def polyak_update(target: nn.Module, online: nn.Module, tau: float) -> None:
    """In place: target <- tau * target + (1 - tau) * online, for every parameter and floating buffer."""
    if not 0.0 <= tau <= 1.0:
        raise ValueError(f"polyak_update: tau must be in [0, 1], got {tau}")
    t_params, o_params = list(target.parameters()), list(online.parameters())
    if len(t_params) != len(o_params):
        raise ValueError(f"polyak_update: target has {len(t_params)} parameters, online {len(o_params)}")
    for t, o in zip(t_params, o_params, strict=True):
        if t.shape != o.shape:
            raise ValueError(f"polyak_update: shape mismatch {tuple(t.shape)} vs {tuple(o.shape)}")
        t.lerp_(o, 1.0 - tau)
    for t, o in zip(target.buffers(), online.buffers(), strict=True):
        if t.is_floating_point():
            t.lerp_(o, 1.0 - tau)
        else:
            t.copy_(o)
