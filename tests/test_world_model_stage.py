"""train_world_model end to end on a real Crafter store with the tiny preset: checkpoint, eval, resume."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from deltasim.checkpoint import CheckpointError, load_checkpoint
from deltasim.models.build import build_components
from deltasim.training.world_model_stage import WorldModelStage, WorldModelStageConfig, train_world_model

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def store_dir(crafter_store) -> Path:
    return crafter_store


def _stage(store_dir: Path, out: Path, **kw) -> WorldModelStageConfig:
    base = dict(
        data=store_dir,
        out=out,
        preset="tiny",
        device="cpu",
        tokenizer_steps=6,
        world_model_steps=6,
        eval_every=4,
        eval_batches=1,
        progress=False,
    )
    base.update(kw)
    return WorldModelStageConfig(**base)


def test_stage_writes_loadable_checkpoint_and_metrics(store_dir, tmp_path):
    out = tmp_path / "wm.safetensors"
    train_world_model(_stage(store_dir, out))
    ckpt = load_checkpoint(out)
    assert ckpt.env_id == "crafter"
    assert ckpt.config.preset == "tiny"
    assert ckpt.provenance["tokenizer_steps"] == 6 and ckpt.provenance["world_model_steps"] == 6
    assert ckpt.provenance["train_frames"] > 0
    components = build_components(ckpt.config)
    ckpt.load_into("tokenizer", components.tokenizer)
    ckpt.load_into("world_model", components.world_model)
    run_dir = out.with_name(out.name + ".run")
    history = json.loads((run_dir / "eval.json").read_text())
    last = history[-1]
    for key in (
        "tokenizer/l2",
        "tokenizer/max_pixel_error",
        "tokenizer/codebook_usage",
        "tokenizer/codebook_entropy_bits",
        "tokenizer/l2_shuffled_tokens",
        "tokenizer/l2_copy_previous",
        "tokenizer/l2_mean_frame",
        "rollout/mse_h1/dream",
        "rollout/mse_h15/copy_last_frame",
        "rollout/mse_h15/mean_frame",
        "rollout/reward/recall",
        "rollout/termination/real",
    ):
        assert key in last and not last[key] < 0, key  # NaN allowed where a tiny store has no events
    assert last["rollout/mse_h1/copy_last_frame"] < last["rollout/mse_h15/copy_last_frame"]
    assert "rollout/mse_h1/dream" not in history[0]  # the dream is measured once the world model trains
    assert any(k.startswith("world_model/") for k in last)
    from PIL import Image

    grid = Image.open(run_dir / "reconstructions.png")
    assert grid.height == 3 * 2 * 64 and (grid.width - 44) % (2 * 64) == 0  # labelled rows real / recon / error
    assert list((run_dir / "tensorboard").iterdir())


def test_resume_continues_where_it_stopped(store_dir, tmp_path):
    out = tmp_path / "wm.safetensors"
    first = WorldModelStage(_stage(store_dir, out, tokenizer_steps=4, world_model_steps=0))
    first.run()
    resumed = WorldModelStage(_stage(store_dir, out, tokenizer_steps=4, world_model_steps=4, resume=True))
    assert resumed.tok_trainer.steps == 4 and resumed.wm_trainer.steps == 0
    for a, b in zip(
        first.components.tokenizer.parameters(), resumed.components.tokenizer.parameters(), strict=True
    ):
        assert torch.equal(a, b)
    assert resumed.sampler.counts("tokenizer") == first.sampler.counts("tokenizer")
    resumed.run()
    assert load_checkpoint(out).provenance["world_model_steps"] == 4


def test_ablations_build_matching_models(store_dir, tmp_path):
    out = tmp_path / "iris.safetensors"
    train_world_model(
        _stage(
            store_dir,
            out,
            tokenizer_kind="iris",
            iris_tokens=16,
            use_i_tokens=False,
            tokenizer_steps=2,
            world_model_steps=2,
        )
    )
    config = load_checkpoint(out).config
    assert config.tokenizer.kind == "iris" and config.tokenizer.tokens_per_frame == 16
    assert config.world_model.tokens_per_frame == 16 and not config.world_model.use_i_tokens


def test_loading_into_a_mismatched_config_fails(store_dir, tmp_path):
    out = tmp_path / "wm.safetensors"
    train_world_model(_stage(store_dir, out, tokenizer_steps=1, world_model_steps=1))
    ckpt = load_checkpoint(out)
    from deltasim.config import make_config

    other = build_components(make_config("cpu"))
    with pytest.raises(CheckpointError, match="shapes do not match"):
        ckpt.load_into("tokenizer", other.tokenizer)


def test_cli_entry_point_and_bad_store(store_dir, tmp_path):
    out = tmp_path / "cli.safetensors"
    cmd = [
        sys.executable,
        str(REPO / "train_world_model.py"),
        "--data",
        str(store_dir),
        "--preset",
        "tiny",
        "--out",
        str(out),
        "--device",
        "cpu",
        "--tokenizer-steps",
        "1",
        "--world-model-steps",
        "1",
        "--no-progress",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert out.exists()
    bad = subprocess.run(cmd[:3] + [str(tmp_path)] + cmd[4:], capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0
    assert str(tmp_path) in bad.stderr


def test_warm_start_loads_the_checkpoint_tokenizer_and_keeps_it(store_dir, tiny_ckpt, tmp_path):
    source = load_checkpoint(tiny_ckpt).state_dict("tokenizer")
    fresh = WorldModelStage(_stage(store_dir, tmp_path / "fresh.safetensors", tokenizer_steps=0))
    fresh_state = fresh.components.tokenizer.state_dict()
    assert any(not torch.equal(fresh_state[k], v) for k, v in source.items())  # a trained tokenizer differs

    out = tmp_path / "warm.safetensors"
    stage = WorldModelStage(
        _stage(
            store_dir, out, tokenizer_steps=0, world_model_steps=2, use_i_tokens=False, init_from=tiny_ckpt
        )
    )
    loaded = stage.components.tokenizer.state_dict()
    assert all(torch.equal(loaded[k], v) for k, v in source.items())
    stage.run()  # world-model updates must leave the frozen tokenizer (and its codebook) untouched
    written = load_checkpoint(out)
    assert all(torch.equal(written.state_dict("tokenizer")[k], v) for k, v in source.items())
    assert written.provenance["init_from"] == str(tiny_ckpt) and written.provenance["tokenizer_steps"] == 0
    assert not written.config.world_model.use_i_tokens


def test_warm_start_rejects_unknown_components_and_other_tokenizer_kinds(store_dir, tiny_ckpt, tmp_path):
    with pytest.raises(ValueError, match="init_components"):
        WorldModelStage(
            _stage(store_dir, tmp_path / "a.safetensors", init_from=tiny_ckpt, init_components=("agent",))
        )
    with pytest.raises(CheckpointError, match="'delta' tokenizer"):
        WorldModelStage(
            _stage(store_dir, tmp_path / "b.safetensors", init_from=tiny_ckpt, tokenizer_kind="iris")
        )


def test_select_best_writes_the_lowest_heldout_loss_and_resume_keeps_it(store_dir, tmp_path):
    out = tmp_path / "wm.safetensors"
    stage = _stage(store_dir, out, tokenizer_steps=2, world_model_steps=8, eval_every=2, select="best")
    train_world_model(stage)
    run_dir = out.with_name(out.name + ".run")
    history = json.loads((run_dir / "eval.json").read_text())
    scored = [(e["world_model/total"], e["step"]) for e in history if "world_model/total" in e]
    assert len(scored) >= 3  # every evaluation of the world-model phase is a candidate
    best_value, best_step = min(scored)
    chosen = load_checkpoint(out)
    assert chosen.provenance["eval"]["step"] == best_step
    assert chosen.provenance["world_model_steps"] == best_step - 2
    assert (run_dir / "best.safetensors").read_bytes() == out.read_bytes()
    resumed = WorldModelStage(_stage(store_dir, out, tokenizer_steps=2, world_model_steps=8, eval_every=2,
                                     select="best", resume=True))
    assert resumed.best == {"step": best_step, "value": best_value}
    last = _stage(store_dir, tmp_path / "last.safetensors", tokenizer_steps=2, world_model_steps=8, eval_every=2)
    train_world_model(last)
    assert load_checkpoint(last.out).provenance["world_model_steps"] == 8


def test_stage_trains_on_decoded_frames_when_the_preset_asks(store_dir, tmp_path, monkeypatch):
    from deltasim.training import world_model_stage

    original = world_model_stage.resolve_model_config

    def with_decoded(stage, env_id, device):
        config = original(stage, env_id, device)
        config.world_model.decoded_frames_fraction = 0.5
        return config

    monkeypatch.setattr(world_model_stage, "resolve_model_config", with_decoded)
    stage = WorldModelStage(_stage(store_dir, tmp_path / "wm.safetensors", tokenizer_steps=1, world_model_steps=2))
    stage.run()
    cache = stage.wm_trainer.decoded_frames
    assert cache is not None and len(cache) > 0 and cache.tokens is stage.wm_trainer.token_cache
    assert load_checkpoint(stage.stage.out).config.world_model.decoded_frames_fraction == 0.5
