"""The presets `paper`, `cpu` and `tiny` as data, the per-env overlays, and `make_config`.

Every number of the `paper` preset comes from the reference facts sheet (Crafter column). The `cpu`
preset keeps the architecture and losses but narrows the CNNs and the transformer so that the full loop
makes progress on a 2-core CPU; `tiny` exists for tests and runs in seconds.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from deltasim.config.delta_iris import DeltaIrisConfig
from deltasim.config.models import ConvNetConfig, TokenizerConfig, TransformerConfig, WorldModelConfig
from deltasim.config.training import ActorCriticConfig, DynaConfig, OptimConfig


def _paper() -> DeltaIrisConfig:
    return DeltaIrisConfig(preset="paper")


CPU_TOKENIZER_RECIPE: dict[str, Any] = {
    "decoder": "unet",
    "encoder_sees_difference": True,
    "unit_scale_inputs": True,
    "standardize_codes": True,
    "codebook_data_init": True,
    "open_loop_fraction": 0.5,
}
"""The `TokenizerConfig` choices beyond the paper that make a Delta-tokenizer learn on a CPU budget (`cpu` and
`tiny` presets; what each fixes: the fields' docs and benchmarks/README.md, "Tokenizer recipe")."""


def _cpu() -> DeltaIrisConfig:
    # Measured on 2 AVX2 cores (fp32): tokenizer ~28 ms per transition (forward + backward), so batches of
    # 8 x 4 frames (24 transitions, ~0.7 s); the I-token CNN dominates world-model steps, so it is 8 wide
    # (8 x 21 frames, ~0.9 s per step instead of 2.1 s at width 16).
    # Four channels per GroupNorm group, not one: one-channel groups are instance norms that strip each
    # image's brightness (day/night, water, sand).
    quarter = ConvNetConfig(channels=16, norm_groups=4)
    return DeltaIrisConfig(
        preset="cpu",
        # The CPU tokenizer recipe (benchmarks/tokenizer_recipe.py), lr 1e-3 after a warm-up. Short CPU runs
        # collapse onto few codes; revival during the first updates keeps them in use.
        tokenizer=TokenizerConfig(encoder=quarter, frame_cnn=quarter, revival_window=600, **CPU_TOKENIZER_RECIPE),
        world_model=WorldModelConfig(
            transformer=TransformerConfig(num_layers=3, num_heads=4, embed_dim=256),
            frame_cnn=ConvNetConfig(channels=8, norm_groups=8),
            frame_cnn_latent_dim=4,
            reward_event_weight=4.0,
            end_event_weight=4.0,
            decoded_frames_fraction=0.5,  # the heads see the dream's kind of frames (decoded_frame_cache.py)
        ),
        tokenizer_optim=OptimConfig(
            steps_first_epoch=600, steps_per_epoch=100, batch_size=12, seq_len=5, lr=1e-3, warmup_steps=100,
            cooldown_fraction=0.3,
        ),
        world_model_optim=OptimConfig(
            steps_first_epoch=600, steps_per_epoch=100, batch_size=8, lr=3e-4, warmup_steps=100,
            cooldown_fraction=0.3,
        ),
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
    tokenizer_cnn = ConvNetConfig(channels=8, norm_groups=2)
    return DeltaIrisConfig(
        preset="tiny",
        tokenizer=TokenizerConfig(  # the `cpu` preset's recipe at test sizes
            encoder=tokenizer_cnn, frame_cnn=tokenizer_cnn, latent_dim=16, vocab_size=64, code_dim=16,
            **CPU_TOKENIZER_RECIPE,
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
