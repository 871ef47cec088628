"""The token cache gives exactly the tokens that re-encoding each batch gives, and the same losses."""

from __future__ import annotations

import torch

from deltasim.config import make_config
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.models.build import build_components
from deltasim.training.component_trainer import WorldModelTrainer
from deltasim.training.token_cache import TokenCache


def test_cached_tokens_equal_burn_in_on_real_transitions_and_give_the_same_loss(crafter_store) -> None:
    torch.manual_seed(0)
    store = EpisodeStore.open(crafter_store)
    config = make_config("tiny")
    components = build_components(config)
    tokenizer = components.tokenizer.eval()
    cache = TokenCache(tokenizer, store, "cpu", chunk=7)  # a chunk that does not divide the episodes
    sampler = SegmentSampler(store, "train", alpha=0.0, seed=3)
    padded = 0
    for pad in ("both", "left"):
        batch = sampler.sample("world_model", 8, 40, pad=pad)  # episodes of <= 60 frames: some padding
        with torch.no_grad():
            direct = tokenizer.burn_in(batch.float_frames(), batch.actions[:, :-1])  # (B, T-1, K)
        cached = cache.batch_tokens(batch)
        valid = batch.mask[:, :-1] & batch.mask[:, 1:]
        padded += int((~valid).sum())
        assert torch.equal(cached[valid], direct[valid])
        assert bool((cached[~valid] == 0).all())
    assert padded > 0
    trainer = WorldModelTrainer(components.world_model, tokenizer, config.world_model_optim, torch.device("cpu"),
                                False)
    batch = sampler.sample("world_model", 6, config.world_model_optim.seq_len)
    plain = trainer.eval_losses(batch)
    trainer.token_cache = cache
    assert trainer.eval_losses(batch) == plain
    episodes = len(cache)
    cache.batch_tokens(batch)
    assert len(cache) == episodes  # encoded once
    cache.clear()
    assert len(cache) == 0
