"""DeltaIris-Atari-v0: the game comes from the checkpoint; a Crafter checkpoint is refused."""

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

import deltasim  # noqa: F401
from deltasim.checkpoint import CheckpointError
from deltasim.data.collector import Collector
from deltasim.data.policies import RandomPolicy
from deltasim.data.store import EpisodeStore
from deltasim.envs import make_real_vector_env
from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model


@pytest.fixture(scope="module")
def breakout_ckpt(tmp_path_factory):
    root = tmp_path_factory.mktemp("breakout")
    store = EpisodeStore.create(root / "store", env_id="atari:Breakout")
    env = make_real_vector_env("atari:Breakout", 2, seed=0, max_raw_frames=400)
    Collector(env, store).collect(RandomPolicy(env.single_action_space.n, seed=0), num_steps=120, progress=False)
    env.close()
    stage = WorldModelStageConfig(data=root / "store", out=root / "wm.safetensors", preset="tiny", device="cpu",
                                  tokenizer_steps=2, world_model_steps=2, eval_batches=1, progress=False)
    return train_world_model(stage)


def test_atari_dream_env_from_checkpoint(breakout_ckpt):
    env = gym.make("DeltaIris-Atari-v0", ckpt=breakout_ckpt)
    assert env.action_space.n == 4  # Breakout's minimal action set
    check_env(env.unwrapped)
    envs = gym.make_vec("DeltaIris-Atari-v0", num_envs=3, ckpt=breakout_ckpt)
    assert envs.env_id == "atari:Breakout"
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 64, 64, 3)


def test_ids_refuse_each_others_checkpoints(breakout_ckpt, tiny_ckpt):
    with pytest.raises(CheckpointError, match="trained for env 'crafter', not 'atari:\\*'"):
        gym.make("DeltaIris-Atari-v0", ckpt=tiny_ckpt)
    with pytest.raises(CheckpointError, match="trained for env 'atari:Breakout', not 'crafter'"):
        gym.make("DeltaIris-Crafter-v0", ckpt=breakout_ckpt)


def test_look_commands_take_the_env_from_the_checkpoint(breakout_ckpt, tmp_path, capsys):
    from deltasim.cli import main

    assert main(["dream", "--ckpt", str(breakout_ckpt), "--num-envs", "2", "--steps", "3", "--no-progress"]) == 0
    assert "dreamed 2 x 3 steps" in capsys.readouterr().out
    out = tmp_path / "breakout.gif"
    assert main(["video", "--ckpt", str(breakout_ckpt), "--out", str(out), "--steps", "3", "--burn-in", "2"]) == 0
    assert out.stat().st_size > 0


def test_play_an_atari_dream_with_the_games_keys(breakout_ckpt, tmp_path, monkeypatch):
    import os

    monkeypatch.setitem(os.environ, "SDL_VIDEODRIVER", "dummy")
    import pygame

    from deltasim.cli import main
    from deltasim.play import PlaySession, action_names_for

    names = action_names_for("atari:Breakout")
    assert names == ["NOOP", "FIRE", "RIGHT", "LEFT"]
    session = PlaySession(gym.make("DeltaIris-Atari-v0", ckpt=breakout_ckpt), scale=1, record_dir=tmp_path,
                          action_names=names)
    session.run(fps=0, keys=[pygame.K_SPACE, pygame.K_a])
    assert session.last_action == names.index("LEFT") and session.actions[pygame.K_SPACE] == names.index("FIRE")
    argv = ["play", "--ckpt", str(breakout_ckpt), "--max-frames", "3", "--fps", "0", "--record-dir", str(tmp_path)]
    assert main(argv) == 0
