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
    decoder: Literal["paper", "unet"] = "paper"
    """Delta only. `paper`: the decoder sees the previous frame only through the frame CNN's 8x8 embedding;
    `unet`: the frame CNN's map at the end of every stage (64, 32, 16, 8 px) is also concatenated in front
    of the mirrored decoder stage (`deltasim.models.skip_decoder`; needs `frame_cnn.downsample ==
    encoder.downsample`)."""
    scroll_skip_px: int = 0
    """Beyond the paper, delta `unet` only: the decoder's output D is mixed with the previous frame scrolled by
    this many pixels right, left, down and up through four gates, x_hat = D + sum_d g_d * (shift_d(x_t) - D)
    (`deltasim.models.scroll_gates`): per pixel from the decoder's last features, per action, and per frame
    from the tokens and the action, inside `scroll_region` less the uncovered strip and the player's tile. A
    view that scrolls when the player moves can then be copied instead of redrawn (Crafter: 7, one tile;
    session 26 measured 0 of 64 trees kept one decoding step after a scroll without it: the decoder redraws
    the moved view blurred). 0: off. The gates are zero-initialised: at init the decoder computes exactly what
    it did without them."""
    scroll_region: tuple[int, int, int, int] = (0, 49, 0, 63)
    """(top, bottom, left, right) pixels of the frame that scroll when the player moves (`scroll_skip_px` > 0):
    Crafter's 9 x 7 tiles of 7 px local view; the inventory rows below it and the black last row and column
    do not move."""
    scroll_still_box: tuple[int, int, int, int] = (21, 28, 28, 35)
    """(top, bottom, left, right) pixels that stay in place while the view scrolls: Crafter's player tile."""
    scroll_still_gate: bool = False
    """With `scroll_skip_px` > 0: a fifth gate mixes in the previous frame unmoved, on every pixel (most of a
    frame does not change in one step; without it the decoder redraws the still view and its trees drift away
    over a few open-loop steps)."""
    scroll_target_gate: bool = False
    """With `scroll_skip_px` > 0: each direction's per-action gate term is scaled by 1 + f(tile), f a small MLP of
    the previous frame's tile next to `scroll_still_box` on the side the move walks to (Crafter moves the player,
    and scrolls the view, only if that tile is free), so that a move into an obstacle keeps the gates closed.
    Session 27 (600 decoder updates): without it the gates opened 0.40 after real scrolls and 0.35 after
    blocked moves; with it 0.65 and 0.07."""
    scroll_gains: tuple[float, float, float, float] = (10.0, 100.0, 10.0, 100.0)
    """With `scroll_skip_px` > 0: (pixel, action, tokens, target) multipliers of the gate terms: each term is this
    times its layer's output. Adam moves every weight by about the learning rate per update whatever the gradient's
    size, so a gain makes a zero-initialised gate open that much faster (session 26: at gain 1 and lr 3e-4 the
    gates stayed below 0.01 after 300 decoder updates). Saved with the checkpoint: the gate weights decode only with
    the gains they were trained with. Session 27 (600 updates): the tokens term gave 0.02-0.04 of a gate at 10 and
    1, the action term 0.34 at 100; the target factor at 100 separated real from blocked moves."""
    action_channels: int = 4
    """Channels of the 8x8 action embedding fed to the decoder (delta only)."""
    encoder_sees_difference: bool = False
    """Delta only. Also give the encoder x_{t+1} - x_t as channels, so that its features vary with what
    changed from the first update on (beyond the paper)."""
    unit_scale_inputs: bool = False
    """Delta only. Initialise the token projection (`post_quant_proj`) and the two action embeddings so the
    decoder's and encoder's inputs start at unit scale. With the minGPT init (N(0, 0.02)) of the paper
    preset, unit-norm codes reach the decoder at ~0.02 per channel, beside a frame embedding of ~0.3: the
    decoder learns to ignore its tokens and its action, and the tokens carry no information."""
    open_loop_fraction: float = 0.0
    """Delta only. Share of each batch's segments on which the decoder trains as the dream uses it: the
    segment's transitions decoded in order, each from the previous *decoded* frame instead of the real one
    (`deltasim.models.open_loop_decoding`; the encoder still sees the real pair). 0: teacher forcing only,
    as in the paper."""
    ema_decay: float = 0.99
    """Codebook EMA decay."""
    usage_decay: float = 0.98
    """EMA decay of the per-code usage frequencies."""
    revival_window: int = 0
    """Updates during which dead-code revival is allowed (0: only when entropy < 1 bit)."""
    codebook_data_init: bool = False
    """At the first training update, set every code to a (jittered) vector of that batch instead of keeping
    the random codebook, which the encoder's first outputs all fall next to one code of (beyond the paper)."""
    standardize_codes: bool = False
    """Standardise the projected token vectors over the batch (BatchNorm without affine, running statistics
    in evaluation) before the l2 norm (beyond the paper): early in training the decoder suppresses tokens
    that are still noise, and without this the encoder's vectors all collapse onto one code."""
    commitment_weight: float = 0.02
    """Weight of the commitment loss."""
    l1_weight: float = 0.1
    """Weight of the L1 reconstruction loss."""
    l2_weight: float = 1.0
    """Weight of the L2 reconstruction loss."""
    max_pixel_weight: float = 0.01
    """Weight of the worst-pixel squared error."""
    focus_weight: float = 1.0
    """Beyond the paper: weight of the L1 and L2 reconstruction error inside `focus_box` relative to the rest of
    the frame (the weight map is scaled to mean 1, so the loss keeps its size); 1 is the paper's uniform loss.
    In Crafter the box is the player and the tiles it can face, what `do` acts on: a tree or water there decides
    an unlock, yet it is 11% of the pixels."""
    zombie_weight: float = 1.0
    """Beyond the paper, Crafter only: weight of the L1 and L2 reconstruction error on the tiles of the target frame
    where a zombie is drawn (`crafter_creatures.zombie_tiles`), on top of `focus_weight`, the batch's weight map
    scaled to mean 1. Session 35: with true tokens, decoding from its own previous frames, the shipped decoder kept
    a zombie next to the player in 23% of the frames 6-15 steps on (in 85% from the real previous frame): most
    of the zombie strikes the dream misses are zombies its decoder lost. 1: off."""
    inventory_weight: float = 1.0
    """Beyond the paper, Crafter only: weight of the L1 and L2 reconstruction error on the inventory strip below the
    local view (pixel rows 49-62, the 16 items' icons and counts, `crafter_inventory`), on top of `focus_weight`, the
    map scaled to mean 1. A count's digit is a few pixels: with the uniform loss the shipped decoder, given the true
    tokens, drew 64% of the real health falls and 1 of 11 drink rises (session 37, `token_ceiling.py`). 1: off."""
    focus_box: tuple[int, int, int, int] = (14, 35, 21, 42)
    """(top, bottom, left, right) pixel bounds of the focus region; default Crafter's 3x3 tiles (7 px each)
    around the player, drawn at tile (4, 3) of the 9x7 local view."""
    frozen_encoder: bool = False
    """Training only: the encoder, its action plane and the quantizer (codebook, projection in, statistics) stay
    as they are and only the decoder side learns (previous-frame CNN, action embedding, token projection out,
    decoder), so every transition keeps its tokens and a world model trained on them stays valid."""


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
    fovea_dim: int = 0
    """Beyond the paper (0 = off, the paper's I-token): hidden width of an MLP of the full-resolution pixels inside
    `fovea_box` whose output is added to each I-token (`deltasim.models.fovea`); it starts at zero."""
    fovea_lr_scale: float = 1.0
    """Learning-rate multiplier of the fovea's parameters (relative to the world model's schedule)."""
    fovea_box: tuple[int, int, int, int] = (14, 35, 21, 42)
    """(top, bottom, left, right) pixel bounds of the fovea; default Crafter's player and the 8 tiles around it
    (7 px each), the tiles a crafting action needs a table or furnace in."""
    tile_target_weight: float = 0.0
    """Beyond the paper (0 = off): weight of an auxiliary loss in which a training-only head reconstructs the pixels
    inside `fovea_box` of each block's frame from the action-position state, so that state keeps what stands next
    to the player (`deltasim.models.tile_target`)."""
    tile_target: Literal["pixels", "materials"] = "pixels"
    """What the tile head predicts: the pixels, or (Crafter) the ground material of each of the 8 tiles around the
    player, read from the frame (`deltasim.envs.crafter_tiles`), rare materials weighted up."""
    inventory_target_weight: float = 0.0
    """Beyond the paper (0 = off; Crafter): weight of an auxiliary loss in which a training-only head names the count
    of each of the 16 inventory items in each block's frame (read exactly from the frame,
    `deltasim.envs.crafter_inventory`) from the action-position state (`deltasim.models.inventory_target`)."""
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
    reward_event_weight: float = 1.0
    """Class balance: weight of the reward CE at steps whose real reward is nonzero, relative to the others
    (Crafter's rewards are rare; 1 is the paper's plain mean)."""
    end_event_weight: float = 1.0
    """Class balance: weight of the termination CE at steps that end the episode, relative to the others."""
    imagined_gain_floor: float = 0.0
    """Imagination only (no effect on training): an imagined positive reward below this is paid as 0 (negative
    ones unchanged). The reward head's mean spreads the chance of a rare unlock over every step where it might
    happen (about 0.1 per `do` on grass for a first sapling), and agents learn to farm such expected values; with
    a floor a gain counts only where the world model is confident of it. 0 is the paper's mean reward."""
    num_achievements: int = 0
    """Achievement memory (beyond the paper; 0 = off, the paper). With 22 (Crafter) the world model is told at each
    action which achievements the episode has unlocked so far (a learned embedding of the 22 bits added to the
    action token) and predicts, at the action position, which ones the action unlocks (22 Bernoulli logits,
    `head_unlocks`). The reward head then learns only the rest of the reward (Crafter: health changes), and an
    imagined step pays the reward head's value plus 1 per unlock sampled among the achievements not yet unlocked,
    so a dream, like the game, pays each unlock once per episode (`deltasim.data.unlocks`). Needs stores whose
    episodes record unlock steps (collected by this version)."""
    unlocks_weight: float = 1.0
    """Weight of the unlock head's loss (sum over achievements of the BCE, mean over real steps)."""
    unlock_targets: Literal["first", "every"] = "first"
    """What the unlock head learns. `first`: each achievement's first unlock, only while it is still locked.
    `every` (beyond the paper): every step whose action raised the achievement's count, first time or not, on
    every achievement (Crafter counts repeats); the dream still pays only those still locked, so the readout is
    the same, and the head sees several times as many positives (the shipped agent's play: 11 drinks and 2 woods
    per first one). Needs stores whose episodes record event steps (collected since session 19)."""
    unlock_prior_shift: tuple[float, ...] = ()
    """Readout only (no effect on training): per achievement, subtracted from the unlock head's logit before an
    imagined unlock is drawn. Event-balanced batches (`SamplerConfig.event_fraction` > 0) show achievement k's
    unlock r_k times as often as the data, so the head learns odds r_k times too high; the world-model stage
    and the Dyna loop write log r_k here (`deltasim.training.event_prior`). () = no shift."""
    end_prior_shift: float = 0.0
    """Readout only: subtracted from the termination head's `end` logit (with log `end_event_weight`), log r of
    the episode ends under event-balanced batches; written with `unlock_prior_shift`."""
    decoded_frames_fraction: float = 0.0
    """Share of each training batch's segments whose I-token frames are the frozen tokenizer's open-loop
    decodings of the true tokens (`training.decoded_frame_cache`), the kind of frame the dream feeds back,
    instead of the real frames; 0 is the paper. Used by the world-model stage (which freezes the tokenizer);
    the Dyna loop, whose tokenizer changes every epoch, trains on real frames. The cache keeps one more uint8
    copy of every training frame in RAM (12 KiB per 64x64 frame: 1.7 GB for 140 000) and costs one decoder pass
    per frame, the first time its episode is sampled."""
    decoded_frames_chain: int = 16
    """Those decodings restart from the real frame every this many frames."""
    reward_position: Literal["action", "outcome"] = "action"
    """Where the reward and unlock heads read the sequence. `action` (the paper): the action token's state, before
    the transition's Delta-tokens are drawn, so an imagined step's pay and its next frame are drawn independently.
    `outcome` (beyond the paper): the state at the transition's last Delta-token z^K, which has seen all K of them,
    so the dream pays what the frame it draws shows (a wood count that rises is paid, a health count that falls
    costs); trained only on steps whose next frame is in the segment. The termination head stays at the action."""
    frames_given_pay: bool = False
    """Beyond the paper: draw each step's Delta-tokens given its pay (`deltasim.models.pay_input`). The pay is drawn
    at the action as in the paper (the unlock head's events, and the rest reward drawn by sign instead of paid as
    the head's mean), then enters z^1's prediction and z^1's input, so the next frame shows what was paid; trained
    with the real pay (teacher forcing). Needs `reward_position="action"`. False: the paper."""

