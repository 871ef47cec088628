"""One optimisation step of one component: the tokenizer or the world model.

Both share AdamW with the decay split, bf16 autocast, gradient clipping and the logged gradient norm; they
differ only in the loss. The Dyna loop and the standalone world-model stage drive the same trainers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from deltasim.config import OptimConfig
from deltasim.data.sampler import Batch
from deltasim.models.cnn_inference import training_layout
from deltasim.training.decoded_frame_cache import DecodedFrameCache
from deltasim.training.optim import autocast, make_adamw, optimizer_step
from deltasim.training.token_cache import TokenCache


@dataclass
class StepResult:
    """What one update reports."""

    loss: float
    """Total weighted loss."""
    grad_norm: float
    """Gradient norm before clipping."""
    metrics: dict[str, float] = field(default_factory=dict)
    """Loss terms and component metrics, as floats."""


def _floats(losses) -> dict[str, float]:
    """Loss terms (the dataclass's tensor fields) and its metrics dict, as plain floats."""
    out = {}
    for name, value in vars(losses).items():
        if isinstance(value, torch.Tensor) and value.numel() == 1:
            out[name] = float(value.detach())
        elif name == "metrics":
            out.update({k: float(v) for k, v in value.items()})
    return out


class ComponentTrainer:
    """Owns a module's optimizer; subclasses say how a batch becomes a loss."""

    def __init__(self, module: nn.Module, config: OptimConfig, device: torch.device, bf16: bool) -> None:
        self.module = module
        self.config = config
        self.device = device
        self.bf16 = bf16
        self.optimizer = make_adamw(module, config)
        self.lr_scales = [group["lr_scale"] for group in self.optimizer.param_groups]
        """Each parameter group's learning-rate multiplier, fixed at construction (a resumed state keeps the order)."""
        self.steps = 0
        self.total_steps: int | None = None
        """The run's planned updates, where known: the cool-down (`cooldown_fraction`) ends there."""
        self.cpu_layout = True
        """On CPU, run each step with channels_last convolutions and the fused GroupNorm + SiLU kernel
        (`cnn_inference.training_layout`; same values to float rounding); False: PyTorch's NCHW ops."""

    def layout_modules(self) -> tuple[nn.Module, ...]:
        """The modules whose convolutions a step runs (switched to channels_last by `training_layout`)."""
        return (self.module,)

    def learning_rate(self) -> float:
        """The learning rate of the next update: linear warm-up over `warmup_steps`, then `lr`, then (with
        `total_steps` set) a linear cool-down over the last `cooldown_fraction` of the updates."""
        cfg = self.config
        scale = min(1.0, (self.steps + 1) / cfg.warmup_steps) if cfg.warmup_steps > 0 else 1.0
        if self.total_steps is not None and cfg.cooldown_fraction > 0:
            length = max(1.0, cfg.cooldown_fraction * self.total_steps)
            scale *= min(1.0, max(0.0, self.total_steps - self.steps) / length)
        return cfg.lr * scale

    def losses(self, batch: Batch):
        """The component's typed loss output for a batch already on the device."""
        raise NotImplementedError

    def train_step(self, batch: Batch) -> StepResult:
        """One update on `batch`."""
        self.module.train()
        batch = batch.to(self.device)
        lr = self.learning_rate()
        for group, scale in zip(self.optimizer.param_groups, self.lr_scales, strict=True):
            group["lr"] = lr * scale
        with training_layout(*self.layout_modules(), device=self.device, enabled=self.cpu_layout):
            with autocast(self.device, self.bf16):
                losses = self.losses(batch)
            norm = optimizer_step(losses.total, self.module, self.optimizer, self.config.grad_clip)
        self.steps += 1
        self.module.eval()
        return StepResult(loss=float(losses.total.detach()), grad_norm=norm, metrics=_floats(losses))

    @torch.no_grad()
    def eval_losses(self, batch: Batch) -> dict[str, float]:
        """Loss terms and metrics on `batch` in eval mode (fp32, no codebook update)."""
        self.module.eval()
        with training_layout(*self.layout_modules(), device=self.device, enabled=self.cpu_layout):
            return _floats(self.losses(batch.to(self.device)))


class TokenizerTrainer(ComponentTrainer):
    """Trains a `DeltaTokenizer` (or the IRIS ablation) on real transitions."""

    def losses(self, batch: Batch):
        return self.module.compute_loss(batch.float_frames(), batch.actions, batch.mask)


class WorldModelTrainer(ComponentTrainer):
    """Trains the transformer world model on tokens from a frozen tokenizer."""

    def __init__(
        self, world_model: nn.Module, tokenizer: nn.Module, config: OptimConfig, device, bf16
    ) -> None:
        super().__init__(world_model, config, device, bf16)
        self.tokenizer = tokenizer
        fraction = world_model.config.decoded_frames_fraction
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"decoded_frames_fraction must be in [0, 1], got {fraction}")
        self.token_cache: TokenCache | None = None
        """Set (by a caller that froze the tokenizer) to read tokens from the cache instead of re-encoding."""
        self.decoded_frames: DecodedFrameCache | None = None
        """Set (by a caller that froze the tokenizer) so that the first `decoded_frames_fraction` of each
        training batch's segments get the tokenizer's open-loop decoded frames as I-token inputs."""

    def layout_modules(self) -> tuple[nn.Module, ...]:
        """The world model and the tokenizer that encodes (or decodes) its batches."""
        return (self.module, self.tokenizer)

    def use_frozen_tokenizer(self, store) -> None:
        """The tokenizer will not change again: read each episode's tokens (and, with decoded_frames_fraction
        > 0, the dream's decoded frames) from caches filled once per episode of `store`, on first use."""
        self.token_cache = TokenCache(self.tokenizer, store, self.device)
        config = self.module.config
        if config.decoded_frames_fraction > 0:
            self.decoded_frames = DecodedFrameCache(self.token_cache, chain=config.decoded_frames_chain)

    def losses(self, batch: Batch):
        frames = batch.float_frames()  # (B, T, 3, 64, 64)
        fraction = self.module.config.decoded_frames_fraction
        if self.decoded_frames is not None and fraction > 0 and self.module.training:
            rows = round(fraction * frames.shape[0])  # the sampler's rows are already in random order
            if rows > 0:
                decoded = self.decoded_frames.batch_frames(batch, rows)  # (R, T, 3, 64, 64) uint8
                frames[:rows] = decoded.to(frames.device).float().div_(255.0)
        if self.token_cache is not None:
            tokens = self.token_cache.batch_tokens(batch)  # (B, T-1, K)
        else:
            self.tokenizer.eval()
            with torch.no_grad():
                tokens = self.tokenizer.burn_in(frames, batch.actions[:, :-1])  # (B, T-1, K)
        unlocked = unlocks = None
        if self.module.num_achievements:
            if not bool(batch.unlocks_known.all()):
                raise ValueError(
                    "this world model has achievement memory (num_achievements > 0) but the store's episodes "
                    f"{batch.episode_ids[~batch.unlocks_known].tolist()} record no unlock steps: collect the data "
                    "again with this version of deltasim (or train with num_achievements = 0)")
            unlocked, unlocks = batch.unlocked, batch.unlocks
        events = None
        if self.module.num_achievements and self.module.config.unlock_targets == "every":
            if not bool(batch.events_known.all()):
                raise ValueError(
                    "this world model's unlock head learns every achievement event (unlock_targets='every') but the "
                    f"store's episodes {batch.episode_ids[~batch.events_known].tolist()} record no event steps: "
                    "collect the data again with this version of deltasim (or keep unlock_targets='first')")
            events = batch.events
        return self.module.compute_loss(
            frames, batch.actions, batch.rewards, batch.terminated, batch.mask, tokens, unlocked, unlocks, events
        )
