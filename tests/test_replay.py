"""Rerun replay: read the written .rrd back with rerun's reader and check paths, frames and torques."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from rerun.chunk import RrdReader

from lab.config.presets import resolve
from lab.replay.recording import save
from lab.evaluation.rollout import rollout
from lab.training.train import train


def _chunks(path):
    out = {}
    for ch in RrdReader(str(path)).stream():
        out.setdefault(str(ch.entity_path), []).append(ch)
    return out


def _column(chunks, name):
    values = []
    for ch in chunks:
        rb = ch.to_record_batch()
        if name in rb.schema.names:
            for cell in rb.column(name).to_pylist():
                values.append(cell)
    return values


def test_replay_records_geometry_poses_and_the_rollouts_torques(smoke_teacher, tmp_path):
    run_id, _ = smoke_teacher
    traces, model, terrain = rollout([run_id], steps=30)
    path = save(traces, model, terrain, str(tmp_path / "r.rrd"))
    chunks = _chunks(path)
    name = traces[0].name
    assert f"/world/{name}/base" in chunks and f"/world/{name}/FL_calf/FL_foot" in chunks
    assert "/world/terrain" in chunks
    poses = _column(chunks[f"/world/{name}/base"], "Transform3D:translation")
    assert len(poses) == 30  # one pose a step
    np.testing.assert_allclose(np.array(poses).reshape(30, 3), traces[0].xpos[:, model.body("base").id], atol=1e-6)
    # the first frame too shows the robot standing (a view bound after the first step read the origin there)
    assert 0.2 < traces[0].xpos[0, model.body("base").id, 2] < 0.45
    tau = _column(chunks[f"/series/{name}/FL/tau_applied/FL_thigh_joint"], "Scalars:scalars")
    np.testing.assert_allclose(np.ravel(tau), traces[0].tau[:, 1])
    pred = _column(chunks[f"/series/{name}/FL/tau_predicted/FL_thigh_joint"], "Scalars:scalars")
    np.testing.assert_allclose(np.ravel(pred), traces[0].tau_pred[:, 1], rtol=1e-6)
    assert f"/series/{name}/reward/tracking_lin_vel" in chunks and f"/series/{name}/contact/FL" in chunks
    env = {**os.environ, "HOME": str(tmp_path)}
    rerun = os.path.join(os.path.dirname(sys.executable), "rerun")
    subprocess.run([rerun, "analytics", "disable"], env=env, capture_output=True, timeout=60)
    proc = subprocess.run([rerun, "rrd", "verify", path], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_two_runs_side_by_side_share_commands(smoke_teacher):
    run_id, _ = smoke_teacher
    traces, _, _ = rollout([run_id, run_id], steps=10)
    assert len(traces) == 2
    np.testing.assert_array_equal(traces[0].commands, traces[1].commands)
    np.testing.assert_allclose(traces[1].xpos[:, 1, 1] - traces[0].xpos[:, 1, 1], 1.0, atol=1e-9)


@pytest.mark.slow
def test_replay_from_a_log_and_bad_inputs(smoke_teacher, tmp_path, monkeypatch, capsys):
    run_id, data = smoke_teacher
    env = {**os.environ, "IDH_DATA_DIR": str(data), "HOME": str(tmp_path)}
    log = tmp_path / "log.parquet"
    from lab.cli import main  # in-process where no viewer state is involved (a CLI start costs 4-8 s here)

    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    assert main(["eval", "--run", run_id, "--steps", "20", "--out", str(log)]) == 0
    p = subprocess.run([sys.executable, "-m", "lab.cli", "replay", "--log", str(log), "--save", str(tmp_path / "l.rrd")],
                       env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    chunks = _chunks(tmp_path / "l.rrd")
    assert len(_column(next(v for k, v in chunks.items() if k.endswith("/FL_calf")), "Transform3D:translation")) == 20
    capsys.readouterr()
    for args, needle in [(["--run", "feedfacecafe"], "no MLflow run"),
                         (["--log", str(tmp_path / "none.parquet")], "does not exist"),
                         (["--run", run_id, "--save", str(tmp_path / "x.txt")], "use a .rrd file name")]:
        assert main(["replay", *args]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.startswith("error: ") and err.count("\n") == 1, err


@pytest.mark.slow
def test_serve_web_binds_localhost_only(smoke_teacher, tmp_path, monkeypatch):
    import signal
    import time

    from lab.cli import main

    _, data = smoke_teacher
    log = tmp_path / "log.parquet"
    env = {**os.environ, "IDH_DATA_DIR": str(data), "HOME": str(tmp_path)}
    run_id = smoke_teacher[0]
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    assert main(["eval", "--run", run_id, "--steps", "10", "--out", str(log)]) == 0
    port = 9000 + os.getpid() % 500
    p = subprocess.Popen([sys.executable, "-m", "lab.cli", "replay", "--log", str(log), "--serve-web", "--port",
                          str(port)], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        listening = []
        deadline = time.time() + 60
        while time.time() < deadline and not any(f":{port}" in line for line in listening):
            time.sleep(0.5)
            out = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True).stdout.splitlines()
            listening = [line for line in out if "rerun" in line]
        assert any(f"127.0.0.1:{port}" in line for line in listening), listening
        assert all("127.0.0.1:" in line.split()[3] for line in listening), listening  # gRPC too, no 0.0.0.0
        served = next(line.split()[1] for line in p.stdout.read1().decode().splitlines() if line.startswith("serving"))
        assert os.path.isfile(served)
        p.send_signal(signal.SIGTERM)  # to the command only, as a scheduler or `kill PID` would
        assert p.wait(timeout=30) == 128 + signal.SIGTERM
        deadline = time.time() + 10  # the server closes its sockets as it exits, a moment after the command
        while time.time() < deadline and "rerun" in (out := subprocess.run(["ss", "-ltnpH"], capture_output=True,
                                                                             text=True).stdout):
            time.sleep(0.2)
        assert "rerun" not in out, out  # the viewer (web and gRPC ports) stopped with the command
        assert not os.path.exists(served) and not os.path.exists(os.path.dirname(served))  # its temp recording too
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)


def test_visual_meshes_of_the_robot_model_are_recorded(tmp_path, monkeypatch):
    import mujoco

    from trainers.robot.model import default_robot_xml

    monkeypatch.setenv("IDH_DATA_DIR", str(tmp_path / "data"))
    spec = mujoco.MjSpec.from_file(default_robot_xml())
    spec.add_mesh(name="shell", uservert=[0, 0, 0, 0.1, 0, 0, 0, 0.1, 0, 0, 0, 0.1])
    spec.body("base").add_geom(name="base_visual", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="shell", contype=0,
                               conaffinity=0, pos=[0.05, 0, 0])
    xml = tmp_path / "go2_mesh.xml"
    xml.write_text(spec.to_xml())
    run_id = train(resolve("baseline", "smoke", 0, robot_xml=str(xml)), console=False)
    traces, model, terrain = rollout([run_id], steps=5)
    assert model.nmesh == 0  # stripped for simulation
    path = save(traces, model, terrain, str(tmp_path / "m.rrd"))
    chunks = _chunks(path)
    key = f"/world/{traces[0].name}/base/visual/base_visual"
    verts = _column(chunks[key], "Mesh3D:vertex_positions")
    assert len(verts) == 1 and len(verts[0]) == 4  # the tetrahedron's 4 vertices, in the base frame


def _gait(phase_of_leg, steps=200, period=20):
    """Contacts (steps, 4) of legs FL, FR, RL, RR: on for the first half of each period, shifted by phase."""
    t = np.arange(steps)[:, None]
    return ((t + np.array(phase_of_leg)[None, :] * period) % period) < period // 2


def test_contact_pattern_names_the_gaits_by_hand():
    from lab.replay.check import contact_pattern

    trot = contact_pattern(_gait([0, 0.5, 0.5, 0]), rate_hz=50.0)  # FL+RR, then FR+RL
    assert trot["pattern"] == "trot"
    assert (trot["diagonal"], trot["lateral"], trot["ipsilateral"]) == pytest.approx((1.0, -1.0, -1.0))
    assert trot["contact_fraction"]["FL"] == 0.5
    # 200 steps = 4 s: FL starts in contact and touches down again at steps 20, 40, ..., 180 (9); FR at 10, ..., 190 (10)
    assert trot["touchdowns_per_s"]["FL"] == 9 / 4 and trot["touchdowns_per_s"]["FR"] == 10 / 4
    assert contact_pattern(_gait([0, 0.5, 0, 0.5]), 50.0)["pattern"] == "pace"  # FL+RL, then FR+RR
    assert contact_pattern(_gait([0, 0, 0.5, 0.5]), 50.0)["pattern"] == "bound"  # front pair, then hind pair
    assert contact_pattern(_gait([0, 0, 0, 0]), 50.0)["pattern"] == "pronk"
    assert contact_pattern(_gait([0, 0.25, 0.5, 0.75]), 50.0)["pattern"] == "mixed"  # a lateral-sequence walk
    standing = _gait([0, 0.5, 0.5, 0])
    standing[:, 0] = True  # FL never lifts
    assert contact_pattern(standing, 50.0)["pattern"] == "standing"


def test_check_reads_a_recording_back(smoke_teacher, tmp_path):
    from lab.replay.check import check_recording

    run_id, _ = smoke_teacher
    traces, model, terrain = rollout([run_id], steps=200)
    t = traces[0]
    t.contacts = _gait([0, 0.5, 0.5, 0])  # a trot, written over the smoke policy's contacts
    t.commands[:] = 0.0
    t.commands[:100, 0], t.commands[100:, 0] = 0.6, -0.6
    t.base_vel[:, 1] = 0.02
    t.base_vel[:100, 0], t.base_vel[100:, 0] = 0.55, -0.65
    (row,) = check_recording(save(traces, model, terrain, str(tmp_path / "trot.rrd")))
    assert row["robot"] == t.name and row["steps"] == 200 and row["rate_hz"] == 50.0 and row["pattern"] == "trot"
    back, fwd = row["speed"]  # after 1 s of each command (2 s each)
    assert (back["cmd_vx"], back["base_vx"], fwd["cmd_vx"], fwd["base_vx"]) == (-0.6, -0.65, 0.6, 0.55)
    assert abs(fwd["abs_vy"] - 0.02) < 1e-9
