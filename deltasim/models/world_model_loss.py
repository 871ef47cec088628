"""The world model's training losses (facts sheet 3.4) and the masks that decide which targets count.

Δ-token targets count only where both the source frame t and the target frame t+1 are real; reward and
termination targets count on every real frame (the reward at t is the one the action at t earned, valid even
on the last real frame of a segment cut mid-episode); with `reward_position="outcome"` the reward and unlock heads
read z^K of the transition and learn only where its next frame is real too. Padding is made canonical at the input
(`block_padding.canonical_padding`) so padding content cannot leak into predictions. Weighted terms:
total = latents_weight * CE(Δ-tokens) + rewards_weight * CE(rewards) + ends_weight * CE(ends), where the reward
and termination CEs are means weighted by `reward_event_weight` at nonzero rewards and `end_event_weight` at
episode ends (1 and 1: the paper's plain means).

With achievement memory (`num_achievements` > 0) the model also gets `unlocked` (achievements unlocked before
each action) and learns `unlocks` (those the action unlocks): the unlock term is unlocks_weight * the BCE summed
over the achievements not yet unlocked (one already unlocked cannot unlock again) and averaged over real
steps, and the reward head's target becomes r - (number of unlocks), the rest of the reward. With
`unlock_targets="every"` the head learns `events` instead (what each action did, first time or not; beyond the
paper), on every achievement at every real step: where an achievement is still locked that is the same target,
and the repeats (a second drink, a tenth sapling) add examples of what a `do` facing water does. With
`tile_target_weight` > 0 (beyond the paper) tile_target_weight * the MSE of the action-position state's
reconstruction of the player's tiles (`deltasim.models.tile_target`) joins the total, and with
`inventory_target_weight` > 0 inventory_target_weight * the cross-entropy of its naming of the frame's inventory
counts (`deltasim.models.inventory_target`). With `frames_given_pay` the Δ-tokens of each real transition are
predicted given its real pay (`deltasim.models.pay_input.real_pays`: the head's targets, the unlocks or with `every`
the events, and the sign of the rest reward), zero on padding.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F
from einops import rearrange

from deltasim.models.block_padding import canonical_padding
from deltasim.models.pay_input import segment_pays

if TYPE_CHECKING:
    from deltasim.models.world_model import WorldModel


@dataclass
class WorldModelLosses:
    """Weighted loss terms (total = latents + rewards + ends) and detached scalar metrics."""

    total: torch.Tensor
    latents: torch.Tensor
    rewards: torch.Tensor
    ends: torch.Tensor
    metrics: dict[str, torch.Tensor]
    unlocks: torch.Tensor | None = None
    tiles: torch.Tensor | None = None
    """tile_target_weight * the tile head's error (`deltasim.models.tile_target`); None when off."""
    inventory: torch.Tensor | None = None
    """inventory_target_weight * the inventory head's CE (`deltasim.models.inventory_target`); None when off."""


def world_model_losses(
    model: WorldModel,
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
    """Losses on a batch of segments.

    frames (B,T,3,64,64) float in [0,1] (None without I-tokens), actions (B,T) int64, rewards (B,T)
    float, terminated (B,T) bool, mask (B,T) bool (True on real frames), tokens (B,T-1,K) int64 from
    the frozen tokenizer; with achievement memory unlocked and unlocks (B,T,A) bool (both required), and
    events (B,T,A) bool when `config.unlock_targets == "every"`.
    Metrics are detached scalar tensors (no device sync).
    """
    b, t = actions.shape if actions.ndim == 2 else (-1, -1)
    for name, x in (("rewards", rewards), ("terminated", terminated), ("mask", mask)):
        if tuple(x.shape) != (b, t):
            raise ValueError(f"world_model_losses: {name} must be {(b, t)}, got {tuple(x.shape)}")
    if mask.dtype != torch.bool or terminated.dtype != torch.bool:
        raise TypeError("world_model_losses: mask and terminated must be bool tensors")
    if tokens.shape != (b, t - 1, model.num_tokens):
        raise ValueError(
            f"world_model_losses: tokens must be {(b, t - 1, model.num_tokens)}, "
            f"got {tuple(tokens.shape)}"
        )
    memory = model.num_achievements > 0
    if memory:
        shape = (b, t, model.num_achievements)
        if unlocked is None or unlocks is None:
            raise ValueError("world_model_losses: this world model has achievement memory (num_achievements > 0): "
                             "pass unlocked and unlocks (a store whose episodes record unlock steps)")
        if tuple(unlocked.shape) != shape or tuple(unlocks.shape) != shape:
            raise ValueError(f"world_model_losses: unlocked and unlocks must be {shape}, got "
                             f"{tuple(unlocked.shape)} and {tuple(unlocks.shape)}")
        unlocked = unlocked & mask.unsqueeze(-1)  # canonical padding: nothing unlocked on padded steps
        unlocks = unlocks & mask.unsqueeze(-1)
        if model.config.unlock_targets == "every":
            if events is None or tuple(events.shape) != shape:
                raise ValueError(f"world_model_losses: unlock_targets='every' needs events of shape {shape}, got "
                                 f"{None if events is None else tuple(events.shape)} (a store whose episodes "
                                 "record event steps)")
            events = events & mask.unsqueeze(-1)
        rewards = rewards - unlocks.sum(-1).to(rewards.dtype)  # the reward head learns the rest
    frames_in = frames if model.config.use_i_tokens else None
    frames_in, actions_in, tokens_in = canonical_padding(frames_in, actions, tokens, mask)
    tokens_in = F.pad(tokens_in, (0, 0, 0, 1))  # (B, T, K): the last block gets padding tokens
    real_transitions = mask[:, :-1] & mask[:, 1:]  # (B, T-1): frames t and t+1 both real
    pays = None
    if model.pay is not None:  # what each real transition paid, fed with its z^1 (zero where it is padding)
        pays = segment_pays(model.config.unlock_targets, rewards, unlocks if memory else None, events,
                            F.pad(real_transitions, (0, 1)))  # (B, T, P)
    out = model(frames_in, actions_in, tokens_in, unlocked=unlocked if memory else None, pays=pays)

    valid_latents = real_transitions.unsqueeze(-1).expand_as(tokens).float()  # (B,T-1,K)
    valid_frames = mask.float()  # (B, T)
    logits_tokens = out.logits_tokens[:, :-1].float()  # (B, T-1, K, V)
    ce_latents = F.cross_entropy(rearrange(logits_tokens, "b t k v -> b v t k"), tokens, reduction="none")
    ce_rewards = model.reward_cross_entropy(out.logits_rewards, rewards)  # (B, T)
    logits_ends = out.logits_ends.float()
    ce_ends = F.cross_entropy(
        rearrange(logits_ends, "b t c -> b c t"), terminated.long(), reduction="none"
    )

    def masked_mean(x: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        return (x * w).sum() / w.sum().clamp(min=1.0)

    c = model.config
    valid_rewards = valid_frames  # (B, T): where the reward and unlock heads learn
    if c.reward_position == "outcome":  # they read z^K: only transitions whose next frame is in the segment
        valid_rewards = F.pad(real_transitions.float(), (0, 1))
    reward_w = valid_rewards * (1.0 + (c.reward_event_weight - 1.0) * (rewards != 0).float())  # (B, T)
    end_w = valid_frames * (1.0 + (c.end_event_weight - 1.0) * terminated.float())  # (B, T)
    latent_ce = masked_mean(ce_latents, valid_latents)
    reward_ce = masked_mean(ce_rewards, reward_w)
    end_ce = masked_mean(ce_ends, end_w)
    latents, rewards_loss, ends = (
        c.latents_weight * latent_ce,
        c.rewards_weight * reward_ce,
        c.ends_weight * end_ce,
    )
    unlock_loss = None
    if memory:
        if c.unlock_targets == "every":
            target, counted = events, valid_rewards.unsqueeze(-1).expand_as(events)  # (B, T, A): every event
        else:
            target, counted = unlocks, (~unlocked).float() * valid_rewards.unsqueeze(-1)  # still to unlock
        bce = F.binary_cross_entropy_with_logits(out.logits_unlocks.float(), target.float(), reduction="none")
        unlock_bce = (bce * counted).sum() / valid_rewards.sum().clamp(min=1.0)
        unlock_loss = c.unlocks_weight * unlock_bce
    tile_loss = inventory_loss = None
    h_action = rearrange(out.hidden, "b (t n) e -> b t n e", n=model.tokens_per_block)[:, :, model.action_offset]
    if model.tile_target is not None:  # beyond the paper: the action state reconstructs the player's tiles
        tile_error = model.tile_target.loss(h_action, frames_in, valid_frames)  # MSE, or CE of the materials
        tile_loss = c.tile_target_weight * tile_error
    if model.inventory_target is not None:  # beyond the paper: the action state names the inventory counts
        inventory_ce, inventory_accuracy = model.inventory_target.loss(h_action, frames_in, valid_frames)
        inventory_loss = c.inventory_target_weight * inventory_ce
    with torch.no_grad():
        metrics = {
            "latent_ce": latent_ce.detach(),
            "latent_accuracy": masked_mean((logits_tokens.argmax(-1) == tokens).float(), valid_latents),
            "reward_ce": reward_ce.detach(),
            "reward_mae": masked_mean(
                (model.expected_rewards(out.logits_rewards) - rewards).abs(), valid_rewards
            ),
            "end_ce": end_ce.detach(),
            "end_accuracy": masked_mean((logits_ends.argmax(-1) == terminated).float(), valid_frames),
        }
        if memory:
            metrics["unlock_bce"] = unlock_bce.detach()
            counted_unlocks = unlocks & (valid_rewards > 0).unsqueeze(-1)  # (B, T, A)
            hits = (out.logits_unlocks > 0) & counted_unlocks
            metrics["unlock_recall"] = hits.sum().float() / counted_unlocks.sum().clamp(min=1).float()
        if tile_loss is not None:
            metrics["tile_mse" if model.tile_target.kind == "pixels" else "tile_ce"] = tile_error.detach()
        if inventory_loss is not None:
            metrics["inventory_ce"] = inventory_ce.detach()
            metrics["inventory_accuracy"] = inventory_accuracy
    extras = [x for x in (unlock_loss, tile_loss, inventory_loss) if x is not None]
    total = latents + rewards_loss + ends + sum(extras)
    return WorldModelLosses(total, latents, rewards_loss, ends, metrics, unlock_loss, tile_loss, inventory_loss)
