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
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        obs, reward, terminated, truncated, _ = env.step(agent(obs))
        assert obs.shape == (64, 64, 3) and np.isfinite(reward)
        if terminated or truncated:
            obs, _ = env.reset()
            agent.reset()
