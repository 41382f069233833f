"""A picture of the gait: a rollout rendered headless by MuJoCo's offscreen renderer into an animated GIF.

The camera tracks the robot's base from the side and a little above (``mjCAMERA_TRACKING``: it follows the
body's position, not its heading). Frames are the rollout's policy steps thinned to ``fps`` (50 Hz / 25 fps:
every 2nd step); a GIF stores frame durations in hundredths of a second, so 25 fps plays at exactly 0.04 s a
frame. Rendering needs an OpenGL context without a display: ``MUJOCO_GL=egl`` (set by ``trainers/__init__.py``
before mujoco is first imported, unless the caller chose another backend; Mesa's EGL works on a headless
machine).
"""

from __future__ import annotations

import os

import numpy as np

from trainers.errors import UserInputError

GIF_FPS = 25
SIZE = (320, 240)  # width, height [px]
CAMERA = {"distance": 1.6, "azimuth": 135.0, "elevation": -20.0}  # m, deg, deg (MuJoCo's free-camera angles)
ROBOT_RGBA, GROUND_RGBA, GRID_RGBA = (0.85, 0.45, 0.15, 1.0), (0.62, 0.66, 0.7, 1.0), (0.3, 0.32, 0.35, 1.0)
GRID_SPACING_M, GRID_HALF_WIDTH_M = 0.5, 3.0  # ground lines around the robot: the motion shows against them


def _styled(model):
    """A copy of ``model`` for display: the robot's collision geoms (all it has) coloured, the ground lighter."""
    import copy

    import mujoco

    m = copy.copy(model)
    plane = m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    m.geom_rgba[~plane] = ROBOT_RGBA
    m.geom_rgba[plane] = GROUND_RGBA
    m.vis.headlight.ambient[:] = 0.45
    m.vis.headlight.diffuse[:] = 0.55
    return m


def _add_grid(scene, centre: np.ndarray) -> None:
    """Thin dark boxes on the ground every GRID_SPACING_M around ``centre`` (x, y), both directions."""
    import mujoco

    origin = np.round(centre / GRID_SPACING_M) * GRID_SPACING_M
    offsets = np.arange(-GRID_HALF_WIDTH_M, GRID_HALF_WIDTH_M + 1e-9, GRID_SPACING_M)
    for axis in (0, 1):
        for d in offsets:
            if scene.ngeom >= scene.maxgeom:
                return
            pos = np.array([origin[0], origin[1], 0.001])
            pos[axis] += d
            size = np.array([GRID_HALF_WIDTH_M, GRID_HALF_WIDTH_M, 0.001])
            size[axis] = 0.005
            mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX, size, pos,
                                np.eye(3).flatten(), np.array(GRID_RGBA, dtype=np.float32))
            scene.ngeom += 1


def _renderer(model, width: int, height: int):
    import mujoco

    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # noqa: BLE001 - the GL backend's own error types differ by platform
        backend = os.environ.get("MUJOCO_GL", "")
        raise UserInputError(f"offscreen rendering failed with MUJOCO_GL={backend} ({str(exc).strip()[:120]}); "
                             f"install Mesa's EGL (Debian: apt-get install libegl1 libgl1-mesa-dri) or set "
                             f"MUJOCO_GL=osmesa with libosmesa6") from None


def render_frames(model, qpos: np.ndarray, dt: float, fps: int = GIF_FPS, size: tuple[int, int] = SIZE,
                  track_body: int = 1) -> np.ndarray:
    """(F, height, width, 3) uint8 frames of the states ``qpos`` (N, nq), one every round(1 / (fps dt)) steps,
    the camera tracking body ``track_body`` (1: the first body after the world, the robot's base)."""
    import mujoco

    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise UserInputError(f"states of shape {qpos.shape} do not fit a model with nq = {model.nq}")
    every = max(1, round(1.0 / (fps * dt)))
    model = _styled(model)
    data = mujoco.MjData(model)
    option = mujoco.MjvOption()
    option.geomgroup[:] = 1  # the robot's geoms sit in group 3, which the viewer hides by default
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = track_body
    camera.distance, camera.azimuth, camera.elevation = CAMERA["distance"], CAMERA["azimuth"], CAMERA["elevation"]
    renderer = _renderer(model, *size)
    frames = []
    try:
        for q in qpos[::every]:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera, scene_option=option)
            _add_grid(renderer.scene, data.xpos[track_body, :2])
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return np.stack(frames)


def write_gif(frames: np.ndarray, path: str, fps: int = GIF_FPS) -> str:
    """Write ``frames`` as an endlessly looping GIF at ``fps`` (atomically: a kill leaves no half file)."""
    import imageio.v3 as iio

    from trainers.atomic import atomic_path

    if not path.endswith(".gif"):
        raise UserInputError(f"--video {path!r}: use a .gif file name")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UserInputError(f"--video {path!r}: folder {folder} does not exist")
    with atomic_path(path) as tmp:
        iio.imwrite(tmp, frames, extension=".gif", duration=1000.0 / fps, loop=0)
    return path


GAIT_STEPS = 500  # 10 s of the protocol at 50 Hz: 5 s at +0.6 m/s, then 5 s at -0.6
GAIT_GIF = "gait.gif"  # its file name in a results folder's run (and a student's student/) folder


def gait_gif(run_id: str, path: str, steps: int = GAIT_STEPS, seed: int = 0, student: str | None = None) -> str:
    """A GIF of a teacher run's policy (or ``student``, an exported policy.onnx of it) on the paper's protocol,
    one robot at env seed ``seed``: what `lab replay --video` renders."""
    from lab.evaluation.rollout import rollout

    traces, model, _ = rollout([run_id], steps, seed, 1, student)
    return write_gif(render_frames(model, traces[0].qpos, traces[0].dt), path)
