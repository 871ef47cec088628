"""Incremental decoding with the world model over a KV cache (imagination), all under no_grad.

With a cache from `WorldModel.new_cache` (or `new_row_cache`):
  1. `prime(cache, frames (B,n+1), actions (B,n), tokens (B,n,K))` resets the cache and feeds
     [I_0, a_0, z_1, ..., I_{n-1}, a_{n-1}, z_n, I_n] in one pass (n * tokens_per_block + 1 tokens).
  2. `step_action(cache, a_n)` -> reward/end logits of (x_n, a_n) and the logits of z^1_{n+1} (with
     `frames_given_pay`: draw the pay first, then `WorldModel.first_token_logits(hidden, pays)`).
  3. `step_token(cache, z^k)` for k = 1..K-1 -> logits of z^{k+1} (z^1 with the pays under `frames_given_pay`).
     With `reward_position="outcome"`, `peek_outcome(cache, z^K)` then gives the step's reward and unlock logits
     and leaves the cache as it was.
  4. Next step: `step_action(cache, a_{n+1}, frames=x_{n+1}, last_tokens=z^K_{n+1})` feeds
     [z^K, I_{n+1}, a_{n+1}] in one call, so an imagined step costs K transformer calls
     (`prime(..., open_block=True)` leaves a primed cache in that same state).
Each step adds `tokens_per_block` tokens; when `cache.tokens_left` is too small, re-prime with the most
recent blocks (`prime` with their frames, or their cached I-token embeddings via `frame_embeddings`) —
keeping a suffix of the cache in place is invalid with absolute positions.

The functions take the model first; `WorldModel.prime` / `step_action` / `step_token` delegate here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from deltasim.models.block_padding import canonical_padding
from deltasim.models.kv_cache import KVCache

if TYPE_CHECKING:
    from deltasim.models.world_model import WorldModel


@dataclass
class ActionStepOutput:
    """What the action position predicts during imagination."""

    hidden: torch.Tensor  # (B, E) transformer output at the action position
    logits_rewards: torch.Tensor | None  # (B, reward_bins); None with reward_position="outcome" (see peek_outcome)
    logits_ends: torch.Tensor  # (B, 2)
    logits_token: torch.Tensor | None  # (B, vocab) logits of z^1; None with frames_given_pay (drawn given the pay)
    logits_unlocks: torch.Tensor | None = None  # (B, A) with achievement memory at the action, else None


@dataclass
class OutcomeOutput:
    """What the z^K position predicts during imagination (reward_position="outcome")."""

    hidden: torch.Tensor  # (B, E) transformer output at z^K
    logits_rewards: torch.Tensor  # (B, reward_bins)
    logits_unlocks: torch.Tensor | None = None  # (B, A) with achievement memory, else None


@torch.no_grad()
def prime(
    model: WorldModel,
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
    """Reset `cache` and feed [I_0, a_0, z_1, ..., I_{n-1}, a_{n-1}, z_n, I_n] in one pass.

    frames (B, n+1, 3, 64, 64) or precomputed I-tokens `frame_embeddings` (B, n+1, E) (neither
    without I-tokens), actions (B, n), tokens (B, n, K). An optional mask (B, n+1) of real frames
    makes padding canonical exactly as in training. `open_block=True` (n >= 1) stops before z^K_n and
    I_n: the cache ends where a step's K-1 `step_token` calls leave it, and the next `step_action`
    feeds them with its action (`last_tokens`, `frame_embeddings`), one call fewer per step. With
    achievement memory, `unlocked` (B, n, A) bool are the achievements unlocked before each action; with
    `frames_given_pay`, `pays` (B, n, P) the pays of the n transitions (None: no pay; zeroed where the mask
    says a transition is padding). Returns the hidden states (B, L, E).
    """
    cache.reset()
    n = actions.shape[1] if actions.ndim == 2 else -1
    model._check_blocks(actions, tokens, n)
    if open_block and n < 1:
        raise ValueError("WorldModel.prime: open_block needs at least one block (n >= 1)")
    if mask is not None:
        if tuple(mask.shape) != (actions.shape[0], n + 1) or mask.dtype != torch.bool:
            raise ValueError(f"WorldModel.prime: mask must be bool (B, {n + 1}), got {tuple(mask.shape)}")
        if frame_embeddings is not None:
            raise ValueError("WorldModel.prime: mask needs frames, not precomputed frame_embeddings")
        frames, actions, tokens = canonical_padding(frames, actions, tokens, mask)
        if pays is not None:
            pays = pays * (mask[:, :-1] & mask[:, 1:]).unsqueeze(-1).to(pays.dtype)  # real transitions only
    frame_emb = model._frame_embeddings(frames, frame_embeddings, n + 1)  # (B, n+1, E) | None
    embeddings = model._blocks(None if frame_emb is None else frame_emb[:, :n], actions, tokens, unlocked, pays)
    if open_block:
        embeddings = embeddings[:, :-1]  # hold back z^K_n (and I_n, never appended)
    elif frame_emb is not None:
        embeddings = torch.cat([embeddings, frame_emb[:, n:]], dim=1)  # trailing I_n
    if embeddings.shape[1] == 0:
        return embeddings
    return model.forward_embeddings(embeddings, cache)


@torch.no_grad()
def step_action(
    model: WorldModel,
    cache: KVCache,
    actions: torch.Tensor,
    frames: torch.Tensor | None = None,
    last_tokens: torch.Tensor | None = None,
    frame_embeddings: torch.Tensor | None = None,
    unlocked: torch.Tensor | None = None,
) -> ActionStepOutput:
    """Feed [z^K of the previous step?, I-token?, a] (B,) and read the action position's heads (the reward and
    unlock heads only with reward_position="action"; an "outcome" model's are read by `peek_outcome`).

    What must come before the action depends on where the cache stands: right after `prime` (or an
    I-token) nothing; after the previous step's K-1 `step_token` calls, `last_tokens` (its sampled
    z^K) and the new frame (`frames` (B,3,64,64) or `frame_embeddings` (B,E)); on an empty cache
    the frame alone. With achievement memory, `unlocked` (B, A) bool are those unlocked before the action.
    """
    pos, off, tpb = cache.length % model.tokens_per_block, model.action_offset, model.tokens_per_block
    need_last = pos == tpb - 1 and pos != off
    need_frame = model.config.use_i_tokens and pos != off
    if pos not in (off, tpb - 1, 0):
        raise ValueError(f"WorldModel.step_action: the cache is mid-block (position {pos} of {tpb})")
    has_frame = frames is not None or frame_embeddings is not None
    if need_last != (last_tokens is not None) or need_frame != has_frame:
        raise ValueError(
            f"WorldModel.step_action: at block position {pos} the cache needs "
            f"last_tokens={'yes' if need_last else 'no'} and a frame={'yes' if need_frame else 'no'}"
        )
    parts = []
    if need_last:
        parts.append(model.token_embedding(last_tokens))  # (B, E)
    if need_frame:
        parts.append(model.embed_frame(frames) if frame_embeddings is None else frame_embeddings)
    parts.append(model.embed_actions(actions, unlocked))
    hidden = model.forward_embeddings(torch.stack(parts, dim=1), cache)[:, -1]  # (B, E)
    at_action = model.config.reward_position == "action"  # else the pay is read at z^K by peek_outcome
    return ActionStepOutput(
        hidden=hidden,
        logits_rewards=model.head_rewards(hidden) if at_action else None,
        logits_ends=model.head_ends(hidden),
        logits_token=None if model.pay is not None else model.head_tokens(hidden),
        logits_unlocks=model.unlock_logits(hidden) if at_action else None,
    )


@torch.no_grad()
def step_token(model: WorldModel, cache: KVCache, tokens: torch.Tensor,
               pays: torch.Tensor | None = None) -> torch.Tensor:
    """Feed Δ-token z^k (B,) for k < K and return the logits of z^{k+1}: (B, vocab). With `frames_given_pay`, z^1
    comes with the step's pays (B, P), the pay its draw was given (required there, refused elsewhere)."""
    pos = cache.length % model.tokens_per_block
    k = pos - model.action_offset  # index k of the Δ-token z^k being fed
    if not 1 <= k < model.num_tokens:
        raise ValueError(
            f"WorldModel.step_token: the cache is at block position {pos} of {model.tokens_per_block}; "
            f"step_token feeds Δ-tokens z^1..z^{model.num_tokens - 1} after step_action (z^K goes to the "
            "next step_action as last_tokens)"
        )
    if (pays is not None) != (model.pay is not None and k == 1):
        raise ValueError("WorldModel.step_token: pays go with z^1 of a frames_given_pay model, and only there "
                         f"(this is z^{k}, frames_given_pay={model.pay is not None})")
    emb = model.embed_tokens(tokens[:, None, None], None if pays is None else pays[:, None])[:, 0]  # (B, 1, E)
    hidden = model.forward_embeddings(emb, cache)  # (B, 1, E)
    return model.head_tokens(hidden[:, 0])


@torch.no_grad()
def peek_outcome(model: WorldModel, cache: KVCache, last_tokens: torch.Tensor) -> OutcomeOutput:
    """Feed the step's last Δ-token z^K (B,), read the reward and unlock heads at it, then rewind the cache by
    that one token, so the cache stays where the step's K-1 `step_token` calls left it and the next `step_action`
    feeds z^K again with the next frame and action (at the same position: the same keys and values). An imagined
    step of a `reward_position="outcome"` model thus costs K + 1 transformer calls and leaves the same state."""
    if model.config.reward_position != "outcome":
        raise ValueError("WorldModel.peek_outcome: this model reads its rewards at the action "
                         "(reward_position='action'); use step_action's heads")
    pos = cache.length % model.tokens_per_block
    if pos != model.tokens_per_block - 1:
        raise ValueError(f"WorldModel.peek_outcome: the cache must stand before z^K (block position "
                         f"{model.tokens_per_block - 1}), it is at {pos}")
    hidden = model.forward_embeddings(model.token_embedding(last_tokens).unsqueeze(1), cache)[:, 0]  # (B, E)
    cache.rewind(1)
    return OutcomeOutput(hidden=hidden, logits_rewards=model.head_rewards(hidden),
                         logits_unlocks=model.unlock_logits(hidden))
