"""The Atari protocol: config overlay, the sign-of-reward head, and a tiny Breakout Dyna loop end to end."""

import json

import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from deltasim.config import make_config
from deltasim.models.world_model import WorldModel
from deltasim.training.dyna import DynaLoop
from deltasim.training.run_config import TrainAgentConfig
from deltasim.training.run_state import read_progress


def test_atari_overlay_applies_the_protocol():
    crafter, atari = make_config("cpu"), make_config("cpu", env_id="atari:Breakout")
    assert crafter.world_model.reward_head == "two_hot" and crafter.actor_critic.critic == "two_hot"
    assert atari.world_model.reward_head == "sign" and atari.actor_critic.critic == "scalar"
    assert atari.sampler.alpha == 1.0 and atari.actor_critic.horizon == 20 and atari.actor_critic.gamma == 0.995
    assert atari.world_model.transformer.max_blocks == 26 and atari.tokenizer.revival_window == 400
    paper = make_config("paper", env_id="atari:Pong")
    assert paper.world_model.transformer.embed_dim == 256 and paper.world_model.transformer.num_heads == 4
    assert paper.dyna.collect_steps_first_epoch + 490 * paper.dyna.collect_steps_per_epoch == 100_000
    assert paper.dyna.agent_start_epoch == 76 and paper.world_model_optim.seq_len == 26
    assert make_config("paper").world_model.transformer.embed_dim == 512  # Crafter untouched


def test_sign_reward_head():
    config = make_config("tiny", env_id="atari:Breakout").world_model
    wm = WorldModel(config)
    logits = torch.tensor([[5.0, -5.0, -5.0], [-5.0, -5.0, 5.0], [-9.0, 9.0, -9.0]])
    ce = wm.reward_cross_entropy(logits, torch.tensor([-3.0, 2.0, 0.0]))
    assert ce.shape == (3,) and bool((ce < 0.01).all())  # the sign classes the logits favour
    assert torch.allclose(wm.expected_rewards(logits), torch.tensor([-1.0, 1.0, 0.0]), atol=1e-3)
    gen = torch.Generator().manual_seed(0)
    assert torch.equal(wm.imagined_rewards(logits, gen), torch.tensor([-1.0, 1.0, 0.0]))
    assert wm.head_rewards[-1].out_features == 3


@pytest.mark.slow
def test_tiny_breakout_loop_end_to_end(tmp_path):
    run_dir = tmp_path / "breakout"
    options = TrainAgentConfig(run_dir=run_dir, preset="tiny", env="atari:Breakout", env_length=400,
                               device="cpu", progress=False)
    DynaLoop(options).run()
    report = json.loads((run_dir / "eval" / "epoch_0002.json").read_text())
    assert "human_normalized_score" in report and report["n_episodes"] >= 1 and report["game"] == "Breakout"
    assert "crafter_score_percent" not in report and "success_rates_percent" not in report
    progress = read_progress(run_dir)
    assert [set(row) & {"crafter_score", "human_normalized_score"} for row in progress.evals] == [
        {"human_normalized_score"}
    ] * 2
    summary = (run_dir / "summary.md").read_text()
    assert "| human-normalised score |" in summary and "Crafter" not in summary
    # collect stats: game scores (epoch 2 ends games: 400 raw frames = 100 agent steps, 120 steps per env)
    scalars = EventAccumulator(str(run_dir / "tensorboard"))
    scalars.Reload()
    tags = set(scalars.Tags()["scalars"])
    assert not {"collect/crafter_score", "eval/crafter_score", "eval/success/collect_wood"} & tags
    assert {"collect/return_mean", "collect/game_score_mean", "eval/human_normalized_score"} <= tags
    (hns_event,) = [e for e in scalars.Scalars("collect/human_normalized_score") if e.step == 2]
    game_score = progress.epoch_metrics["collect_game_score"]  # the last epoch's
    assert game_score >= 0 and hns_event.value == pytest.approx((game_score - 1.7) / (30.5 - 1.7), rel=1e-5)
    assert progress.epoch_metrics["collect_hns"] == pytest.approx(hns_event.value, rel=1e-5)
    saved = json.loads((run_dir / "config.json").read_text())
    assert saved["model"]["world_model"]["reward_head"] == "sign"
    assert saved["model"]["actor_critic"]["num_actions"] == 4
