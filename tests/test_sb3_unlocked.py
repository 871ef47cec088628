"""SB3 agents that observe the unlocked achievements (`DynaConfig.sb3_unlocked_input`): the dream's dict
observations match its achievement memory (final observations included), real SB3 PPO learns on them, its
policy reads the flags, and it acts in real Crafter from the env's infos."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from gymnasium.vector import AutoresetMode

from deltasim.checkpoint import load_checkpoint
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.dream.dream_env import DreamVectorEnv
from deltasim.dream.registration import load_components
from deltasim.dream.starts import StoreStarts
from deltasim.dream.unlocked_observation import UnlockedObservation, with_unlocked
from deltasim.eval.real_eval import evaluate_policy

pytest.importorskip("stable_baselines3")


@pytest.fixture(scope="module")
def memory_ckpt(crafter_store, tmp_path_factory):
    """A tiny checkpoint whose world model has achievement memory."""
    from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model

    out = tmp_path_factory.mktemp("unlocked") / "wm.safetensors"
    return load_checkpoint(train_world_model(WorldModelStageConfig(
        data=crafter_store, out=out, preset="tiny", device="cpu", tokenizer_steps=2, world_model_steps=2,
        eval_every=100, eval_batches=1, eval_rollouts=0, progress=False, achievement_memory=True)))


def _starts(ckpt, store) -> StoreStarts:
    sampler = SegmentSampler(EpisodeStore.open(store), "train", alpha=ckpt.config.sampler.alpha, seed=0)
    return StoreStarts(sampler, ckpt.config.actor_critic.burn_in)


def test_dict_observations_follow_the_dream_memory(memory_ckpt, tiny_ckpt, crafter_store) -> None:
    components = load_components(memory_ckpt, "cpu")
    dream = DreamVectorEnv(components.tokenizer, components.world_model, _starts(memory_ckpt, crafter_store),
                           num_envs=3, horizon=3, autoreset_mode=AutoresetMode.SAME_STEP, render_mode=None)
    env = UnlockedObservation(dream, 22)
    assert env.single_observation_space["unlocked"].shape == (22,)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert np.array_equal(obs["unlocked"], (info["achievements_vector"] > 0).astype(np.float32))
    ended = False
    for _ in range(3):  # the horizon truncates every dream at step 3: its final observation is a dict too
        obs, _, terminated, truncated, info = env.step(np.zeros(3, np.int64))
        assert env.observation_space.contains(obs)
        assert np.array_equal(obs["unlocked"], info["achievements_vector"] > 0)
        if (terminated | truncated).any():
            ended = True
            final = info["final_obs"]
            assert set(final) == {"image", "unlocked"} and final["image"].shape == (3, 64, 64, 3)
            assert np.array_equal(final["unlocked"], info["final_info"]["achievements_vector"] > 0)
    assert ended
    memoryless = load_components(load_checkpoint(tiny_ckpt), "cpu")  # conftest's: no achievement memory
    plain = DreamVectorEnv(memoryless.tokenizer, memoryless.world_model, _starts(memory_ckpt, crafter_store),
                           num_envs=2, horizon=3, render_mode=None)
    with pytest.raises(ValueError, match="no 'achievements_vector'"):
        UnlockedObservation(plain, 22).reset(seed=0)
    with pytest.raises(ValueError, match=r"must be \(N, A\) for 2 frames"):
        with_unlocked(np.zeros((2, 64, 64, 3), np.uint8), np.zeros((3, 22)))


def test_ppo_learns_on_the_flags_and_acts_in_real_crafter(memory_ckpt, crafter_store) -> None:
    from deltasim.training.sb3_agent import SB3Agent

    config = dataclasses.replace(memory_ckpt.config, dyna=dataclasses.replace(memory_ckpt.config.dyna,
                                                                            sb3_unlocked_input=True))
    components = load_components(memory_ckpt, "cpu")
    agent = SB3Agent("PPO", config, components.tokenizer, components.world_model, _starts(memory_ckpt, crafter_store),
                     "cpu", seed=0)
    assert type(agent.model.policy).__name__ == "MultiInputActorCriticPolicy"
    before = [p.detach().clone() for p in agent.model.policy.parameters()]
    metrics = agent.train_in_dream(update_counts=False)
    assert metrics["timesteps"] >= config.dyna.sb3_steps_per_epoch
    assert any(not torch.equal(a, b) for a, b in zip(before, agent.model.policy.parameters(), strict=True))

    frames = np.random.default_rng(0).integers(0, 256, (4, 64, 64, 3), dtype=np.uint8)
    probs = []
    for flags in (np.zeros((4, 22)), np.ones((4, 22))):
        obs, _ = agent.model.policy.obs_to_tensor(with_unlocked(frames, flags))
        probs.append(agent.model.policy.get_distribution(obs).distribution.probs)
    assert (probs[0] - probs[1]).abs().max() > 1e-4  # the policy reads the unlocked flags

    policy = agent.policy(2)
    with pytest.raises(ValueError, match="call observe_infos"):
        policy(frames[:2])
    with pytest.raises(ValueError, match="no 'achievements_vector'"):
        policy.observe_infos({})
    result = evaluate_policy(policy, "crafter", num_envs=2, num_episodes=2, seed=5, length=20)
    assert result.summary.n_episodes == 2 and all(length == 20 for length in result.lengths)


def test_the_loop_option_needs_achievement_memory(tiny_ckpt, crafter_store) -> None:
    from deltasim.training.sb3_agent import SB3Agent

    memoryless = load_checkpoint(tiny_ckpt)
    config = dataclasses.replace(memoryless.config, dyna=dataclasses.replace(memoryless.config.dyna,
                                                                           sb3_unlocked_input=True))
    components = load_components(memoryless, "cpu")
    with pytest.raises(ValueError, match="needs a world model with achievement memory"):
        SB3Agent("PPO", config, components.tokenizer, components.world_model, _starts(memoryless, crafter_store),
                 "cpu")


def test_the_sb3_overrides_reach_the_agent(memory_ckpt, crafter_store, tmp_path) -> None:
    from deltasim.training.run_config import TrainAgentConfig, resolve_run
    from deltasim.training.sb3_agent import SB3Agent

    _, config, _, _ = resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "r", agent="sb3:PPO",
                                                   sb3_ent_coef=0.02))
    assert config.dyna.sb3_entropy_coef == 0.02
    _, config, _, _ = resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "h", agent="sb3:PPO",
                                                   sb3_dream_horizon=5))
    assert config.dyna.sb3_dream_horizon == 5
    with pytest.raises(ValueError, match="--sb3-dream-horizon must be >= 1"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "g", agent="sb3:PPO", sb3_dream_horizon=0))
    with pytest.raises(ValueError, match="--sb3-ent-coef must be >= 0"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "q", agent="sb3:PPO", sb3_ent_coef=-1.0))
    _, config, _, _ = resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "n", agent="sb3:PPO",
                                                   sb3_n_steps=16, sb3_batch_size=8))
    assert (config.dyna.sb3_n_steps, config.dyna.sb3_batch_size) == (16, 8)
    for flag in ("sb3_n_steps", "sb3_batch_size"):
        with pytest.raises(ValueError, match=f"--{flag.replace('_', '-')} must be >= 1"):
            resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / flag, agent="sb3:PPO", **{flag: 0}))
    components = load_components(memory_ckpt, "cpu")
    starts = _starts(memory_ckpt, crafter_store)
    for algo, coef in (("PPO", 0.02), ("DQN", 0.02)):
        dyna = dataclasses.replace(memory_ckpt.config.dyna, sb3_entropy_coef=coef)
        cfg = dataclasses.replace(memory_ckpt.config, dyna=dyna)
        if algo == "DQN":
            with pytest.raises(ValueError, match="sb3:DQN takes no ent_coef"):
                SB3Agent(algo, cfg, components.tokenizer, components.world_model, starts, "cpu")
        else:
            agent = SB3Agent(algo, cfg, components.tokenizer, components.world_model, starts, "cpu")
            assert agent.model.ent_coef == coef
    dyna = dataclasses.replace(memory_ckpt.config.dyna, sb3_n_steps=16, sb3_batch_size=8)
    agent = SB3Agent("PPO", dataclasses.replace(memory_ckpt.config, dyna=dyna), components.tokenizer,
                     components.world_model, starts, "cpu")
    assert (agent.model.n_steps, agent.model.batch_size) == (16, 8)


def test_the_dream_counts_what_it_pays(memory_ckpt, crafter_store) -> None:
    """`BatchedImagination.paid_unlocks` sums every step's sampled unlocks; `imagined_unlock_rates` turns them
    into unlocks per 1 000 imagined steps; SB3Agent reports them per training call."""
    from deltasim.training.sb3_agent import SB3Agent, imagined_unlock_rates

    components = load_components(memory_ckpt, "cpu")
    with torch.no_grad():  # make unlocks common, so the count is not trivially zero
        components.world_model.head_unlocks[-1].bias.fill_(-1.0)
    dream = DreamVectorEnv(components.tokenizer, components.world_model, _starts(memory_ckpt, crafter_store),
                           num_envs=3, horizon=100, autoreset_mode=AutoresetMode.DISABLED, render_mode=None)
    dream.reset(seed=0)
    imagination = dream.dream
    assert imagination.imagined_steps == 0 and int(imagination.paid_unlocks.sum()) == 0
    summed = torch.zeros(22, dtype=torch.long)
    for _ in range(6):
        dream.step(np.zeros(3, np.int64))
        summed += imagination.last_unlocks.sum(0)
    assert imagination.imagined_steps == 18
    assert torch.equal(imagination.paid_unlocks, summed) and int(summed.sum()) > 0

    wood = 6  # ACHIEVEMENTS is sorted: collect_coal, collect_diamond, collect_drink, collect_iron, collect_sapling,
    paid = torch.zeros(22, dtype=torch.long)  # collect_stone, collect_wood, ...
    paid[wood] = 2
    assert imagined_unlock_rates(paid, 500) == {"imagined_unlocks_per_1k/collect_wood": 4.0}
    assert imagined_unlock_rates(paid, 0) == {} and imagined_unlock_rates(torch.zeros(0), 10) == {}
    with pytest.raises(ValueError, match="expected 22 unlock counts"):
        imagined_unlock_rates(torch.zeros(5), 10)

    agent = SB3Agent("PPO", memory_ckpt.config, components.tokenizer, components.world_model,
                     _starts(memory_ckpt, crafter_store), "cpu", seed=0)
    metrics = agent.train_in_dream(update_counts=False)
    rates = {k: v for k, v in metrics.items() if k.startswith("imagined_unlocks_per_1k/")}
    assert rates == imagined_unlock_rates(agent.dream.dream.paid_unlocks, agent.dream.dream.imagined_steps)
    assert rates and agent.dream.dream.imagined_steps >= metrics["timesteps"]
    assert 0.0 < metrics["policy_entropy"] <= np.log(agent.dream.single_action_space.n) + 1e-6  # nats
