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
class ActorCriticConfig:
    """The actor-critic network and its learning in imagination (Crafter values of the reference)."""

    num_actions: int = CRAFTER_NUM_ACTIONS
    """Size of the discrete action space A."""
    encoder: ConvNetConfig = field(default_factory=lambda: ConvNetConfig(channels=32))
    """Frame CNN: half the tokenizer width (32, 32, 64, 64, 128 channels) in the paper."""
    encoder_latent_dim: int = 16
    """Channels of the CNN's 8x8 output map; the LSTM reads 8*8*latent = 1024 features."""
    lstm_dim: int = 512
    """Hidden (and cell) size of the LSTMCell."""
    critic: Literal["two_hot", "scalar"] = "two_hot"
    """`two_hot`: 255-bin categorical over symlog values, CE loss (Crafter); `scalar`: one output, MSE (Atari)."""
    value_bins: int = 255
    """Two-hot buckets of the critic."""
    value_range: tuple[float, float] = (-20.0, 20.0)
    """Bucket range of the critic, in symlog space."""
    gamma: float = 0.997
    """Discount factor (Atari: 0.995)."""
    lam: float = 0.95
    """lambda of the lambda-returns."""
    entropy_weight: float = 0.001
    """Weight of the entropy bonus (Atari: 0.002)."""
    tau: float = 0.995
    """Polyak factor of the target network: target <- tau * target + (1 - tau) * online."""
    horizon: int = 15
    """Imagined steps per rollout (Atari: 20)."""
    burn_in: int = 5
    """Real frames fed to the LSTMs before imagining (segments of burn_in + 1 frames)."""
    batch_size: int = 86
    """Imagined rollouts per update (Atari: 64)."""
    lr: float = 1e-4
    """Adam learning rate (no weight decay)."""
    grad_clip: float = 10.0
    """Gradient-norm clip."""
    steps_per_epoch: int = 500
    """Actor-critic updates per epoch of the Dyna loop (Atari: 200)."""


@dataclass
class DynaConfig:
    """The epoch loop of `train_agent.py`: collect real steps, train the three components, evaluate (facts 5.1)."""

    epochs: int = 1000
    """Epochs of the whole run (epoch 1 collects at random)."""
    collect_until_epoch: int | None = 991
    """Last epoch that collects real experience (None: every epoch collects)."""
    num_train_envs: int = 16
    """Real envs stepped together during collection."""
    collect_steps_first_epoch: int = 100_000
    """Real steps (all envs together) collected by the random policy in epoch 1."""
    collect_steps_per_epoch: int = 10_000
    """Real steps collected by the current policy in each later epoch."""
    epsilon: float = 0.01
    """Per-env probability of a uniform random action during collection (after epoch 1)."""
    vectorization: Literal["sync", "async"] = "async"
    """`async`: one worker process per real env; `sync`: all envs in the training process."""
    env_length: int | None = None
    """Episode length limit of the real train and test envs (None: the env's default, 10 000 for Crafter)."""
    flush_every: int = 16_000
    """Real steps between writes of the running (incomplete) episodes, so a killed run loses at most these."""
    tokenizer_start_epoch: int = 1
    """First epoch that trains the tokenizer."""
    world_model_start_epoch: int = 1
    """First epoch that trains the world model."""
    agent_start_epoch: int = 1
    """First epoch that trains the agent in the dream."""
    eval_every: int = 50
    """Epochs between evaluations in the real test envs (the last epoch is always evaluated)."""
    num_test_envs: int = 32
    """Real test envs stepped together during an evaluation."""
    eval_episodes: int = 64
    """Test episodes per evaluation."""
    eval_temperature: float = 1.0
    """Sampling temperature of the policy in evaluation (epsilon is 0)."""
    sb3_num_envs: int = 16
    """Dream envs an SB3 agent (`--agent sb3:NAME`) learns in."""
    sb3_steps_per_epoch: int | None = None
    """Imagined steps per epoch for an SB3 agent (None: the native agent's updates x batch x horizon)."""
    sb3_n_steps: int = 64
    """`n_steps` of on-policy SB3 algorithms (PPO, A2C): steps per env between updates."""
    sb3_batch_size: int = 256
    """`batch_size` of SB3 algorithms that take one."""
    sb3_buffer_size: int = 50_000
    """Replay-buffer size of off-policy SB3 algorithms (DQN): 64x64x3 frames take 12 kB each, twice."""
    sb3_dream_horizon: int = 100
    """Dream episodes of an SB3 agent are truncated after this many steps."""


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
    actor_critic: ActorCriticConfig = field(default_factory=ActorCriticConfig)
    """The native LSTM actor-critic and its learning in imagination."""
    dyna: DynaConfig = field(default_factory=DynaConfig)
    """The epoch loop of `train_agent.py`."""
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
        # Short CPU runs collapse onto ~1 code per slot (2 bits, above the 1-bit trigger: measured in
        # benchmarks/world_model_fidelity); allowing revival during the first updates keeps ~7.8 bits.
        tokenizer=TokenizerConfig(encoder=quarter, frame_cnn=quarter, revival_window=600),
        world_model=WorldModelConfig(
            transformer=TransformerConfig(num_layers=3, num_heads=4, embed_dim=256),
            frame_cnn=ConvNetConfig(channels=8, norm_groups=8),
            frame_cnn_latent_dim=4,
        ),
        tokenizer_optim=OptimConfig(steps_first_epoch=600, steps_per_epoch=100, batch_size=8, seq_len=4),
        world_model_optim=OptimConfig(steps_first_epoch=600, steps_per_epoch=100, batch_size=8),
        # A C=16 CNN costs ~8 ms per 64x64 frame forward on these cores, so the actor-critic CNN is 8 wide.
        actor_critic=ActorCriticConfig(
            encoder=ConvNetConfig(channels=8, norm_groups=8), lstm_dim=256, batch_size=16, steps_per_epoch=30
        ),
        # Measured (1 thread on a shared 2-core AVX2 machine): a 16 x 15 imagined update ~6.6 s, tokenizer step
        # ~0.7 s, world-model step ~2 s, 1000 collected steps ~5 s, 8 test episodes ~10 s.
        dyna=DynaConfig(
            epochs=12,
            collect_until_epoch=None,
            num_train_envs=4,
            collect_steps_first_epoch=5000,
            collect_steps_per_epoch=1000,
            vectorization="sync",
            flush_every=500,
            eval_every=2,
            num_test_envs=4,
            eval_episodes=8,
            sb3_num_envs=8,
            sb3_n_steps=32,
            sb3_batch_size=64,
            sb3_dream_horizon=50,
        ),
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
        tokenizer_optim=OptimConfig(steps_first_epoch=10, steps_per_epoch=5, batch_size=4, seq_len=8),
        world_model_optim=OptimConfig(steps_first_epoch=10, steps_per_epoch=5, batch_size=4, seq_len=8),
        actor_critic=ActorCriticConfig(
            encoder=ConvNetConfig(channels=4, norm_groups=4),
            encoder_latent_dim=2,
            lstm_dim=32,
            horizon=4,
            burn_in=2,
            batch_size=4,
            steps_per_epoch=3,
        ),
        dyna=DynaConfig(
            epochs=2,
            collect_until_epoch=None,
            num_train_envs=2,
            collect_steps_first_epoch=160,
            collect_steps_per_epoch=80,
            vectorization="sync",
            env_length=40,
            flush_every=40,
            eval_every=1,
            num_test_envs=2,
            eval_episodes=2,
            sb3_num_envs=2,
            sb3_steps_per_epoch=64,
            sb3_n_steps=32,
            sb3_batch_size=32,
            sb3_dream_horizon=8,
        ),
    )


PRESETS = {"paper": _paper, "cpu": _cpu, "tiny": _tiny}
"""Preset name -> factory of a fresh `DeltaIrisConfig`."""

ATARI_PROTOCOL: dict[str, Any] = {
    "world_model.reward_head": "sign",
    "world_model.latents_weight": 0.1,
    "world_model.ends_weight": 0.1,
    "world_model.transformer.max_blocks": 26,
    "tokenizer.revival_window": 400,
    "sampler.alpha": 1.0,
    "actor_critic.critic": "scalar",
    "actor_critic.horizon": 20,
    "actor_critic.gamma": 0.995,
    "actor_critic.entropy_weight": 0.002,
}
"""The Atari 100k protocol (facts sheet 1.1), for every preset: sign-of-reward classes, scalar MSE critic,
alpha 1, horizon 20 (so 26 blocks of context), gamma 0.995, entropy 0.002."""

ATARI_PAPER_SIZES: dict[str, Any] = {
    "tokenizer.frame_cnn.channels": 32,
    "tokenizer.frame_cnn_latent_dim": 16,
    "tokenizer_optim.weight_decay": 0.0,
    "tokenizer_optim.batch_size": 16,
    "tokenizer_optim.steps_first_epoch": 200,
    "tokenizer_optim.steps_per_epoch": 200,
    "world_model.transformer.num_heads": 4,
    "world_model.transformer.embed_dim": 256,
    "world_model.frame_cnn_latent_dim": 4,
    "world_model_optim.seq_len": 26,
    "world_model_optim.batch_size": 64,
    "world_model_optim.steps_first_epoch": 120,
    "world_model_optim.steps_per_epoch": 120,
    "actor_critic.batch_size": 64,
    "actor_critic.steps_per_epoch": 200,
    "dyna.epochs": 600,
    "dyna.collect_until_epoch": 491,
    "dyna.num_train_envs": 1,
    "dyna.collect_steps_first_epoch": 2000,
    "dyna.collect_steps_per_epoch": 200,
    "dyna.tokenizer_start_epoch": 6,
    "dyna.world_model_start_epoch": 51,
    "dyna.agent_start_epoch": 76,
    "dyna.eval_every": 25,
    "dyna.num_test_envs": 8,
    "dyna.eval_episodes": 32,
}
"""The paper preset's Atari sizes and 100k-step schedule (2000 random + 490 x 200 real steps)."""

ENV_OVERLAYS: dict[tuple[str, str], dict[str, Any]] = {
    ("atari", "*"): ATARI_PROTOCOL,
    ("atari", "paper"): ATARI_PAPER_SIZES,
}
"""(env family, preset or "*") -> dotted field overrides applied by `make_config` for that env."""


def set_field(config: Any, dotted: str, value: Any) -> None:
    """config.a.b.c = value for dotted = "a.b.c" (AttributeError on an unknown field)."""
    *path, last = dotted.split(".")
    for name in path:
        config = getattr(config, name)
    if not hasattr(config, last):
        raise AttributeError(f"{type(config).__name__} has no field {last!r} ({dotted})")
    setattr(config, last, value)


def make_config(preset: str = "cpu", **overrides: Any) -> DeltaIrisConfig:
    """Build a fresh config from a preset name; top-level fields may be overridden by keyword.

    An `env_id` of a family with overlays (e.g. "atari:Breakout") also gets that env's protocol.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
    config = dataclasses.replace(PRESETS[preset](), **overrides)
    family = config.env_id.partition(":")[0]
    for key in ((family, "*"), (family, preset)):
        for dotted, value in ENV_OVERLAYS.get(key, {}).items():
            set_field(config, dotted, value)
    return config
