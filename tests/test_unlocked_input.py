"""The actor-critic's unlocked-achievement input (`ActorCriticConfig.unlocked_input`, beyond the paper): a zero
init that leaves a warm start's actions unchanged, the dream's achievement memory feeding it in training, the
real env's `achievements_vector` feeding it in evaluation, and checkpoints that keep it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.config import make_config
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.data.unlocks import NUM_ACHIEVEMENTS
from deltasim.dream.dream_env import DreamVectorEnv
from deltasim.dream.starts import StoreStarts
from deltasim.eval.real_eval import evaluate_policy
from deltasim.models.actor_critic import ActorCritic
from deltasim.models.build import build_components
from deltasim.training.actor_critic_trainer import ActorCriticTrainer
from deltasim.training.agents import ActorCriticPolicy, native_agent_from_checkpoint
from deltasim.training.warm_start import load_actor_critic

A = NUM_ACHIEVEMENTS


def reading_config(unlocked_input: int = A):
    config = make_config("tiny")
    config.world_model.num_achievements = A
    config.actor_critic.unlocked_input = unlocked_input
    return config


def test_a_warm_start_gains_the_input_at_zero_and_then_reads_it(tmp_path) -> None:
    config = make_config("tiny")
    torch.manual_seed(0)
    components = build_components(config)
    path = save_checkpoint(tmp_path / "plain.safetensors", config, {
        "tokenizer": components.tokenizer, "world_model": components.world_model,
        "actor_critic": ActorCritic(config.actor_critic)})
    ckpt = load_checkpoint(path)  # a frames-only actor-critic
    plain = ActorCritic(ckpt.config.actor_critic)
    ckpt.load_into("actor_critic", plain)
    reading = ActorCritic(dataclasses.replace(ckpt.config.actor_critic, unlocked_input=A))
    load_actor_critic(ckpt, reading)
    assert reading.reads_unlocked and not plain.reads_unlocked
    frames = torch.rand(3, 3, 64, 64)
    bits = torch.rand(3, A) < 0.5
    out_plain = plain(frames, plain.initial_state(3))
    out_reading = reading(frames, reading.initial_state(3), bits)
    torch.testing.assert_close(out_reading.logits, out_plain.logits)  # zero init: acts as the source did
    with torch.no_grad():
        reading.unlocked_proj.weight.normal_()
    a = reading(frames, reading.initial_state(3), bits).logits
    b = reading(frames, reading.initial_state(3), ~bits).logits
    assert not torch.allclose(a, b)  # once trained, the bits change the policy
    with pytest.raises(ValueError, match="reads the unlocked achievements"):
        reading(frames, reading.initial_state(3))
    with pytest.raises(ValueError, match="unlocked must be"):
        reading(frames, reading.initial_state(3), bits[:, :5])
    burned = reading.burn_in(frames.unsqueeze(1), None, reading.initial_state(3), bits.unsqueeze(1))
    torch.testing.assert_close(burned.hx, reading(frames, reading.initial_state(3), bits).state.hx)


def test_the_trainer_feeds_the_dream_memory_to_the_policy(crafter_store) -> None:
    config = reading_config()
    torch.manual_seed(0)
    components = build_components(config)
    sampler = SegmentSampler(EpisodeStore.open(crafter_store), "train", alpha=5.0, seed=0)
    ac = config.actor_critic
    starts = StoreStarts(sampler, ac.burn_in)
    trainer = ActorCriticTrainer(ActorCritic(ac), components.tokenizer, components.world_model, starts, ac, "cpu")
    lrs = [g["lr"] for g in trainer.optimizer.param_groups]
    assert lrs == [ac.lr, ac.lr * ac.unlocked_lr_scale]  # the zero-initialised input learns faster
    contexts = trainer.sample_contexts()
    bits = contexts.unlocked_bits(A, "cpu")
    assert bits.any(), "the store's random play should have unlocked something"
    with torch.no_grad():  # a nonzero read-out, so the bits reach the loss and the weights get a gradient
        trainer.online.actor.weight.normal_(std=0.1)
    before = trainer.online.unlocked_proj.weight.detach().clone()
    trainer.train_step(contexts)
    assert not torch.equal(trainer.online.unlocked_proj.weight, before)
    # the dream env reports its memory as the real env does: (N, A) unlocked achievements in the info
    env = DreamVectorEnv(components.tokenizer, components.world_model, starts, num_envs=2, render_mode=None)
    _, info = env.reset(seed=0)
    assert info["achievements_vector"].shape == (2, A)
    with pytest.raises(ValueError, match="tracks 22"):
        bad = dataclasses.replace(ac, unlocked_input=5)
        ActorCriticTrainer(ActorCritic(bad), components.tokenizer, components.world_model, starts, bad, "cpu")


def test_real_evaluation_and_checkpoints_carry_the_input(tmp_path) -> None:
    config = reading_config()
    torch.manual_seed(0)
    components = build_components(config)
    net = ActorCritic(config.actor_critic)
    with torch.no_grad():
        net.unlocked_proj.weight.normal_()
        net.actor.weight.normal_(std=0.1)
    path = save_checkpoint(tmp_path / "reading.safetensors", config, {"tokenizer": components.tokenizer,
                                                                      "world_model": components.world_model,
                                                                      "actor_critic": net})
    agent = native_agent_from_checkpoint(load_checkpoint(path))
    assert agent.policy.net.reads_unlocked
    torch.testing.assert_close(agent.policy.net.unlocked_proj.weight, net.unlocked_proj.weight)

    seen = []

    class Recording(ActorCriticPolicy):
        def observe_infos(self, infos: dict) -> None:
            super().observe_infos(infos)
            seen.append(self.unlocked.clone())

    policy = Recording(agent.policy.net, seed=0)
    with pytest.raises(ValueError, match="observe_infos"):
        policy(np.zeros((2, 64, 64, 3), np.uint8))
    result = evaluate_policy(policy, "crafter", num_envs=2, num_episodes=2, seed=5, length=40)
    assert len(result.returns) == 2
    assert all(s.shape == (2, A) and s.dtype == torch.bool for s in seen)
    assert not seen[0].any()  # nothing unlocked at the start of an episode
    unlocked_any = any(sum(a.values()) > 0 for a in result.achievements)
    assert unlocked_any == any(s.any().item() for s in seen)  # the bits follow the episodes' unlocks
    with pytest.raises(ValueError, match="achievements_vector"):
        policy.observe_infos({})


def test_the_tiny_loop_trains_and_evaluates_a_reading_agent(tmp_path) -> None:
    from deltasim.training.dyna import DynaLoop
    from deltasim.training.run_config import TrainAgentConfig
    from deltasim.training.run_state import read_progress

    run_dir = tmp_path / "run"
    options = TrainAgentConfig(run_dir=run_dir, preset="tiny", device="cpu", progress=False, epochs=2,
                               achievement_memory=True, agent_unlocked_input=True)
    DynaLoop(options).run()  # epoch 2 collects with the agent, which reads the real env's info
    assert read_progress(run_dir).epochs_completed == 2
    ckpt = load_checkpoint(run_dir / "latest.safetensors")
    assert ckpt.config.actor_critic.unlocked_input == A
    net = ActorCritic(ckpt.config.actor_critic)
    ckpt.load_into("actor_critic", net)
    assert net.unlocked_proj.weight.abs().sum() > 0  # trained from the dream's memory
