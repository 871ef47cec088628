"""The Dyna loop on real Crafter (tiny preset, short episodes): the actor-critic update in the dream env, a
2-epoch run end to end, SIGKILL mid-epoch then `--resume`, and an SB3 PPO agent trained in the dream."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from deltasim.checkpoint import load_checkpoint, read_json_header
from deltasim.config import make_config
from deltasim.data.collector import Collector
from deltasim.data.policies import RandomPolicy
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.dream.registration import load_components, make_dream_vector_env
from deltasim.dream.starts import StoreStarts
from deltasim.envs import make_real_vector_env
from deltasim.eval.crafter_score import ACHIEVEMENTS
from deltasim.models.actor_critic import ActorCritic
from deltasim.training.actor_critic_trainer import ActorCriticTrainer
from deltasim.training.dyna import DynaLoop, TrainAgentConfig
from deltasim.training.run_state import read_progress

REPO = Path(__file__).resolve().parents[1]


def _state_extra(run_dir: Path) -> dict:
    meta = read_json_header(run_dir / "train_state.safetensors")["__metadata__"]
    return json.loads(meta["state"])["extra"]


def _adam_steps(run_dir: Path, name: str) -> float:
    tensors = load_file(str(run_dir / "train_state.safetensors"))
    return float(tensors[f"optim.{name}.0.step"])


def test_collector_flushes_running_episodes_during_a_call(tmp_path):
    store = EpisodeStore.create(tmp_path / "store", env_id="crafter")
    env = make_real_vector_env("crafter", 2, seed=0, length=1000)
    random_policy, seen = RandomPolicy(17, seed=0), []

    def policy(obs):
        seen.append(store.num_frames("train"))  # what a process killed now would leave on disk
        return random_policy(obs)

    try:
        Collector(env, store, flush_every=20).collect(policy, num_steps=60, progress=False)
    finally:
        env.close()
    assert seen[9] == 0 and seen[10] >= 20 and seen[20] >= 40
    assert store.num_frames("train") == 60


def test_actor_critic_update_in_the_dream_env(tiny_ckpt, crafter_store):
    ckpt = load_checkpoint(tiny_ckpt)
    components = load_components(ckpt, "cpu")
    config = make_config("tiny").actor_critic
    sampler = SegmentSampler(EpisodeStore.open(crafter_store), "train", alpha=5.0, seed=0)
    torch.manual_seed(0)
    trainer = ActorCriticTrainer(
        ActorCritic(config),
        components.tokenizer,
        components.world_model,
        StoreStarts(sampler, config.burn_in),
        config,
        "cpu",
        seed=0,
    )
    before = [p.detach().clone() for p in trainer.online.parameters()]
    result = trainer.train_step()
    assert math.isfinite(result.loss) and math.isfinite(result.grad_norm) and result.grad_norm > 0
    assert all(math.isfinite(v) for v in result.metrics.values())
    assert 1 <= result.metrics["imagined_steps_per_rollout"] <= config.horizon
    assert any(not torch.equal(a, b) for a, b in zip(before, trainer.online.parameters(), strict=True))
    online1 = [p.detach().clone() for p in trainer.online.parameters()]
    target1 = [p.detach().clone() for p in trainer.target.parameters()]
    trainer.train_step()
    for t2, t1, o1 in zip(trainer.target.parameters(), target1, online1, strict=True):
        torch.testing.assert_close(t2, config.tau * t1 + (1 - config.tau) * o1)  # Polyak before the Adam step
    assert not any(p.requires_grad for p in trainer.target.parameters())
    # one batch of contexts per update: rows that end mid-rollout restart from it, not from new store samples
    assert sum(sampler.counts("actor_critic").values()) == 2 * config.batch_size
    assert trainer.steps == 2


def test_tiny_loop_end_to_end(tmp_path):
    run_dir = tmp_path / "run"
    options = TrainAgentConfig(run_dir=run_dir, preset="tiny", device="cpu", progress=False,
                               agent_late_fraction=0.5, agent_late_from=4,  # half the starts late in episodes
                               keep_every=5)  # of 2 epochs: only the last one is kept
    loop = DynaLoop(options)
    loop.run()
    assert sorted(p.name for p in run_dir.glob("epoch_*.safetensors")) == ["epoch_0002.safetensors"]
    assert (run_dir / "epoch_0002.safetensors").read_bytes() == (run_dir / "latest.safetensors").read_bytes()
    assert (loop.starts.late_fraction, loop.starts.late_from) == (0.5, 4)
    for name in (
        "config.json",
        "summary.md",
        "latest.safetensors",
        "train_state.safetensors",
        "progress.json",
    ):
        assert (run_dir / name).is_file(), name
    assert (run_dir / "store" / "deltasim-store.json").is_file()
    progress = read_progress(run_dir)
    assert progress.epochs_completed == 2 and progress.done == [] and len(progress.evals) == 2
    config = make_config("tiny")
    store = EpisodeStore.open(run_dir / "store")
    dyna = config.dyna
    assert store.num_frames("train") == dyna.collect_steps_first_epoch + dyna.collect_steps_per_epoch
    # the resolved config round-trips
    saved = json.loads((run_dir / "config.json").read_text())
    assert saved["model"]["preset"] == "tiny" and saved["run"]["agent"] == "native"

    for epoch in (1, 2):
        report = json.loads((run_dir / "eval" / f"epoch_{epoch:04d}.json").read_text())
        assert report["epoch"] == epoch and report["n_episodes"] == dyna.eval_episodes
        assert 0.0 <= report["crafter_score_percent"] <= 100.0
        assert set(report["success_rates_percent"]) == set(ACHIEVEMENTS)
        assert all(length <= dyna.env_length for length in report["lengths"])
    summary = (run_dir / "summary.md").read_text()
    assert "| Crafter score % |" in summary and "Best Crafter score" in summary
    assert "human-normalised" not in summary
    assert all(0.0 <= row["crafter_score"] <= 100.0 for row in progress.evals)
    assert "collect_return" in progress.epoch_metrics and "collect_game_score" not in progress.epoch_metrics

    ckpt = load_checkpoint(run_dir / "latest.safetensors")
    assert {"tokenizer", "world_model", "actor_critic", "start_bank"} <= ckpt.components()
    assert (
        ckpt.provenance["epochs"] == 2
        and ckpt.provenance["agent_steps"] == 2 * config.actor_critic.steps_per_epoch
    )
    net = ActorCritic(ckpt.config.actor_critic)
    ckpt.load_into("actor_critic", net)
    env = make_dream_vector_env(ckpt, num_envs=2)  # the checkpoint alone is enough to dream
    obs, _ = env.reset(seed=0)
    obs, rewards, *_ = env.step(np.zeros(2, dtype=np.int64))
    assert obs.shape == (2, 64, 64, 3) and rewards.shape == (2,)
    from deltasim.training.agents import native_agent_from_checkpoint

    agent = native_agent_from_checkpoint(ckpt)  # what `python -m deltasim play --agent` drives
    assert all(0 <= agent(frame) < 17 for frame in obs)
    agent.reset()

    extra = _state_extra(run_dir)
    tok = config.tokenizer_optim
    assert extra["steps"]["tokenizer"] == tok.steps_first_epoch + tok.steps_per_epoch
    # epoch 1 does not update sampling counts; epoch 2 does
    assert (
        sum(int(n) for n in extra["sampler"]["counts"]["tokenizer"].values())
        == tok.batch_size * tok.steps_per_epoch
    )

    events = EventAccumulator(str(run_dir / "tensorboard"))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    for tag in (
        "eval/crafter_score",
        "eval/return",
        "return/imagined",
        "return/real_eval",
        "train/tokenizer/loss",
        "train/world_model/grad_norm",
        "train/agent/loss_policy",
        "eval/success/collect_wood",
        "time/agent_s",
        "collect/crafter_score",
        "collect/return_mean",
        "return/real_collect",
    ):
        assert tag in tags, tag
    assert not {"collect/game_score_mean", "collect/human_normalized_score", "eval/human_normalized_score"} & tags


def _progress_or_none(run_dir: Path):
    try:
        return read_progress(run_dir)
    except (json.JSONDecodeError, OSError):
        return None


def test_sigkill_mid_epoch_then_resume(tmp_path):
    run_dir = tmp_path / "run"
    cmd = [sys.executable, str(REPO / "train_agent.py"), "--device", "cpu", "--threads", "1", "--no-progress"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        cmd + ["--preset", "tiny", "--run-dir", str(run_dir), "--epochs", "2", "--keep-every", "1"],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    deadline = time.monotonic() + 150
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            progress = _progress_or_none(run_dir)
            if progress is not None and progress.epoch == 2 and "collect" in progress.done:
                break
            time.sleep(0.05)
        assert proc.poll() is None, f"run ended before the kill: {proc.stdout.read().decode()[-2000:]}"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    at_kill = read_progress(run_dir)
    assert at_kill.epochs_completed == 1 and at_kill.epoch == 2  # killed inside epoch 2
    frames_at_kill = EpisodeStore.open(run_dir / "store").num_frames("train")

    done = subprocess.run(
        cmd + ["--resume", str(run_dir)], cwd=REPO, env=env, capture_output=True, text=True, timeout=150
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "resuming" in done.stdout
    progress = read_progress(run_dir)
    assert (
        progress.epochs_completed == 2
        and progress.restarts == 1
        and [e["epoch"] for e in progress.evals] == [1, 2]
    )
    config = make_config("tiny")
    dyna, tok, ac = config.dyna, config.tokenizer_optim, config.actor_critic
    frames = EpisodeStore.open(run_dir / "store").num_frames("train")
    assert frames >= frames_at_kill  # nothing collected was lost
    assert frames == dyna.collect_steps_first_epoch + dyna.collect_steps_per_epoch  # nor collected twice
    extra = _state_extra(run_dir)
    tok_steps = tok.steps_first_epoch + tok.steps_per_epoch
    assert extra["steps"]["tokenizer"] == tok_steps and _adam_steps(run_dir, "tokenizer") == tok_steps
    assert extra["agent"]["steps"] == 2 * ac.steps_per_epoch == _adam_steps(run_dir, "actor_critic")
    counts = extra["sampler"]["counts"]
    assert sum(int(n) for n in counts["tokenizer"].values()) == tok.batch_size * tok.steps_per_epoch
    assert sum(int(n) for n in counts["actor_critic"].values()) == ac.batch_size * ac.steps_per_epoch
    assert load_checkpoint(run_dir / "latest.safetensors").provenance["epochs"] == 2
    kept = [load_checkpoint(run_dir / f"epoch_{e:04d}.safetensors").provenance["epochs"] for e in (1, 2)]
    assert kept == [1, 2] and not list(run_dir.glob("*.tmp"))  # each epoch's own file, across the kill


@pytest.mark.parametrize("unlocked", [False, True], ids=["frames", "unlocked"])
def test_sb3_ppo_agent_loop(tmp_path, unlocked):
    pytest.importorskip("stable_baselines3")
    run_dir = tmp_path / "run"
    epochs = 2 if unlocked else 1  # epoch 2 collects with the SB3 policy, which reads the collector's infos
    options = TrainAgentConfig(
        run_dir=run_dir, preset="tiny", agent="sb3:PPO", device="cpu", epochs=epochs, progress=False,
        achievement_memory=unlocked, agent_unlocked_input=unlocked,
    )
    loop = DynaLoop(options)
    loop.run()
    dyna = make_config("tiny").dyna
    assert loop.store.num_frames("train") == dyna.collect_steps_first_epoch + (epochs - 1) * dyna.collect_steps_per_epoch
    policy_class = type(loop.agent.model.policy).__name__
    assert policy_class == ("MultiInputActorCriticPolicy" if unlocked else "ActorCriticCnnPolicy")
    timesteps = loop.agent.model.num_timesteps
    assert timesteps >= dyna.sb3_steps_per_epoch
    report = json.loads((run_dir / "eval" / "epoch_0001.json").read_text())
    assert report["agent"] == "sb3:PPO" and report["n_episodes"] == dyna.eval_episodes
    ckpt = load_checkpoint(run_dir / "latest.safetensors")
    assert "sb3_policy" in ckpt.components() and "actor_critic" not in ckpt.components()
    # resuming rebuilds the SB3 model from state dicts (no pickle) with its counters and optimizer
    resumed = DynaLoop(TrainAgentConfig(resume=run_dir, device="cpu", progress=False))
    assert resumed.agent.model.num_timesteps == timesteps
    for a, b in zip(
        loop.agent.model.policy.parameters(), resumed.agent.model.policy.parameters(), strict=True
    ):
        assert torch.equal(a, b)
    assert resumed.agent.model.policy.optimizer.state_dict()["state"]  # Adam moments restored
    assert type(resumed.agent.model.policy).__name__ == policy_class  # the observation layout is in the config
    resumed.writer.close()
    if unlocked:
        return
    with pytest.raises(ValueError, match="unknown SB3 algorithm"):
        DynaLoop(
            TrainAgentConfig(run_dir=tmp_path / "bad", preset="tiny", agent="sb3:NoSuchAlgo", device="cpu")
        )
    assert not (tmp_path / "bad").exists()  # a bad agent is refused before anything is written


def test_play_agent_needs_an_actor_critic(tiny_ckpt):
    from deltasim.checkpoint import CheckpointError, load_checkpoint
    from deltasim.training.agents import native_agent_from_checkpoint

    with pytest.raises(CheckpointError, match="no 'actor_critic' tensors"):
        native_agent_from_checkpoint(load_checkpoint(tiny_ckpt))


def test_collection_policy_adds_random_bursts_when_configured():
    from deltasim.config.training import DynaConfig
    from deltasim.data.policies import EpsilonGreedy, RandomBursts
    from deltasim.training.exploration import exploring_policy

    obs = np.zeros((3, 64, 64, 3), np.uint8)
    agent = lambda o: np.full(len(o), 5, np.int64)  # noqa: E731
    plain = exploring_policy(agent, DynaConfig(epsilon=0.0), 3, 17, seeds=(0, 1))
    assert isinstance(plain, EpsilonGreedy) and (plain(obs) == 5).all()
    bursts = exploring_policy(agent, DynaConfig(epsilon=0.0, burst_length=4, burst_rate=1.0), 3, 17, seeds=(0, 1))
    assert isinstance(bursts, RandomBursts) and bursts.length == 4
    actions = np.stack([bursts(obs) for _ in range(40)])  # (40, 3): every step inside a burst at rate 1
    assert bursts.last_explore.all() and len(np.unique(actions)) > 10
