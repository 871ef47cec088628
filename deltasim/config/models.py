"""Configs of the networks: the residual CNNs, the tokenizer, the transformer and the world model."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

CRAFTER_NUM_ACTIONS = 17
"""Size of Crafter's discrete action space: the default `num_actions` of every component."""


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
    reward_head: Literal["two_hot", "sign"] = "two_hot"
    """`two_hot`: categorical over symlog(reward), imagined reward = its mean (Crafter); `sign`: 3 classes
    sign(r) + 1, imagined reward sampled (Atari)."""
    reward_bins: int = 255
    """Two-hot buckets over symlog(reward) (two_hot head only)."""
    reward_range: tuple[float, float] = (-20.0, 20.0)
    """Bucket range in symlog space."""
    latents_weight: float = 1.0
    """Weight of the Delta-token cross-entropy."""
    rewards_weight: float = 1.0
    """Weight of the reward cross-entropy."""
    ends_weight: float = 1.0
    """Weight of the termination cross-entropy."""

