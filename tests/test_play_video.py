"""Headless play loop (SDL dummy driver) and dream videos written, decoded, counted."""

import os

os.environ["SDL_VIDEODRIVER"] = "dummy"

import gymnasium as gym  # noqa: E402
import imageio.v3 as iio  # noqa: E402
import numpy as np  # noqa: E402
import pygame  # noqa: E402
import pytest  # noqa: E402

import deltasim  # noqa: E402,F401
from deltasim.envs import make_real_env  # noqa: E402
from deltasim.labels import BAND  # noqa: E402
from deltasim.play import PlaySession  # noqa: E402
from deltasim.video import make_video, write_video  # noqa: E402


@pytest.mark.parametrize("kind,suffix,width,height", [("compare", "mp4", 2 * 64 + 2, 64),
                                                      ("grid", "gif", 2 * 64, 2 * 64),
                                                      ("disentangle", "mp4", 2 * 64 + 2, 64)])
def test_videos_decode_with_expected_frames(tiny_ckpt, tmp_path, kind, suffix, width, height):
    out = tmp_path / f"{kind}.{suffix}"
    path, frames = make_video(tiny_ckpt, out, kind=kind, steps=6, burn_in=2, n=4, scale=2)
    assert frames == 7  # the first dreamed frame (the real context's last) + 6 dreamed steps
    video = iio.imread(path)
    assert video.shape[0] == frames
    assert video.shape[1:3] == (2 * height + BAND, 2 * width)  # a label band above the panels
    band = video[0, :BAND].astype(int)
    assert band.max() > 200 and (band < 30).mean() > 0.5  # white text on black


def test_write_video_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match="uint8"):
        write_video(np.zeros((2, 8, 8, 3), np.float32), tmp_path / "x.mp4")
    with pytest.raises(ValueError, match=".mp4 or .gif"):
        write_video(np.zeros((2, 8, 8, 3), np.uint8), tmp_path / "x.avi")


def test_play_in_the_dream_headless(tiny_ckpt, tmp_path):
    env = gym.make("DeltaIris-Crafter-v0", ckpt=tiny_ckpt)
    session = PlaySession(env, scale=2, record_dir=tmp_path, seed=0)
    keys = [pygame.K_d, pygame.K_COMMA, pygame.K_SPACE, None, pygame.K_w, pygame.K_COMMA,
            pygame.K_PERIOD, None, None, pygame.K_PERIOD, pygame.K_a]
    shown = session.run(fps=0, keys=keys + [pygame.K_ESCAPE])
    assert shown == len(keys)
    # 11 frames, 3 of them paused (the pause key's own frame and the two after it)
    assert session.total_steps == len(keys) - 3
    assert session.last_action == deltasim.envs.crafter.ACTION_NAMES.index("move_left")
    assert len(session.saved) == 1
    recorded = iio.imread(session.saved[0])
    assert recorded.shape[0] == 5  # frame at start + the 4 steps while recording
    assert recorded.shape[1:3] == (256, 256)


def test_pause_and_reset_keys(tmp_path):
    env = make_real_env("crafter")  # the real env: no imagined terminations to reset the counters
    session = PlaySession(env, scale=1, record_dir=tmp_path, seed=1)
    session.run(fps=0, keys=[None, None, pygame.K_PERIOD, None, None], max_frames=5)
    assert session.paused and session.steps == 2
    session = PlaySession(env, scale=1, record_dir=tmp_path, seed=1)
    session.run(fps=0, keys=[None, None, pygame.K_RETURN], max_frames=3)
    assert session.steps == 1  # reset on the third frame, then one step


def test_play_real_env_and_agent_hook(tmp_path):
    session = PlaySession(make_real_env("crafter"), agent=lambda obs: 5, scale=1, record_dir=tmp_path, seed=0)
    session.run(fps=0, max_frames=4)
    assert session.steps == 4 and session.last_action == 5


def test_dream_command(tiny_ckpt, capsys):
    from deltasim.checkpoint import CheckpointError
    from deltasim.cli import Dream, main

    assert main(["dream", "--ckpt", str(tiny_ckpt), "--num-envs", "3", "--steps", "5"]) == 0
    out = capsys.readouterr().out
    assert "dreamed 3 x 5 steps with random actions" in out and "imagined frames/s" in out
    assert main(["dream", "--ckpt", str(tiny_ckpt), "--steps", "1", "--agent"]) == 2  # one line, no traceback
    assert "actor_critic" in capsys.readouterr().err
    with pytest.raises(CheckpointError, match="actor_critic"):  # the library itself raises
        Dream(ckpt=tiny_ckpt, steps=1, agent=True).run()


def test_play_cli_without_a_display(tmp_path, capsys):
    from deltasim.cli import main

    assert main(["play", "--real", "--record-dir", str(tmp_path)]) == 2  # would loop forever unseen
    assert "no display" in capsys.readouterr().err
    assert main(["play", "--real", "--max-frames", "4", "--fps", "0", "--record", "--record-dir", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert "running 4 frames headless" in captured.err and "saved" in captured.out
    recorded = iio.imread(next(tmp_path.glob("recording_*.mp4")))
    assert recorded.shape[0] == 5  # the first frame and the 4 steps
