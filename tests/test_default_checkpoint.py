"""The shipped default checkpoint: it exists, is small, loads, dreams, and has an agent."""

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import deltasim  # noqa: F401
from deltasim.checkpoint import load_checkpoint
from deltasim.dream.registration import DEFAULT_CHECKPOINTS
from deltasim.training.agents import native_agent_from_checkpoint

DEFAULT = DEFAULT_CHECKPOINTS["crafter"]


def test_default_checkpoint_is_shipped_and_small():
    assert DEFAULT.is_file(), f"missing shipped checkpoint {DEFAULT}"
    assert DEFAULT.stat().st_size < 30 * 2**20
    ckpt = load_checkpoint(DEFAULT)
    assert ckpt.env_id == "crafter" and ckpt.config.preset == "cpu"
    assert {"tokenizer", "world_model", "actor_critic", "start_bank"} <= ckpt.components()


def test_gym_make_without_ckpt_uses_the_default():
    env = gym.make("DeltaIris-Crafter-v0")
    check_env(env.unwrapped)
    agent = native_agent_from_checkpoint(load_checkpoint(DEFAULT))
    obs, info = env.reset(seed=0)
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(agent(obs, info))
        assert obs.shape == (64, 64, 3) and np.isfinite(reward)
        if terminated or truncated:
            obs, info = env.reset()
            agent.reset()


def test_default_tokenizer_beats_copying_on_fresh_real_worlds(tmp_path):
    """Fresh Crafter worlds (seeds never used for training): the shipped tokenizer reconstructs the next frame
    better than copying the previous one, and its tokens carry information (shuffled tokens do worse)."""
    import torch

    from deltasim.data.collector import Collector
    from deltasim.data.policies import RandomPolicy
    from deltasim.data.sampler import SegmentSampler
    from deltasim.data.store import EpisodeStore
    from deltasim.dream.registration import load_components
    from deltasim.envs import make_real_vector_env
    from deltasim.training.evaluation import heldout_batches, tokenizer_metrics

    store = EpisodeStore.create(tmp_path / "fresh", env_id="crafter")
    env = make_real_vector_env("crafter", 2, seed=987_654)
    Collector(env, store, split="test").collect(RandomPolicy(17, seed=5), num_steps=400, progress=False)
    env.close()
    tokenizer = load_components(load_checkpoint(DEFAULT), "cpu").tokenizer
    batches = heldout_batches(SegmentSampler(store, "test", alpha=0.0, seed=0), 4, 8, 8, torch.device("cpu"))
    m = tokenizer_metrics(tokenizer, batches)
    assert m["l2"] < m["l2_copy_previous"], m
    assert m["l2_shuffled_tokens"] > 1.1 * m["l2"], m
