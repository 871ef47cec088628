"""Dataclass configs, one per component, and the presets `paper`, `cpu` and `tiny` as data.

Every number of the `paper` preset comes from the reference facts sheet (Crafter column). The `cpu`
preset keeps the architecture and losses but narrows the CNNs and the transformer so that the full loop
makes progress on a 2-core CPU; `tiny` exists for tests and runs in seconds.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any, Literal

CRAFTER_NUM_ACTIONS = 17


@dataclass
class ConvNetConfig:
    """A residual CNN (encoder or decoder) over 64x64 frames."""

    channels: int = 64
    """Base width C; stage i has `channels * multipliers[i]` channels."""
    multipliers: tuple[int, ...] = (1, 1, 2, 2, 4)
    """Channel multiplier per stage."""
    downsample: tuple[int, ...] = (1, 0, 1, 1, 0)
    """1 where a stage is followed by a 2x downsample (encoder) / preceded by an upsample (decoder)."""
    num_res_blocks: int = 1
    """Residual blocks per stage (the released code and the 25M parameter count use 1)."""
    norm_groups: int = 32
    """GroupNorm groups; must divide every stage width."""


@dataclass
class TokenizerConfig:
    """The discrete autoencoder: Delta (conditioned on previous frame and action) or IRIS-style ablation."""

    kind: Literal["delta", "iris"] = "delta"
    """`delta`: encode (x_t, a_t, x_{t+1}) into K tokens; `iris`: encode each frame alone."""
    num_actions: int = CRAFTER_NUM_ACTIONS
    """Size of the discrete action space."""
    image_channels: int = 3
    """Channels of an observation frame."""
    encoder: ConvNetConfig = field(default_factory=ConvNetConfig)
    """Encoder/decoder CNN shape."""
    latent_dim: int = 64
    """Channels of the 8x8 latent map the encoder outputs."""
    tokens_per_frame: int = 4
    """K: tokens per transition. Delta: 4 (2x2 patches of the 8x8 map); IRIS: 16 or 64."""
    vocab_size: int = 1024
    """Codebook size N."""
    code_dim: int = 64
    """Dimension of the factorised, l2-normalised codes."""
    frame_cnn: ConvNetConfig = field(default_factory=ConvNetConfig)
    """CNN embedding the previous frame for the decoder (delta only)."""
    frame_cnn_latent_dim: int = 8
    """Channels of the previous-frame embedding fed to the decoder (delta only)."""
    action_channels: int = 4
    """Channels of the 8x8 action embedding fed to the decoder (delta only)."""
    ema_decay: float = 0.99
    """Codebook EMA decay."""
    usage_decay: float = 0.98
    """EMA decay of the per-code usage frequencies."""
    revival_window: int = 0
    """Updates during which dead-code revival is allowed (0: only when entropy < 1 bit)."""
    commitment_weight: float = 0.02
    """Weight of the commitment loss."""
    l1_weight: float = 0.1
    """Weight of the L1 reconstruction loss."""
    l2_weight: float = 1.0
    """Weight of the L2 reconstruction loss."""
    max_pixel_weight: float = 0.01
    """Weight of the worst-pixel squared error."""


@dataclass
class TransformerConfig:
    """A minGPT-style pre-LayerNorm causal transformer."""

    num_layers: int = 3
    """Transformer blocks."""
    num_heads: int = 8
    """Attention heads."""
    embed_dim: int = 512
    """Token width E."""
    max_blocks: int = 21
    """Timesteps in the context window (each block is 2 + K tokens)."""
    dropout: float = 0.0
    """Dropout everywhere (the reference uses 0)."""


@dataclass
class WorldModelConfig:
    """The transformer world model over [I-token, action, z_1..z_K] blocks."""

    num_actions: int = CRAFTER_NUM_ACTIONS
    """Size of the discrete action space."""
    tokens_per_frame: int = 4
    """K: Delta-tokens per transition (must equal the tokenizer's)."""
    vocab_size: int = 1024
    """Delta-token vocabulary (must equal the tokenizer's)."""
    transformer: TransformerConfig = field(default_factory=TransformerConfig)
    """The sequence model."""
    use_i_tokens: bool = True
    """Ablation flag: False drops the continuous I-token from each block."""
    frame_cnn: ConvNetConfig = field(default_factory=lambda: ConvNetConfig(channels=32))
    """CNN computing I-tokens from frames."""
    frame_cnn_latent_dim: int = 8
    """Channels of the I-token CNN output; 8*8*latent must equal embed_dim."""
    reward_bins: int = 255
    """Two-hot buckets over symlog(reward)."""
    reward_range: tuple[float, float] = (-20.0, 20.0)
    """Bucket range in symlog space."""
    latents_weight: float = 1.0
    """Weight of the Delta-token cross-entropy."""
    rewards_weight: float = 1.0
    """Weight of the reward cross-entropy."""
    ends_weight: float = 1.0
    """Weight of the termination cross-entropy."""


@dataclass
class OptimConfig:
    """Optimisation of one component."""

    steps_first_epoch: int = 5000
    """Updates in the first epoch (or in a standalone `train_world_model.py` run)."""
    steps_per_epoch: int = 500
    """Updates in each later epoch of the Dyna loop."""
    batch_size: int = 32
    """Segments per batch."""
    seq_len: int = 21
    """Frames per segment."""
    lr: float = 1e-4
    """AdamW learning rate."""
    weight_decay: float = 0.01
    """Weight decay, applied to Linear weights only."""
    grad_clip: float = 10.0
    """Gradient-norm clip."""


@dataclass
class SamplerConfig:
    """Count-based segment sampling (facts sheet 5.3)."""

    alpha: float = 5.0
    """Priority exponent: P(episode) proportional to (1 / (1 + visits)) ** alpha."""


@dataclass
class DeltaIrisConfig:
    """Everything needed to rebuild a trained system: components, optimisation and sampling."""

    preset: str = "cpu"
    """Name of the preset this config was built from."""
    env_id: str = "crafter"
    """Real environment the model is trained for."""
    tokenizer: TokenizerConfig = field(default_factory=TokenizerConfig)
    """The Delta-tokenizer (or the IRIS ablation)."""
    world_model: WorldModelConfig = field(default_factory=WorldModelConfig)
    """The transformer world model."""
    tokenizer_optim: OptimConfig = field(default_factory=OptimConfig)
    """Tokenizer optimisation."""
    world_model_optim: OptimConfig = field(
        default_factory=lambda: OptimConfig(steps_first_epoch=2500, steps_per_epoch=500)
    )
    """World-model optimisation."""
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    """Segment sampling."""
    autocast_bf16: bool = True
    """Train under bf16 autocast where the hardware runs it fast (CUDA; CPUs with AVX-512 BF16/AMX)."""

    def to_json(self) -> str:
        """Serialise to JSON (tuples become lists)."""
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> DeltaIrisConfig:
        """Rebuild a config written by `to_json`; unknown keys are an error."""
        return _from_dict(cls, json.loads(text))


def _from_dict(cls: type, data: dict[str, Any]) -> Any:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(fields)
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown config keys {sorted(unknown)}")
    kwargs = {}
    for name, value in data.items():
        default = getattr(cls(), name)
        if dataclasses.is_dataclass(default):
            kwargs[name] = _from_dict(type(default), value)
        elif isinstance(default, tuple):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)


def _paper() -> DeltaIrisConfig:
    return DeltaIrisConfig(preset="paper")


def _cpu() -> DeltaIrisConfig:
    # Measured on 2 AVX2 cores (fp32): tokenizer ~28 ms per transition (forward + backward), so batches of
    # 8 x 4 frames (24 transitions, ~0.7 s); the I-token CNN dominates world-model steps, so it is 8 wide
    # (8 x 21 frames, ~0.9 s per step instead of 2.1 s at width 16).
    quarter = ConvNetConfig(channels=16, norm_groups=16)
    return DeltaIrisConfig(
        preset="cpu",
        tokenizer=TokenizerConfig(encoder=quarter, frame_cnn=quarter),
        world_model=WorldModelConfig(
            transformer=TransformerConfig(num_layers=3, num_heads=4, embed_dim=256),
            frame_cnn=ConvNetConfig(channels=8, norm_groups=8),
            frame_cnn_latent_dim=4,
        ),
        tokenizer_optim=OptimConfig(steps_first_epoch=600, steps_per_epoch=100, batch_size=8, seq_len=4),
        world_model_optim=OptimConfig(steps_first_epoch=600, steps_per_epoch=100, batch_size=8),
    )


def _tiny() -> DeltaIrisConfig:
    tiny_cnn = ConvNetConfig(channels=8, norm_groups=8)
    return DeltaIrisConfig(
        preset="tiny",
        tokenizer=TokenizerConfig(
            encoder=tiny_cnn, frame_cnn=tiny_cnn, latent_dim=16, vocab_size=64, code_dim=16
        ),
        world_model=WorldModelConfig(
            vocab_size=64,
            transformer=TransformerConfig(num_layers=2, num_heads=2, embed_dim=64, max_blocks=8),
            frame_cnn=tiny_cnn,
            frame_cnn_latent_dim=1,
        ),
        tokenizer_optim=OptimConfig(steps_first_epoch=20, steps_per_epoch=5, batch_size=4, seq_len=8),
        world_model_optim=OptimConfig(steps_first_epoch=20, steps_per_epoch=5, batch_size=4, seq_len=8),
    )


PRESETS = {"paper": _paper, "cpu": _cpu, "tiny": _tiny}
"""Preset name -> factory of a fresh `DeltaIrisConfig`."""


def make_config(preset: str = "cpu", **overrides: Any) -> DeltaIrisConfig:
    """Build a fresh config from a preset name; top-level fields may be overridden by keyword."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
    return dataclasses.replace(PRESETS[preset](), **overrides)
