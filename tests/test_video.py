"""lab/replay/video.py: frames of a robot's states from MuJoCo's offscreen renderer, written as a looping GIF."""

from __future__ import annotations

import numpy as np
import pytest

from lab.replay.video import GIF_FPS, ROBOT_RGBA, SIZE, render_frames, write_gif
from trainers.errors import UserInputError


@pytest.fixture(scope="module")
def standing():
    """The env's compiled model and 5 policy steps of its standing start sliding forward 5 cm a step (qpos rows)."""
    from lab.config.presets import resolve
    from trainers.env.go2_env import GO2Env
    from trainers.host import to_host

    cfg = resolve("with_aux", "smoke", 0, ["env.num_envs=1"])
    env = GO2Env(cfg.env)
    qpos = np.repeat(to_host(env.qpos), 5, axis=0)
    qpos[:, 0] += 0.05 * np.arange(5)  # the grid moves past the tracked robot: every frame differs
    return env.model, qpos, env.dt


def _robot_pixels(frame: np.ndarray) -> int:
    target = np.array(ROBOT_RGBA[:3]) * 255
    return int((np.abs(frame.astype(float) - target).max(axis=2) < 60).sum())


def test_frames_thin_the_steps_to_the_frame_rate_and_show_the_robot(standing):
    model, qpos, dt = standing
    frames = render_frames(model, qpos, dt)
    # 50 Hz policy steps at 25 fps: every 2nd of 5 states -> 3 frames
    assert frames.shape == (3, SIZE[1], SIZE[0], 3) and frames.dtype == np.uint8
    centre = frames[0][SIZE[1] // 4: 3 * SIZE[1] // 4, SIZE[0] // 4: 3 * SIZE[0] // 4]
    assert _robot_pixels(centre) > 500  # the tracked robot fills the middle of the picture
    away = qpos.copy()
    away[:, 2] += 50.0  # the base 50 m up: the tracking camera follows it, the legs come along
    assert _robot_pixels(render_frames(model, away, dt)[0]) > 500


def test_the_gif_holds_every_frame_at_the_frame_rate(standing, tmp_path):
    import imageio.v3 as iio

    model, qpos, dt = standing
    frames = render_frames(model, qpos, dt)
    path = write_gif(frames, str(tmp_path / "trot.gif"))
    back = iio.imread(path)
    assert back.shape == frames.shape
    assert iio.immeta(path, index=0)["duration"] == 1000 / GIF_FPS  # 40 ms a frame


def test_bad_video_paths_are_one_line(standing, tmp_path):
    model, qpos, dt = standing
    frames = render_frames(model, qpos[:1], dt)
    with pytest.raises(UserInputError, match=r"use a \.gif file name"):
        write_gif(frames, str(tmp_path / "trot.mp4"))
    with pytest.raises(UserInputError, match="does not exist"):
        write_gif(frames, str(tmp_path / "no" / "trot.gif"))
    with pytest.raises(UserInputError, match="do not fit a model with nq = 19"):
        render_frames(model, qpos[:, :7], dt)
    assert list(tmp_path.iterdir()) == []  # nothing half-written


def test_lab_replay_renders_the_rollout_beside_its_recording(smoke_teacher, tmp_path, monkeypatch, capsys):
    import imageio.v3 as iio

    from lab.cli import main

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    gif, rrd = str(tmp_path / "trot.gif"), str(tmp_path / "r.rrd")
    assert main(["replay", "--run", run_id, "--steps", "10", "--video", gif, "--save", rrd]) == 0
    assert iio.imread(gif).shape[0] == 5 and (tmp_path / "r.rrd").is_file()  # 10 steps at 50 Hz, 25 fps
    assert main(["replay", "--log", rrd, "--video", gif]) == 2
    assert "--video renders a rollout (--run)" in capsys.readouterr().err


def test_any_lab_module_imported_first_leaves_mujoco_on_egl():
    import os
    import subprocess
    import sys

    code = ("import lab.replay.recording\nimport mujoco.rendering.classic.gl_context as g\nprint(g.GLContext.__module__)")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "mujoco.egl", out.stderr  # GLFW, mujoco's default, aborts without a display
