"""The options of a world-model stage (`train_world_model.py`) and the model config they resolve to."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import torch

from deltasim.config import DeltaIrisConfig, make_config
from deltasim.data.unlocks import NUM_ACHIEVEMENTS
from deltasim.envs import make_real_env


@dataclass
class WorldModelStageConfig:
    """Train a tokenizer and world model on an episode store."""

    data: Path
    """Episode store directory (from `python -m deltasim collect`)."""
    out: Path = Path("world_model.safetensors")
    """Checkpoint to write."""
    preset: Literal["paper", "cpu", "tiny"] | None = None
    """Model/optimisation preset; default `paper` on CUDA, `cpu` otherwise."""
    device: str = "auto"
    """`auto`, `cpu`, `cuda`, `cuda:1`, ..."""
    tokenizer_steps: int | None = None
    """Tokenizer updates (default: the preset's first-epoch steps)."""
    world_model_steps: int | None = None
    """World-model updates (default: the preset's first-epoch steps)."""
    tokenizer_kind: Literal["delta", "iris"] = "delta"
    """`iris` trains the IRIS-style ablation tokenizer (each frame alone)."""
    iris_tokens: int = 16
    """Tokens per frame of the IRIS ablation (16 or 64)."""
    tokenizer_focus_weight: float | None = None
    """Beyond the paper: weight of the tokenizer's reconstruction error on the player and the tiles it faces
    (`TokenizerConfig.focus_weight`; default: the preset's, 1)."""
    tokenizer_inventory_weight: float | None = None
    """Beyond the paper, Crafter: weight of the tokenizer's reconstruction error on the inventory strip (the items'
    counts; `TokenizerConfig.inventory_weight`; default: the preset's, 1)."""
    tokenizer_scroll_skip: int | None = None
    """Beyond the paper: the decoder also sees the previous frame scrolled this many pixels each way
    (`TokenizerConfig.scroll_skip_px`; Crafter's tile is 7 px; needs the `unet` decoder, as the `cpu` preset's).
    With --init-from a tokenizer without it, the new input starts at zero, decoding exactly as before."""
    tokenizer_scroll_still: bool = False
    """With --tokenizer-scroll-skip: a fifth gate mixes in the previous frame unmoved
    (`TokenizerConfig.scroll_still_gate`)."""
    tokenizer_scroll_target: bool = False
    """With --tokenizer-scroll-skip: the gates also read the previous frame's tiles next to the player
    (`TokenizerConfig.scroll_target_gate`)."""
    tokenizer_lr: float | None = None
    """Peak learning rate of the tokenizer updates (default: the preset's; a fine-tune of a trained tokenizer may
    want less)."""
    tokenizer_zombie_weight: float | None = None
    """Beyond the paper, Crafter: weight of the tokenizer's reconstruction error on tiles where a zombie is drawn
    (`TokenizerConfig.zombie_weight`; default: the preset's, 1)."""
    tokenizer_seq_len: int | None = None
    """Frames per segment of the tokenizer's batches (default: the preset's; `cpu`: 5). With
    --tokenizer-open-loop-fraction the decoder is chained over that many - 1 transitions of its own frames."""
    tokenizer_batch_size: int | None = None
    """Segments per tokenizer batch (default: the preset's; `cpu`: 12)."""
    tokenizer_open_loop_fraction: float | None = None
    """Share of each tokenizer batch's segments decoded open loop, each transition from the previous decoded
    frame (`TokenizerConfig.open_loop_fraction`; default: the preset's, `cpu` 0.5)."""
    freeze_encoder: bool = False
    """Tokenizer updates change only its decoder side (`TokenizerConfig.frozen_encoder`): with `--init-from` a
    checkpoint, every transition keeps its tokens, so the checkpoint's world model stays valid."""
    use_i_tokens: bool = True
    """False: the world-model ablation without I-tokens."""
    fovea_dim: int | None = None
    """Beyond the paper: an MLP of this width reads the full-resolution pixels around the player and adds them to
    each I-token (`WorldModelConfig.fovea_dim`; default: the preset's, 0 = off). With --init-from a world model
    without one, it starts at zero, predicting exactly as before."""
    fovea_lr_scale: float | None = None
    """Learning-rate multiplier of the fovea's parameters (`WorldModelConfig.fovea_lr_scale`; default 1)."""
    tile_target_weight: float | None = None
    """Beyond the paper: weight of an auxiliary loss asking the action-position state to reconstruct the player's
    3x3 tiles (`WorldModelConfig.tile_target_weight`; default: the preset's, 0 = off). With --init-from a world
    model without one, the training-only head starts fresh and the model first predicts exactly as before."""
    tile_target: Literal["pixels", "materials"] = "pixels"
    """With --tile-target-weight: what the head predicts, the tiles' pixels or (Crafter) their ground materials
    (`WorldModelConfig.tile_target`)."""
    inventory_target_weight: float | None = None
    """Beyond the paper (Crafter): weight of an auxiliary loss asking the action-position state to name the frame's
    16 inventory counts (`WorldModelConfig.inventory_target_weight`; default: the preset's, 0 = off). With
    --init-from a world model without one, the training-only head starts fresh and the model first predicts
    exactly as before."""
    context_blocks: int | None = None
    """Beyond the paper: blocks (frames) of the world model's context (`TransformerConfig.max_blocks`) and of each
    world-model training segment (default: the preset's, 21 for Crafter). With --init-from a world model of a
    shorter context, the file's positions are kept and each new block starts as the file's last one."""
    achievement_memory: bool = False
    """Crafter, beyond the paper: the world model is told the achievements unlocked so far and predicts which ones
    each action unlocks, so its dream pays each unlock once per episode (`WorldModelConfig.num_achievements`);
    needs a store whose episodes record unlock steps."""
    unlock_targets: Literal["first", "every"] = "first"
    """With --achievement-memory: what the unlock head learns, each first unlock (`first`, default) or every step
    an achievement's count rose (`every`, beyond the paper; needs a store that records event steps;
    `WorldModelConfig.unlock_targets`)."""
    reward_position: Literal["action", "outcome"] | None = None
    """Beyond the paper: where the reward and unlock heads read the sequence, the action (the paper) or the
    transition's last Δ-token, after the next frame is drawn (`WorldModelConfig.reward_position`; default: the
    preset's, `action`). The heads' weights load from --init-from either way."""
    frames_given_pay: bool = False
    """Beyond the paper: draw each step's Δ-tokens given the pay drawn at its action (`WorldModelConfig.
    frames_given_pay`; a zero-initialised pay input when warm-started from a file without it)."""
    world_model_heads_only: bool = False
    """Only the world model's reward, termination and unlock heads learn; every other world-model weight stays as
    loaded from --init-from, so the Δ-token predictions (the dream's frames) stay exactly the file's."""
    event_fraction: float | None = None
    """Beyond the paper: share of each world-model batch centred on a recorded achievement unlock or episode end,
    rare kinds drawn more often (`SamplerConfig.event_fraction`; default: the preset's, 0)."""
    eval_every: int = 250
    """Updates between held-out evaluations and saved training states."""
    eval_batches: int = 4
    """Held-out batches per evaluation."""
    eval_rollouts: int = 32
    """Held-out open-loop dreams per evaluation once the world model trains (real burn-in, then 15 real
    actions; frame MSE beside copying the last frame and the mean frame, reward and end detection); 0: none."""
    log_every: int = 10
    """Updates between TensorBoard scalars."""
    seed: int = 0
    """Seed for torch, numpy and the sampler."""
    run_dir: Path | None = None
    """TensorBoard logs, PNGs, eval JSON and training state; default `<out>.run/`."""
    resume: bool = False
    """Continue from the training state in `run_dir`."""
    init_from: Path | None = None
    """Warm start: load `init_components` from this checkpoint before training (a resumed state wins)."""
    init_components: tuple[str, ...] = ("tokenizer",)
    """Components `init_from` provides: `tokenizer` and/or `world_model` (e.g. a trained tokenizer with
    `tokenizer_steps=0`, so several world models train on the same tokens)."""
    progress: bool = True
    """Show a tqdm progress bar."""
    threads: int | None = None
    """torch intra-op threads (default: the cores not busy with other work; see the README's "Threads" note)."""
    select: Literal["last", "best"] = "last"
    """Checkpoint written to `out`: the one after the last update, or the world model with the lowest held-out
    loss among the evaluations (every `eval_every` updates; also kept as `<run_dir>/best.safetensors`)."""
    cache_tokens: bool = True
    """Encode each stored transition once with the frozen tokenizer for the world-model updates, instead of
    re-encoding every batch (same tokens, about half of a world-model update's FLOPs saved)."""

    def __post_init__(self) -> None:
        for name in ("tokenizer_steps", "world_model_steps"):
            value = getattr(self, name)
            if value is not None and value < 0:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 0, got {value}")
        for name, low in (("eval_every", 1), ("eval_batches", 1), ("log_every", 1), ("eval_rollouts", 0)):
            if getattr(self, name) < low:
                raise ValueError(f"--{name.replace('_', '-')} must be >= {low}, got {getattr(self, name)}")
        if self.event_fraction is not None and not 0.0 <= self.event_fraction <= 1.0:
            raise ValueError(f"--event-fraction must be in [0, 1], got {self.event_fraction}")
        if self.tokenizer_lr is not None and not self.tokenizer_lr > 0:
            raise ValueError(f"--tokenizer-lr must be > 0, got {self.tokenizer_lr}")
        if self.fovea_dim is not None and (self.fovea_dim < 0 or (self.fovea_dim and not self.use_i_tokens)):
            raise ValueError(f"--fovea-dim must be >= 0 and needs I-tokens (--use-i-tokens), got {self.fovea_dim}")
        if self.fovea_lr_scale is not None and not self.fovea_lr_scale > 0:
            raise ValueError(f"--fovea-lr-scale must be > 0, got {self.fovea_lr_scale}")
        if self.tile_target_weight is not None and (self.tile_target_weight < 0
                                                    or (self.tile_target_weight and not self.use_i_tokens)):
            raise ValueError(f"--tile-target-weight must be >= 0 and needs I-tokens (--use-i-tokens), got "
                             f"{self.tile_target_weight}")
        if self.inventory_target_weight is not None and (self.inventory_target_weight < 0
                                                         or (self.inventory_target_weight and not self.use_i_tokens)):
            raise ValueError(f"--inventory-target-weight must be >= 0 and needs I-tokens (--use-i-tokens), got "
                             f"{self.inventory_target_weight}")
        if self.context_blocks is not None and self.context_blocks < 2:
            raise ValueError(f"--context-blocks must be >= 2, got {self.context_blocks}")
        if self.tokenizer_scroll_skip is not None and self.tokenizer_scroll_skip < 0:
            raise ValueError(f"--tokenizer-scroll-skip must be >= 0, got {self.tokenizer_scroll_skip}")
        for name, low in (("tokenizer_seq_len", 2), ("tokenizer_batch_size", 1)):
            if getattr(self, name) is not None and getattr(self, name) < low:
                raise ValueError(f"--{name.replace('_', '-')} must be >= {low}, got {getattr(self, name)}")
        if self.tokenizer_open_loop_fraction is not None and not 0.0 <= self.tokenizer_open_loop_fraction <= 1.0:
            raise ValueError(f"--tokenizer-open-loop-fraction must be in [0, 1], got {self.tokenizer_open_loop_fraction}")
        if self.tokenizer_zombie_weight is not None and not self.tokenizer_zombie_weight > 0:
            raise ValueError(f"--tokenizer-zombie-weight must be > 0, got {self.tokenizer_zombie_weight}")
        if self.tokenizer_focus_weight is not None and not self.tokenizer_focus_weight > 0:
            raise ValueError(f"--tokenizer-focus-weight must be > 0, got {self.tokenizer_focus_weight}")
        if self.tokenizer_inventory_weight is not None and not self.tokenizer_inventory_weight > 0:
            raise ValueError(f"--tokenizer-inventory-weight must be > 0, got {self.tokenizer_inventory_weight}")
        if self.world_model_heads_only and (self.init_from is None or "world_model" not in self.init_components):
            raise ValueError("--world-model-heads-only keeps a trained world model but its heads: it needs "
                             "--init-from a checkpoint with world_model in --init-components")
        if self.freeze_encoder and (self.init_from is None or "tokenizer" not in self.init_components):
            raise ValueError("--freeze-encoder keeps a trained encoder: it needs --init-from a checkpoint whose "
                             "tokenizer is loaded (--init-components tokenizer ...)")
        if self.threads is not None and self.threads < 1:
            raise ValueError(f"--threads must be >= 1, got {self.threads}")

    def resolved_run_dir(self) -> Path:
        """The run directory actually used."""
        return self.run_dir or self.out.with_name(self.out.name + ".run")


def resolve_model_config(stage: WorldModelStageConfig, env_id: str, device: torch.device) -> DeltaIrisConfig:
    """The preset for `device`, adapted to the env's action count and the ablation flags."""
    config = make_config(stage.preset or ("paper" if device.type == "cuda" else "cpu"), env_id=env_id)
    env = make_real_env(env_id)
    num_actions = int(env.action_space.n)
    env.close()
    config.tokenizer.num_actions = config.world_model.num_actions = num_actions
    config.tokenizer.kind = stage.tokenizer_kind
    if stage.tokenizer_kind == "iris":
        config.tokenizer.tokens_per_frame = config.world_model.tokens_per_frame = stage.iris_tokens
    config.world_model.use_i_tokens = stage.use_i_tokens
    if stage.fovea_dim is not None:
        config.world_model.fovea_dim = stage.fovea_dim
    if stage.fovea_lr_scale is not None:
        config.world_model.fovea_lr_scale = stage.fovea_lr_scale
    if stage.tile_target_weight is not None:
        config.world_model.tile_target_weight = stage.tile_target_weight
    config.world_model.tile_target = stage.tile_target
    if stage.tile_target == "materials" and stage.tile_target_weight and env_id != "crafter":
        raise ValueError(f"--tile-target materials reads Crafter's tiles, this store is {env_id!r}")
    if stage.inventory_target_weight is not None:
        config.world_model.inventory_target_weight = stage.inventory_target_weight
    if config.world_model.inventory_target_weight and env_id != "crafter":
        raise ValueError(f"--inventory-target-weight reads Crafter's inventory, this store is {env_id!r}")
    if stage.reward_position is not None:
        config.world_model.reward_position = stage.reward_position
    if stage.frames_given_pay:
        config.world_model.frames_given_pay = True
    if stage.context_blocks is not None:
        config.world_model.transformer.max_blocks = config.world_model_optim.seq_len = stage.context_blocks
    if stage.tokenizer_focus_weight is not None:
        config.tokenizer.focus_weight = stage.tokenizer_focus_weight
    if stage.tokenizer_inventory_weight is not None:
        if env_id != "crafter":
            raise ValueError(f"--tokenizer-inventory-weight weighs Crafter's inventory strip, this store is {env_id!r}")
        config.tokenizer.inventory_weight = stage.tokenizer_inventory_weight
    config.tokenizer.frozen_encoder = stage.freeze_encoder
    if stage.tokenizer_scroll_skip is not None:
        config.tokenizer.scroll_skip_px = stage.tokenizer_scroll_skip
    if stage.tokenizer_scroll_still:
        config.tokenizer.scroll_still_gate = True
    if stage.tokenizer_scroll_target:
        config.tokenizer.scroll_target_gate = True
    if stage.tokenizer_lr is not None:
        config.tokenizer_optim.lr = stage.tokenizer_lr
    if stage.tokenizer_zombie_weight is not None:
        if env_id != "crafter" and stage.tokenizer_zombie_weight != 1.0:
            raise ValueError(f"--tokenizer-zombie-weight reads Crafter's zombies, this store is {env_id!r}")
        config.tokenizer.zombie_weight = stage.tokenizer_zombie_weight
    if stage.tokenizer_seq_len is not None:
        config.tokenizer_optim.seq_len = stage.tokenizer_seq_len
    if stage.tokenizer_batch_size is not None:
        config.tokenizer_optim.batch_size = stage.tokenizer_batch_size
    if stage.tokenizer_open_loop_fraction is not None:
        config.tokenizer.open_loop_fraction = stage.tokenizer_open_loop_fraction
    if stage.event_fraction is not None:
        config.sampler.event_fraction = stage.event_fraction
    if stage.achievement_memory:
        if env_id != "crafter":
            raise ValueError(f"--achievement-memory is for Crafter stores, this one is {env_id!r}")
        config.world_model.num_achievements = NUM_ACHIEVEMENTS
    elif stage.unlock_targets != "first":
        raise ValueError("--unlock-targets is for a world model with achievement memory (--achievement-memory)")
    config.world_model.unlock_targets = stage.unlock_targets
    return config
