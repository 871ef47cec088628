"""Beyond the paper: the dream's world model primed with more real transitions than the LSTMs burn in on
(`ActorCriticConfig.world_model_burn_in`), so that a world model of a longer context can read more of the past."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from deltasim.config import make_config
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.dream.starts import StoreStarts
from deltasim.models.actor_critic import ActorCritic
from deltasim.models.build import build_components
from deltasim.training.actor_critic_trainer import ActorCriticTrainer
from deltasim.training.run_config import TrainAgentConfig, apply_budget


def trainer_for(store, world_model_burn_in: int | None, seed: int = 0):
    """A tiny trainer (LSTM burn-in 2, context 8 blocks) on the store, and its actor-critic config."""
    config = make_config("tiny")
    ac = dataclasses.replace(config.actor_critic, world_model_burn_in=world_model_burn_in, batch_size=3)
    torch.manual_seed(seed)
    components = build_components(config)
    sampler = SegmentSampler(EpisodeStore.open(store), "train", alpha=5.0, seed=seed)
    net = ActorCritic(ac)
    trainer = ActorCriticTrainer(net, components.tokenizer, components.world_model,
                                 StoreStarts(sampler, ac.dream_burn_in), ac, "cpu", seed=seed)
    return trainer, ac


def test_the_contexts_cut_to_their_last_transitions(crafter_store) -> None:
    trainer, _ = trainer_for(crafter_store, 5)
    contexts = trainer.sample_contexts()
    assert contexts.burn_in == 5
    short = contexts.last(2)
    assert short.burn_in == 2 and len(short) == len(contexts)
    assert torch.equal(short.frames, contexts.frames[:, -3:]) and torch.equal(short.actions, contexts.actions[:, -2:])
    assert torch.equal(short.mask, contexts.mask[:, -3:])
    assert torch.equal(contexts.last(5).frames, contexts.frames)
    with pytest.raises(ValueError, match="last"):
        contexts.last(6)


def test_the_world_model_reads_the_long_context_and_the_lstms_the_short_one(crafter_store) -> None:
    trainer, ac = trainer_for(crafter_store, 5)
    assert ac.burn_in == 2 and ac.dream_burn_in == 5
    seen = {}
    start_rows, lstm_burn_in = trainer.env.dream.start_rows, trainer.online.burn_in

    def record_start(rows, contexts):
        seen["dream"] = contexts.burn_in
        return start_rows(rows, contexts)

    def record_lstm(past, mask, state, unlocked=None):
        seen["lstm"] = past.shape[1]
        return lstm_burn_in(past, mask, state, unlocked)

    trainer.env.dream.start_rows, trainer.online.burn_in = record_start, record_lstm
    contexts = trainer.sample_contexts()
    result = trainer.train_step(contexts)
    assert seen == {"dream": 5, "lstm": 2}
    assert np.isfinite(result.loss)
    with pytest.raises(ValueError, match="5 burn-in transitions"):
        trainer.train_step(contexts.last(2))


def test_one_burn_in_for_both_is_the_paper_s(crafter_store) -> None:
    default, _ = trainer_for(crafter_store, None)
    explicit, _ = trainer_for(crafter_store, 2)
    a, b = default.train_step(), explicit.train_step()
    assert a.loss == pytest.approx(b.loss, rel=1e-6) and a.metrics.keys() == b.metrics.keys()
    for p, q in zip(default.online.parameters(), explicit.online.parameters(), strict=True):
        torch.testing.assert_close(p, q)


def test_a_bad_world_model_burn_in_is_refused(crafter_store) -> None:
    with pytest.raises(ValueError, match="at least burn_in"):
        trainer_for(crafter_store, 1)
    with pytest.raises(ValueError, match="context"):
        trainer_for(crafter_store, 8)  # 8 transitions fill the tiny world model's 8 blocks: none left to imagine
    config = make_config("tiny")
    apply_budget(TrainAgentConfig(agent_world_model_burn_in=4), config)
    assert config.actor_critic.world_model_burn_in == 4 and config.actor_critic.dream_burn_in == 4
    with pytest.raises(ValueError, match="agent-world-model-burn-in"):
        apply_budget(TrainAgentConfig(agent_world_model_burn_in=0), make_config("tiny"))
