"""`lab replay`: record rollouts of trained policies, or robot logs, as Rerun recordings (rerun-sdk 0.41).

A recording holds, per robot (entity ``/world/<name>``):
- static geometry: every collision primitive of every body (boxes, capsules, cylinders, spheres), and
  the terrain (plane, or the heightfield as a mesh);
- each body's pose per step (``Transform3D``; MuJoCo quaternions wxyz -> Rerun xyzw);
- time series (``/series/<name>/...``, bulk ``send_columns``): joint q, dq and targets; applied torque,
  ID-head predicted torque and their error per joint (legs FL, FR, RL, RR, named joints); commands vs
  measured base velocity; each reward term; foot contacts.
Timelines: ``step`` (policy step) and ``sim_time`` (seconds). A blueprint puts the 3D view beside
time-series panels grouped per leg. Two runs (``--run A --run B``) share one command sequence, their
robots offset 1 m apart in y.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import uuid

import mujoco
import numpy as np
import torch

from reports.robot_log import read
from trainers.env.go2_env import quat_to_rotmat
from trainers.host import to_host
from trainers.errors import UserInputError
from trainers.robot import constants as C

os.environ.setdefault("RERUN_ANALYTICS", "false")
import rerun as rr  # noqa: E402
import rerun.blueprint as rrb  # noqa: E402

from trainers.atomic import atomic_path

from lab.evaluation.rollout import rollout, trace_from_log


def _rotmat(quat: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of one wxyz quaternion (a model constant: a geom's frame in its body)."""
    return to_host(quat_to_rotmat(torch.as_tensor(quat)[None]))[0]


# ------------------------------------------------------------------------------------------- logging
def _quat_xyzw(wxyz: np.ndarray) -> np.ndarray:
    return wxyz[..., [1, 2, 3, 0]]


def _log_geometry(rec: rr.RecordingStream, model: mujoco.MjModel, root: str) -> list[int]:
    """Static shapes of the robot's collision geoms under root/<body>; returns the robot's body ids."""
    bodies = [b for b in range(1, model.nbody) if model.body(b).name != "world"]
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if b == 0:
            continue
        name = model.geom(g).name or f"geom{g}"
        path = f"{root}/{model.body(b).name}/{name}"
        size, pos = model.geom_size[g], model.geom_pos[g]
        quat = _quat_xyzw(model.geom_quat[g])
        gt = model.geom_type[g]
        color = [200, 120, 40] if name.endswith("_foot") else [170, 170, 180]
        if gt == mujoco.mjtGeom.mjGEOM_BOX:
            shape = rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[quat], colors=[color])
        elif gt == mujoco.mjtGeom.mjGEOM_SPHERE:
            shape = rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], colors=[color], fill_mode="solid")
        elif gt == mujoco.mjtGeom.mjGEOM_CAPSULE:
            # MuJoCo capsules run along their local z; Rerun's along z too, from the start point
            shape = rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[pos - _rotmat(model.geom_quat[g]) @ [0, 0, size[1]]],
                                  quaternions=[quat], colors=[color])
        elif gt == mujoco.mjtGeom.mjGEOM_CYLINDER:
            shape = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos], quaternions=[quat],
                                   colors=[color], fill_mode="solid")
        else:
            continue
        rec.log(path, shape, static=True)
    return bodies


def _log_meshes(rec: rr.RecordingStream, xml: str | None, root: str) -> int:
    """The robot model's visual meshes (when its MJCF has them) as static Mesh3D in body frames; count."""
    from trainers.robot.model import default_robot_xml, load_spec

    path = xml or default_robot_xml()
    try:
        m = load_spec(path).compile()
    except Exception:  # noqa: BLE001 - the training model loaded; a mesh-only problem must not stop a replay
        return 0
    count = 0
    for g in range(m.ngeom):
        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or m.geom_bodyid[g] == 0:
            continue
        mid = m.geom_dataid[g]
        va, vn = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
        fa, fn = m.mesh_faceadr[mid], m.mesh_facenum[mid]
        verts = m.mesh_vert[va:va + vn] @ _rotmat(m.geom_quat[g]).T + m.geom_pos[g]  # mesh -> body
        name = m.geom(g).name or f"mesh{g}"
        rec.log(f"{root}/{m.body(m.geom_bodyid[g]).name}/visual/{name}",
                rr.Mesh3D(vertex_positions=verts, triangle_indices=m.mesh_face[fa:fa + fn],
                          vertex_colors=np.tile([60, 60, 70], (vn, 1))), static=True)
        count += 1
    return count


def _log_terrain(rec: rr.RecordingStream, terrain) -> None:
    if terrain is None or terrain.heights is None:
        rec.log("/world/terrain", rr.Boxes3D(half_sizes=[[10, 10, 0.001]], centers=[[0, 0, -0.001]],
                                             colors=[[90, 110, 90]]), static=True)
        return
    h = terrain.heights[::2, ::2]  # 0.2 m grid keeps the mesh small
    s = terrain.cfg.horizontal_scale * 2
    ny, nx = h.shape
    yy, xx = np.meshgrid(np.arange(ny) * s, np.arange(nx) * s, indexing="ij")
    verts = np.stack([xx + terrain.origin_xy[0], yy + terrain.origin_xy[1], h], -1).reshape(-1, 3)
    idx = np.arange(ny * nx).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    tris = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    rec.log("/world/terrain", rr.Mesh3D(vertex_positions=verts, triangle_indices=tris,
                                        vertex_colors=np.tile([90, 110, 90], (len(verts), 1))), static=True)


def _series(rec: rr.RecordingStream, path: str, times: list, values: np.ndarray) -> None:
    rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=values.astype(np.float64)))


def _fill(rec, traces, model, terrain) -> rrb.Blueprint:
    rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _log_terrain(rec, terrain)
    leg_views = {leg: [] for leg in C.LEGS}
    other_views = []
    for t in traces:
        n = len(t.q)
        times = [rr.TimeColumn("step", sequence=np.arange(n)), rr.TimeColumn("sim_time", duration=np.arange(n) * t.dt)]
        root = f"/world/{t.name}"
        _log_meshes(rec, t.robot_xml, root)
        for b in _log_geometry(rec, model, root):
            rec.send_columns(f"{root}/{model.body(b).name}", indexes=times,
                             columns=rr.Transform3D.columns(translation=t.xpos[:, b],
                                                            quaternion=_quat_xyzw(t.xquat[:, b])))
        s = f"/series/{t.name}"
        for j, joint in enumerate(C.JOINT_NAMES):
            leg = joint[:2]
            for kind, arr in (("q", t.q), ("q_des", t.q_des), ("dq", t.dq), ("tau_applied", t.tau)):
                _series(rec, f"{s}/{leg}/{kind}/{joint}", times, arr[:, j])
            if t.tau_pred is not None:
                _series(rec, f"{s}/{leg}/tau_predicted/{joint}", times, t.tau_pred[:, j])
                _series(rec, f"{s}/{leg}/tau_error/{joint}", times, t.tau[:, j] - t.tau_pred[:, j])
        for leg in C.LEGS:
            leg_views[leg].append(rrb.TimeSeriesView(origin=f"{s}/{leg}", name=f"{t.name} {leg}"))
        for i, axis in enumerate(("vx", "vy", "wz")):
            _series(rec, f"{s}/command/{axis}", times, t.commands[:, i])
        if t.base_vel is not None:
            for i, axis in enumerate(("vx", "vy", "vz")):
                _series(rec, f"{s}/base_velocity/{axis}", times, t.base_vel[:, i])
        for term, values in t.rewards.items():
            _series(rec, f"{s}/reward/{term}", times, values)
        if t.contacts is not None:
            for i, leg in enumerate(C.LEGS):
                _series(rec, f"{s}/contact/{leg}", times, t.contacts[:, i].astype(float))
        other_views += [rrb.TimeSeriesView(origin=f"{s}/command", contents=[f"{s}/command/**", f"{s}/base_velocity/**"],
                                           name=f"{t.name} command vs velocity"),
                        rrb.TimeSeriesView(origin=f"{s}/reward", name=f"{t.name} rewards")]
    legs = rrb.Tabs(*[rrb.Vertical(*views, name=leg) for leg, views in leg_views.items()])
    return rrb.Blueprint(rrb.Horizontal(rrb.Spatial3DView(origin="/world", name="robots"),
                                        rrb.Vertical(legs, rrb.Tabs(*other_views)), column_shares=[3, 4]))


def save(traces, model, terrain, path: str) -> str:
    """Write the recording to ``path`` (.rrd) atomically."""
    if not path.endswith(".rrd"):
        raise UserInputError(f"--save {path!r}: use a .rrd file name")
    with atomic_path(path, suffix=".rrd") as tmp:
        rec = rr.RecordingStream("idh-replay", recording_id=str(uuid.uuid4()))
        rec.save(tmp)
        rec.send_blueprint(_fill(rec, traces, model, terrain))
        rec.flush()
        rec.disconnect()
        del rec
    return path


def _stop_group(proc: subprocess.Popen) -> None:
    """SIGTERM ``proc``'s whole process group (SIGKILL if its leader outlives 10 s) and reap the leader."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=10)
    except ProcessLookupError:
        pass
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def serve_web(path: str, bind: str = "127.0.0.1", port: int = 9090, temporary: bool = False) -> int:
    """Serve a saved recording in the web viewer (blocking), bound to ``bind``; analytics turned off.

    However the command ends (the viewer exits, Ctrl-C, SIGTERM) the viewer process is stopped and a
    ``temporary`` recording removed with its folder; returns the exit code (128 + signal when stopped)."""
    rerun = os.path.join(os.path.dirname(sys.executable), "rerun")
    subprocess.run([rerun, "analytics", "disable"], capture_output=True, timeout=30)
    print(f"serving {path} at http://{bind}:{port} (Ctrl-C stops)", flush=True)
    # its own process group: `rerun` is a Python launcher whose child (the server) must stop with it
    viewer = subprocess.Popen([rerun, "--serve-web", "--bind", bind, "--web-viewer-port", str(port), path],
                              start_new_session=True)

    def stop(signum, _frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        return viewer.wait()
    except KeyboardInterrupt:
        return 128 + signal.SIGINT
    finally:
        signal.signal(signal.SIGTERM, previous)
        _stop_group(viewer)
        if temporary:
            shutil.rmtree(os.path.dirname(path), ignore_errors=True)


def replay(run_ids: list[str] | None, log_path: str | None, steps: int, seed: int, out: str | None,
           envs: int = 1, video: str | None = None, student: str | None = None) -> str:
    """Record runs or a log into ``out`` (default: a temp .rrd); return the path. ``video``: also render the
    first robot's rollout as a GIF there (lab/replay/video.py)."""
    if bool(run_ids) == bool(log_path):
        raise UserInputError("give --run RUN_ID (once or twice) or --log LOG, not both")
    if video is not None and log_path:
        raise UserInputError("--video renders a rollout (--run); a robot log holds no base pose to render")
    if run_ids and len(run_ids) > 2:
        raise UserInputError("--run takes one run, or two to compare side by side")
    if out is not None and not out.endswith(".rrd"):
        raise UserInputError(f"--save {out!r}: use a .rrd file name")
    path = out or os.path.join(tempfile.mkdtemp(prefix="idh-replay-"), "replay.rrd")
    if log_path:
        trace, model = trace_from_log(read(log_path))
        return save([trace], model, None, path)
    if video is not None and not video.endswith(".gif"):
        raise UserInputError(f"--video {video!r}: use a .gif file name")
    traces, model, terrain = rollout(run_ids, steps, seed, envs, student)
    if video is not None:
        from lab.replay.video import render_frames, write_gif

        write_gif(render_frames(model, traces[0].qpos, traces[0].dt), video)
    return save(traces, model, terrain, path)
