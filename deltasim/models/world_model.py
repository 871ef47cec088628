"""The transformer world model over [I_t, a_t, z^1_{t+1}..z^K_{t+1}] blocks (facts sheet 3.1, 3.3, 3.4).

Sequence layout. Each timestep t is one block of `tokens_per_block` = 2 + K tokens: the I-token
(a continuous CNN embedding of frame x_t, never predicted), the action a_t and the K Δ-tokens of the
transition t -> t+1. With `use_i_tokens=False` (ablation) a block is [a_t, z^1..z^K] (1 + K tokens).
Learned absolute positions index the sequence (or the KV cache) and restart at 0 on `cache.reset()`,
so a context must always start at a block boundary.

Heads (Linear -> ReLU -> Linear on selected positions): the Δ-token head reads the action and the
first K-1 Δ-tokens of a block and predicts z^1..z^K (next-token prediction inside the block); the
reward head (two-hot over symlog, or 3 sign classes) and the termination head (2 classes) read the
action position. With achievement memory (`num_achievements` > 0) the action token also carries an embedding
of the achievements unlocked so far, and an unlock head (one logit per achievement) reads the action position.
With `reward_position="outcome"` (beyond the paper) the reward and unlock heads read the state at z^K instead, the
last Δ-token of the block: the pay of a step is read after its next frame is drawn (`peek_outcome`).
With `frames_given_pay` (beyond the paper) a step's pay, drawn at the action, conditions its Δ-tokens
(`pay_input.py`): it is added to the action state read for z^1 and to z^1's input (`pays` arguments).
Training-only heads on the same state (tiles, inventory; beyond the paper) come from `state_targets.py`.

Training losses and their masks live in `world_model_loss.py` (padding made canonical at the input by
`block_padding.py`), the reward-head readouts in `reward_readout.py` and the incremental decoding
(imagination: `prime`, `step_action`, `step_token` over a cache from `new_cache`) in
`world_model_decoding.py`; the methods of the same names here delegate to them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from einops import rearrange
from torch import nn

from deltasim.config import WorldModelConfig
from deltasim.models import reward_readout
from deltasim.models import world_model_decoding as decoding
from deltasim.models.conv import FrameEncoder
from deltasim.models.fovea import Fovea
from deltasim.models.init import init_weights
from deltasim.models.inventory_target import InventoryTarget
from deltasim.models.kv_cache import KVCache, RowKVCache
from deltasim.models.pay_input import PayInput, pay_width
from deltasim.models.state_targets import state_targets
from deltasim.models.tile_target import TileTarget
from deltasim.models.transformer import Transformer
from deltasim.models.two_hot import TwoHot
from deltasim.models.world_model_decoding import ActionStepOutput as ActionStepOutput
from deltasim.models.world_model_loss import WorldModelLosses, world_model_losses

FRAME_SHAPE = (3, 64, 64)
"""(channels, height, width) of an observation frame."""
UNLOCK_PRIOR_LOGIT = -6.0
"""Initial bias of the unlock head (achievement memory): P(unlock) = 0.25% per achievement and step."""


@dataclass
class WorldModelOutput:
    """Hidden states and head outputs of a pass over T whole blocks."""

    hidden: torch.Tensor  # (B, T * tokens_per_block, E)
    logits_tokens: torch.Tensor  # (B, T, K, vocab): block t predicts z^1..z^K of transition t -> t+1
    logits_rewards: torch.Tensor  # (B, T, reward_bins)
    logits_ends: torch.Tensor  # (B, T, 2)
    logits_unlocks: torch.Tensor | None = None  # (B, T, A) with achievement memory, else None


def make_head(embed_dim: int, out_dim: int) -> nn.Sequential:
    """Linear(E, E) -> ReLU -> Linear(E, out)."""
    return nn.Sequential(nn.Linear(embed_dim, embed_dim), nn.ReLU(), nn.Linear(embed_dim, out_dim))


class WorldModel(nn.Module):
    """Δ-IRIS world model: embeddings, a causal transformer and the token/reward/termination heads."""

    def __init__(self, config: WorldModelConfig) -> None:
        super().__init__()
        self.config = config
        e, k = config.transformer.embed_dim, config.tokens_per_frame
        self.num_tokens = k
        self.action_offset = 1 if config.use_i_tokens else 0  # index of the action inside a block
        self.tokens_per_block = self.action_offset + 1 + k
        self.max_tokens = self.tokens_per_block * config.transformer.max_blocks
        self.fovea: Fovea | None = None
        if config.fovea_dim and not config.use_i_tokens:
            raise ValueError("WorldModelConfig: a fovea (fovea_dim > 0) adds to the I-token; it needs use_i_tokens")
        if config.use_i_tokens:
            side = FRAME_SHAPE[1] // 2 ** sum(config.frame_cnn.downsample)
            if side * side * config.frame_cnn_latent_dim != e:
                raise ValueError(
                    f"WorldModelConfig: the I-token CNN gives {side}x{side}x{config.frame_cnn_latent_dim} = "
                    f"{side * side * config.frame_cnn_latent_dim} values but transformer.embed_dim is {e}; "
                    "set frame_cnn_latent_dim = embed_dim / (side * side)"
                )
            self.frame_cnn = FrameEncoder(FRAME_SHAPE[0], config.frame_cnn_latent_dim, config.frame_cnn)
            self.frame_norm = nn.LayerNorm(e)
            if config.fovea_dim:
                self.fovea = Fovea(config.fovea_box, config.fovea_dim, e, FRAME_SHAPE, config.fovea_lr_scale)
        self.action_embedding = nn.Embedding(config.num_actions, e)
        self.token_embedding = nn.Embedding(config.vocab_size, e)
        self.position_embedding = nn.Embedding(self.max_tokens, e)
        self.transformer = Transformer(config.transformer)
        self.head_tokens = make_head(e, config.vocab_size)
        self.head_rewards = make_head(e, reward_readout.reward_head_size(config))
        self.head_ends = make_head(e, 2)
        if config.reward_position not in ("action", "outcome"):
            raise ValueError(f"WorldModelConfig.reward_position must be 'action' or 'outcome', got "
                             f"{config.reward_position!r}")
        if config.num_achievements < 0:
            raise ValueError(f"WorldModelConfig.num_achievements must be >= 0, got {config.num_achievements}")
        self.num_achievements = config.num_achievements
        if self.num_achievements:
            self.unlocked_embedding = nn.Linear(self.num_achievements, e, bias=False)
            self.head_unlocks = make_head(e, self.num_achievements)
        self.pay: PayInput | None = None
        if config.frames_given_pay:
            if config.reward_position != "action":
                raise ValueError("WorldModelConfig: frames_given_pay draws the pay at the action before the "
                                 "Δ-tokens; it needs reward_position='action'")
            self.pay = PayInput(pay_width(config.num_achievements), e)
        self.tile_target: TileTarget | None
        self.inventory_target: InventoryTarget | None
        self.tile_target, self.inventory_target = state_targets(config, FRAME_SHAPE)  # training-only heads
        self.two_hot = TwoHot(config.reward_bins, *config.reward_range)
        self.apply(init_weights)
        if self.num_achievements:  # prior: an unlock is rare (~1 in 400 achievement-steps of Crafter data)
            nn.init.constant_(self.head_unlocks[-1].bias, UNLOCK_PRIOR_LOGIT)
        if self.fovea is not None:
            self.fovea.zero_output()  # after init_weights: a fovea adds nothing until trained
        if self.pay is not None:
            self.pay.zero_()  # the pay changes nothing until trained
        self.set_gain_floor(config.imagined_gain_floor)

    def set_gain_floor(self, floor: float) -> None:
        """Imagined positive rewards below `floor` are paid as 0 from now on (`imagined_gain_floor`)."""
        if not (math.isfinite(floor) and floor >= 0):
            raise ValueError(f"imagined_gain_floor must be a finite number >= 0, got {floor}")
        self.config.imagined_gain_floor = float(floor)

    @property
    def reward_offset(self) -> int:
        """Index inside a block of the state the reward and unlock heads read: the action, or z^K (the block's last
        token) with `reward_position="outcome"`."""
        return self.action_offset if self.config.reward_position == "action" else self.tokens_per_block - 1

    # ----------------------------------------------------------------- embeddings
    def embed_frame(self, frames: torch.Tensor) -> torch.Tensor:
        """I-tokens: frames (..., 3, 64, 64) float in [0, 1] -> (..., E)."""
        if not self.config.use_i_tokens:
            raise RuntimeError("WorldModel.embed_frame: this model was built with use_i_tokens=False")
        if tuple(frames.shape[-3:]) != FRAME_SHAPE or not frames.is_floating_point():
            raise ValueError(
                f"WorldModel: frames must be float (..., 3, 64, 64) in [0, 1], got {frames.dtype} "
                f"{tuple(frames.shape)}"
            )
        lead = frames.shape[:-3]
        flat = frames.reshape(-1, *FRAME_SHAPE)  # (N, 3, 64, 64)
        z = self.frame_cnn(flat)  # (N, c, h, w)
        z = self.frame_norm(rearrange(z, "n c h w -> n (h w c)"))  # (N, E)
        if self.fovea is not None:
            z = z + self.fovea(flat)  # (N, E)
        return z.reshape(*lead, -1)

    def embed_actions(self, actions: torch.Tensor, unlocked: torch.Tensor | None = None) -> torch.Tensor:
        """Action tokens (...) -> (..., E); with achievement memory plus the embedding of `unlocked` (..., A)
        bool, the achievements unlocked before the action (None: none unlocked)."""
        emb = self.action_embedding(actions)
        if unlocked is None or not self.num_achievements:
            return emb
        if tuple(unlocked.shape) != (*actions.shape, self.num_achievements):
            raise ValueError(f"WorldModel: unlocked must be {(*actions.shape, self.num_achievements)} bool, got "
                             f"{tuple(unlocked.shape)}")
        return emb + self.unlocked_embedding(unlocked.to(emb.dtype))

    def unlock_logits(self, hidden: torch.Tensor) -> torch.Tensor | None:
        """The unlock head on action-position states (..., E) -> (..., A); None without achievement memory."""
        return self.head_unlocks(hidden) if self.num_achievements else None

    def first_token_logits(self, hidden: torch.Tensor, pays: torch.Tensor | None = None) -> torch.Tensor:
        """The Δ-token head on action states (..., E) -> logits of z^1 (..., vocab); with `frames_given_pay` given
        the steps' pays (..., P) (None: no pay)."""
        if self.pay is not None and pays is not None:
            hidden = hidden + self.pay.query(self.pay.check(pays, tuple(hidden.shape[:-1])).to(hidden.dtype))
        return self.head_tokens(hidden)

    def embed_tokens(self, tokens: torch.Tensor, pays: torch.Tensor | None = None) -> torch.Tensor:
        """Δ-token embeddings (B, T, K) -> (B, T, K, E); with `frames_given_pay` the pays (B, T, P) are added to
        each block's z^1 (None: no pay)."""
        emb = self.token_embedding(tokens)
        if self.pay is None or pays is None:
            return emb
        pay = self.pay.embed(self.pay.check(pays, tuple(tokens.shape[:2])).to(emb.dtype))  # (B, T, E)
        return torch.cat([emb[:, :, :1] + pay.unsqueeze(2), emb[:, :, 1:]], dim=2)

    def _blocks(
        self, frame_emb: torch.Tensor | None, actions: torch.Tensor, tokens: torch.Tensor,
        unlocked: torch.Tensor | None = None, pays: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Interleave T blocks: I (B,T,E) | None, actions (B,T), tokens (B,T,K), unlocked (B,T,A) | None, pays
        (B,T,P) | None -> (B, T * tpb, E)."""
        parts = [self.embed_actions(actions, unlocked).unsqueeze(2), self.embed_tokens(tokens, pays)]  # (B,T,1|K,E)
        if frame_emb is not None:
            parts.insert(0, frame_emb.unsqueeze(2))
        return rearrange(torch.cat(parts, dim=2), "b t n e -> b (t n) e")

    def _frame_embeddings(
        self, frames: torch.Tensor | None, frame_embeddings: torch.Tensor | None, num: int
    ) -> torch.Tensor | None:
        """I-tokens (B, num, E) from frames or given embeddings; None without I-tokens."""
        if not self.config.use_i_tokens:
            return None
        if (frames is None) == (frame_embeddings is None):
            raise ValueError("WorldModel: pass exactly one of frames / frame_embeddings (I-tokens are on)")
        emb = self.embed_frame(frames) if frame_embeddings is None else frame_embeddings
        if emb.ndim != 3 or emb.shape[1] != num:
            raise ValueError(f"WorldModel: expected {num} frames per sample, got I-tokens {tuple(emb.shape)}")
        return emb

    def _check_blocks(self, actions: torch.Tensor, tokens: torch.Tensor, num_blocks: int) -> None:
        if actions.ndim != 2 or actions.shape[1] != num_blocks:
            raise ValueError(f"WorldModel: actions must be (B, {num_blocks}), got {tuple(actions.shape)}")
        if tokens.shape != (*actions.shape, self.num_tokens):
            raise ValueError(
                f"WorldModel: tokens must be {(*actions.shape, self.num_tokens)}, got {tuple(tokens.shape)}"
            )

    # ----------------------------------------------------------------- full passes
    def forward_embeddings(self, embeddings: torch.Tensor, cache: KVCache | None = None) -> torch.Tensor:
        """Add positions (starting at the cache length) and run the transformer: (B,T,E) -> (B,T,E)."""
        if isinstance(cache, RowKVCache):
            positions = cache.positions(embeddings.shape[1])  # (B, T), each row from its own length
        else:
            start = 0 if cache is None else cache.length
            end = start + embeddings.shape[1]
            if end > self.max_tokens:
                raise ValueError(
                    f"WorldModel: positions [{start}, {end}) exceed the context of {self.max_tokens} tokens; "
                    "reset the cache and re-prime it with the most recent blocks"
                )
            positions = torch.arange(start, end, device=embeddings.device)
        return self.transformer(embeddings + self.position_embedding(positions), cache)

    def forward(
        self,
        frames: torch.Tensor | None,
        actions: torch.Tensor,
        tokens: torch.Tensor,
        cache: KVCache | None = None,
        unlocked: torch.Tensor | None = None,
        pays: torch.Tensor | None = None,
    ) -> WorldModelOutput:
        """One pass over T whole blocks: frames (B,T,3,64,64) (None without I-tokens), actions (B,T),
        tokens (B,T,K) (the last block's are padding when unknown), unlocked (B,T,A) bool with achievement
        memory (None: nothing unlocked), pays (B,T,P) with `frames_given_pay` (None: no pay). A cache must sit at
        a block boundary."""
        num_blocks = actions.shape[1] if actions.ndim == 2 else -1
        self._check_blocks(actions, tokens, num_blocks)
        if cache is not None and cache.length % self.tokens_per_block != 0:
            raise ValueError(f"WorldModel.forward: cache length {cache.length} is not at a block boundary")
        hidden = self.forward_embeddings(
            self._blocks(self._frame_embeddings(frames, None, num_blocks), actions, tokens, unlocked, pays), cache
        )
        h = rearrange(hidden, "b (t n) e -> b t n e", n=self.tokens_per_block)
        off, k = self.action_offset, self.num_tokens
        h_action = h[:, :, off]  # (B, T, E)
        h_reward = h[:, :, self.reward_offset]  # (B, T, E): the action, or z^K with reward_position="outcome"
        return WorldModelOutput(
            hidden=hidden,
            logits_tokens=torch.cat([self.first_token_logits(h_action, pays).unsqueeze(2),  # z^1 from a
                                     self.head_tokens(h[:, :, off + 1 : off + k])], dim=2),  # z^2..z^K from z^1..z^{K-1}
            logits_rewards=self.head_rewards(h_reward),
            logits_ends=self.head_ends(h_action),
            logits_unlocks=self.unlock_logits(h_reward),
        )

    def compute_loss(
        self,
        frames: torch.Tensor | None,
        actions: torch.Tensor,
        rewards: torch.Tensor,
        terminated: torch.Tensor,
        mask: torch.Tensor,
        tokens: torch.Tensor,
        unlocked: torch.Tensor | None = None,
        unlocks: torch.Tensor | None = None,
        events: torch.Tensor | None = None,
    ) -> WorldModelLosses:
        """Losses on a batch of segments; see `world_model_loss.world_model_losses` (same arguments)."""
        return world_model_losses(self, frames, actions, rewards, terminated, mask, tokens, unlocked, unlocks,
                                  events)

    # ----------------------------------------------------------------- rewards (see reward_readout.py)
    def reward_cross_entropy(self, logits: torch.Tensor, rewards: torch.Tensor) -> torch.Tensor:
        """Per-position CE of the reward head: logits (..., C), rewards (...) -> (...)."""
        return reward_readout.reward_cross_entropy(self.config, self.two_hot, logits, rewards)

    def expected_rewards(self, logits: torch.Tensor) -> torch.Tensor:
        """The mean reward under the reward head: logits (..., C) -> (...)."""
        return reward_readout.expected_rewards(self.config, self.two_hot, logits)

    def imagined_rewards(self, logits: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Rewards of imagined steps (the two-hot mean, or a sampled sign class - 1): (..., C) -> (...)."""
        return reward_readout.imagined_rewards(self.config, self.two_hot, logits, generator)

    def imagined_rest_signs(self, logits: torch.Tensor, generator: torch.Generator | None = None
                            ) -> tuple[torch.Tensor, torch.Tensor]:
        """Rewards of imagined steps drawn by sign (`frames_given_pay`): (..., C) -> (rewards (...), signs (...))."""
        return reward_readout.imagined_rest_signs(self.config, self.two_hot, logits, generator)

    def imagined_events(self, logits: torch.Tensor, draws: torch.Tensor) -> torch.Tensor:
        """What the unlock head says an imagined step did (before the unlocked set masks it): (..., A) bool."""
        return reward_readout.imagined_events(self.config, logits, draws)

    def imagined_terminations(self, logits: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Terminations of imagined steps, sampled from the calibrated end head: (..., 2) -> (...) bool."""
        return reward_readout.imagined_terminations(self.config, logits, generator)

    def imagined_unlocks(self, logits: torch.Tensor, unlocked: torch.Tensor,
                         generator: torch.Generator | None = None, draws: torch.Tensor | None = None) -> torch.Tensor:
        """Achievements an imagined step unlocks, sampled among those not in `unlocked` (or compared with the
        uniforms `draws`): (..., A) -> (..., A) bool."""
        return reward_readout.imagined_unlocks(self.config, logits, unlocked, generator, draws)

    # ----------------------------------------------------------------- incremental decoding
    def new_cache(
        self, batch_size: int, device: torch.device | str, dtype: torch.dtype = torch.float32
    ) -> KVCache:
        """An empty KV cache for `batch_size` sequences of up to `max_tokens` tokens."""
        return self.transformer.new_cache(batch_size, self.max_tokens, device, dtype)

    def new_row_cache(
        self, batch_size: int, device: torch.device | str, dtype: torch.dtype = torch.float32
    ) -> RowKVCache:
        """An empty cache whose rows are independent episodes with their own lengths (the dream env's)."""
        return self.transformer.new_cache(batch_size, self.max_tokens, device, dtype, per_row=True)

    @torch.no_grad()
    def prime(
        self,
        cache: KVCache,
        frames: torch.Tensor | None,
        actions: torch.Tensor,
        tokens: torch.Tensor,
        mask: torch.Tensor | None = None,
        frame_embeddings: torch.Tensor | None = None,
        open_block: bool = False,
        unlocked: torch.Tensor | None = None,
        pays: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Reset `cache` and feed [I_0, a_0, z_1, ..., I_n] (or stop before z^K_n with `open_block`):
        hidden states (B, L, E); see `world_model_decoding.prime` (same arguments)."""
        return decoding.prime(self, cache, frames, actions, tokens, mask, frame_embeddings, open_block, unlocked,
                              pays)

    @torch.no_grad()
    def step_action(
        self,
        cache: KVCache,
        actions: torch.Tensor,
        frames: torch.Tensor | None = None,
        last_tokens: torch.Tensor | None = None,
        frame_embeddings: torch.Tensor | None = None,
        unlocked: torch.Tensor | None = None,
    ) -> ActionStepOutput:
        """Feed [z^K?, I-token?, a] (B,) and read the action position's heads; see
        `world_model_decoding.step_action` (same arguments)."""
        return decoding.step_action(self, cache, actions, frames, last_tokens, frame_embeddings, unlocked)

    @torch.no_grad()
    def peek_outcome(self, cache: KVCache, last_tokens: torch.Tensor) -> decoding.OutcomeOutput:
        """Feed z^K (B,), read the reward and unlock heads at it, and rewind the cache (reward_position="outcome");
        see `world_model_decoding.peek_outcome`."""
        return decoding.peek_outcome(self, cache, last_tokens)

    @torch.no_grad()
    def step_token(self, cache: KVCache, tokens: torch.Tensor, pays: torch.Tensor | None = None) -> torch.Tensor:
        """Feed Δ-token z^k (B,) for k < K (z^1 with the step's pays (B, P) under `frames_given_pay`) and return the
        logits of z^{k+1}: (B, vocab)."""
        return decoding.step_token(self, cache, tokens, pays)
