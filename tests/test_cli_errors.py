"""Every CLI answers a user's mistake with one line naming the culprit and a non-zero exit, not a traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from deltasim.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["dream", "--steps", "-1"], "--steps"),
        (["dream", "--num-envs", "0"], "--num-envs"),
        (["dream", "--threads", "0"], "--threads"),
        (["video", "--out", "clip.avi"], ".mp4 or .gif"),
        (["video", "--out", "clip.mp4", "--steps", "0"], "--steps"),
    ],
)
def test_bad_cli_values_are_one_line_errors(argv, needle, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and err.count("\n") == 1


def test_missing_checkpoint_names_the_file(tmp_path, capsys) -> None:
    missing = tmp_path / "nope.safetensors"
    assert main(["dream", "--ckpt", str(missing), "--steps", "1"]) == 2
    assert str(missing) in capsys.readouterr().err


def _script(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_train_world_model_refuses_negative_steps_and_a_missing_store(tmp_path) -> None:
    bad = _script("train_world_model.py", "--data", str(tmp_path), "--tokenizer-steps", "-1")
    assert bad.returncode != 0 and "--tokenizer-steps must be >= 0" in bad.stderr and "Traceback" not in bad.stderr
    missing = _script("train_world_model.py", "--data", str(tmp_path / "none"), "--preset", "tiny")
    assert missing.returncode != 0 and "Traceback" not in missing.stderr and str(tmp_path / "none") in missing.stderr


def test_train_agent_refuses_zero_epochs_and_continuous_only_sb3(tmp_path) -> None:
    zero = _script("train_agent.py", "--preset", "tiny", "--epochs", "0", "--run-dir", str(tmp_path / "a"))
    assert zero.returncode != 0 and "--epochs must be at least 1" in zero.stderr and "Traceback" not in zero.stderr
    sac = _script("train_agent.py", "--preset", "tiny", "--agent", "sb3:SAC", "--run-dir", str(tmp_path / "b"))
    assert sac.returncode != 0 and "Discrete(17)" in sac.stderr and "Traceback" not in sac.stderr
    assert not (tmp_path / "b").exists()  # refused before anything ran


def test_collect_refuses_bad_out_paths_in_one_line(tmp_path, capsys) -> None:
    regular = tmp_path / "file.txt"
    regular.write_text("not a store")
    folder = tmp_path / "folder"
    folder.mkdir()
    (folder / "notes.txt").write_text("x")
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "deltasim-store.json").write_text("{not json")
    for out, needle in ((regular, "not an empty folder"), (folder, "not an empty folder"),
                        (broken, "unreadable or not JSON")):
        assert main(["collect", "--out", str(out), "--steps", "4", "--num-envs", "1", "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert needle in err and str(out) in err and "Traceback" not in err


def test_collect_refuses_a_store_of_another_env(crafter_store, tmp_path, capsys) -> None:
    import shutil

    copy = tmp_path / "store"
    shutil.copytree(crafter_store, copy)
    argv = ["collect", "--out", str(copy), "--env", "atari:Pong", "--steps", "4", "--num-envs", "1", "--no-progress"]
    assert main(argv) == 2
    assert "store for env 'crafter', not 'atari:Pong'" in capsys.readouterr().err


@pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="this machine has CUDA")
def test_cuda_device_without_cuda_is_a_clear_error(tmp_path) -> None:
    out = _script("train_world_model.py", "--data", str(tmp_path), "--device", "cuda")
    assert out.returncode != 0 and "no CUDA GPU" in out.stderr and "Traceback" not in out.stderr


def test_resume_with_a_malformed_config_or_truncated_state(tmp_path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text('{"run": {"agent": "nat')
    out = _script("train_agent.py", "--resume", str(run))
    assert out.returncode != 0 and str(run / "config.json") in out.stderr and "malformed" in out.stderr
    assert "Traceback" not in out.stderr


def test_truncated_training_state_names_the_file(tiny_ckpt, tmp_path) -> None:
    from deltasim.checkpoint import CheckpointError
    from deltasim.training.state import load_training_state

    state = Path(str(tiny_ckpt) + ".run") / "train_state.safetensors"
    cut = tmp_path / "train_state.safetensors"
    cut.write_bytes(state.read_bytes()[: state.stat().st_size // 2])
    with pytest.raises(CheckpointError, match=f"{cut}: training state is truncated or corrupt"):
        load_training_state(cut, {})


def test_collect_with_an_agent_and_epsilon(tmp_path, tiny_ckpt, capsys) -> None:
    from deltasim.data.store import EpisodeStore

    base = ["collect", "--steps", "16", "--num-envs", "2", "--seed", "3", "--no-progress"]
    assert main([*base, "--out", str(tmp_path / "random")]) == 0
    assert main([*base, "--out", str(tmp_path / "agent"), "--epsilon", "0",
                 "--agent-ckpt", str(ROOT / "checkpoints" / "crafter-cpu.safetensors")]) == 0
    actions = [np.concatenate([store.load(i).actions for i in store.ids("train")])
               for store in (EpisodeStore.open(tmp_path / "random"), EpisodeStore.open(tmp_path / "agent"))]
    assert len(actions[0]) == len(actions[1]) == 16 and not np.array_equal(actions[0], actions[1])
    with pytest.raises(SystemExit, match="--agent-ckpt"):
        main([*base, "--out", str(tmp_path / "x"), "--epsilon", "0.5"])
    assert main([*base, "--out", str(tmp_path / "y"), "--epsilon", "0.5", "--agent-ckpt", str(tiny_ckpt)]) == 2
    for bad in (["--craft-prob", "2"], ["--env", "atari:Pong", "--craft-prob", "0.5"]):
        with pytest.raises(SystemExit, match="--craft-prob"):
            main([*base, "--out", str(tmp_path / "z"), *bad])
    assert main([*base, "--out", str(tmp_path / "crafts"), "--craft-prob", "1"]) == 0  # random play: a valid run
    assert "actor_critic" in capsys.readouterr().err  # the tiny checkpoint has no agent


def test_train_agent_budget_options_reach_the_config(tmp_path) -> None:
    from deltasim.training.run_config import TrainAgentConfig, resolve_run

    options = TrainAgentConfig(preset="tiny", run_dir=tmp_path / "r", collect_steps_first_epoch=64, collect_steps=8,
                               tokenizer_steps_first_epoch=5, tokenizer_steps=1, world_model_steps_first_epoch=6,
                               world_model_steps=2, agent_updates=3, agent_batch=5, entropy_weight=0.01,
                               agent_starts_newest=7, agent_horizon=30, collect_epsilon=0.1, event_fraction=0.25,
                               collect_burst_length=30, collect_burst_rate=0.03, agent_late_fraction=0.5,
                               agent_late_from=140, collect_fight_prob=0.5, collect_craft_prob=0.75)
    _, config, _, _ = resolve_run(options)
    assert (config.actor_critic.late_start_fraction, config.actor_critic.late_start_step) == (0.5, 140)
    assert config.dyna.fight_prob == 0.5 and config.dyna.craft_prob == 0.75
    assert config.actor_critic.horizon == 30 and config.dyna.epsilon == 0.1
    assert (config.dyna.burst_length, config.dyna.burst_rate) == (30, 0.03)
    assert config.sampler.event_fraction == 0.25
    assert (config.dyna.collect_steps_first_epoch, config.dyna.collect_steps_per_epoch) == (64, 8)
    assert (config.tokenizer_optim.steps_first_epoch, config.tokenizer_optim.steps_per_epoch) == (5, 1)
    assert (config.world_model_optim.steps_first_epoch, config.world_model_optim.steps_per_epoch) == (6, 2)
    assert (config.actor_critic.steps_per_epoch, config.actor_critic.batch_size) == (3, 5)
    assert config.actor_critic.entropy_weight == 0.01 and config.actor_critic.starts_newest_episodes == 7
    with pytest.raises(ValueError, match="--agent-batch must be >= 1"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "t", agent_batch=0))
    with pytest.raises(ValueError, match="--agent-updates must be >= 0"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "s", agent_updates=-1))
    with pytest.raises(ValueError, match="--agent-horizon must be >= 1"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "u", agent_horizon=0))
    with pytest.raises(ValueError, match="--collect-craft-prob is a fraction"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "y", collect_craft_prob=1.5))
    with pytest.raises(ValueError, match="--collect-fight-prob is a fraction"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "x", collect_fight_prob=1.5))
    with pytest.raises(ValueError, match="--agent-late-fraction is a fraction"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "w", agent_late_fraction=2.0))
    with pytest.raises(ValueError, match="--collect-epsilon is a fraction"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "v", collect_epsilon=1.5))
    with pytest.raises(ValueError, match="--collect-burst-rate is a fraction"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "v3", collect_burst_length=5,
                                     collect_burst_rate=1.5))
    with pytest.raises(ValueError, match="go together"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "v4", collect_burst_length=5))
    with pytest.raises(ValueError, match="--event-fraction is a fraction"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "v2", event_fraction=2.0))
    with pytest.raises(ValueError, match="--agent-unlocked-input needs a world model with achievement memory"):
        resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "w", agent_unlocked_input=True))
    _, config, _, _ = resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "x", agent_unlocked_input=True,
                                                   achievement_memory=True))
    assert config.actor_critic.unlocked_input == config.world_model.num_achievements == 22
    assert not config.dyna.sb3_unlocked_input
    _, config, _, _ = resolve_run(TrainAgentConfig(preset="tiny", run_dir=tmp_path / "x2", agent="sb3:PPO",
                                                   agent_unlocked_input=True, achievement_memory=True))
    assert config.dyna.sb3_unlocked_input and config.actor_critic.unlocked_input == 0
