"""The shipped GO2 model against the constants module (which cites the published descriptions)."""

from __future__ import annotations


import mujoco
import numpy as np
import pytest

from trainers.env.scene import compile_scene
from trainers.env.terrain import Terrain, TerrainConfig
from trainers.robot import constants as C
from trainers.robot.model import ContactOptions, RobotModelError, default_robot_xml


@pytest.fixture(scope="module")
def shipped():
    return mujoco.MjModel.from_xml_path(default_robot_xml())


def test_total_and_link_masses(shipped):
    assert shipped.body_subtreemass[0] == pytest.approx(C.TOTAL_MASS, abs=1e-3)
    for body, mass in C.LINK_MASS.items():
        assert shipped.body(body).mass[0] == pytest.approx(mass, rel=1e-6), body
    # 6.921 + 4 * (0.678 + 1.152 + 0.241352) = 15.206408 kg, the sheet's total
    assert sum(C.LINK_MASS.values()) == pytest.approx(15.206408, abs=1e-6)


def test_joint_ranges_and_passive_properties(shipped):
    for name in C.JOINT_NAMES:
        j = shipped.joint(name)
        np.testing.assert_allclose(j.range, C.JOINT_RANGE[name], atol=1e-6, err_msg=name)
        assert shipped.dof_damping[j.dofadr[0]] == pytest.approx(C.JOINT_DAMPING)
        assert shipped.dof_armature[j.dofadr[0]] == pytest.approx(C.JOINT_ARMATURE)
        assert shipped.dof_frictionloss[j.dofadr[0]] == pytest.approx(C.JOINT_FRICTIONLOSS)


def test_torque_limits(shipped):
    for name in C.JOINT_NAMES:
        act = next(shipped.actuator(i) for i in range(shipped.nu)
                   if shipped.actuator_trnid[i, 0] == shipped.joint(name).id)
        np.testing.assert_allclose(act.ctrlrange, [-C.TORQUE_LIMIT[name], C.TORQUE_LIMIT[name]], err_msg=name)
    assert C.TORQUE_LIMIT["FL_calf_joint"] == 45.43 and C.TORQUE_LIMIT["RR_hip_joint"] == 23.7


def test_prepared_model_maps_motors_to_joints_in_project_order():
    scene = compile_scene(None, ContactOptions(), Terrain.generate(TerrainConfig()))
    m = scene.model
    for i, name in enumerate(C.JOINT_NAMES):
        assert m.actuator_trnid[i, 0] == m.joint(name).id
        assert m.actuator_ctrlrange[i, 1] == pytest.approx(C.TORQUE_LIMIT[name])
    assert m.nmesh == 0 and m.nkey == 0
    # the default pose stands with the lowest foot sphere touching z = 0
    assert 0.25 < scene.stand_height < 0.40


def _menagerie_style_xml(tmp_path) -> str:
    """Our model rewritten the way the Menagerie writes GO2: feet named FL..RR, motors in FR, FL, RR, RL
    order with torque ctrlranges, a visual-only mesh geom and a keyframe whose ctrl holds joint angles."""
    spec = mujoco.MjSpec.from_file(default_robot_xml())
    for leg in C.LEGS:
        spec.geom(f"{leg}_foot").name = leg
    for act in list(spec.actuators):
        spec.delete(act)
    for leg in ("FR", "FL", "RR", "RL"):
        for part in C.PARTS:
            lim = C.TORQUE_LIMIT[f"{leg}_{part}_joint"]
            spec.add_actuator(name=f"{leg}_{part}", target=f"{leg}_{part}_joint", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                              ctrlrange=[-lim, lim], ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE)
    verts = [0, 0, 0, 0.1, 0, 0, 0, 0.1, 0, 0, 0, 0.1]
    spec.add_mesh(name="shell", uservert=verts)
    spec.body("base").add_geom(name="base_visual", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="shell",
                               contype=0, conaffinity=0)
    for key in list(spec.keys):
        spec.delete(key)
    spec.add_key(name="home", qpos=[0, 0, 0.29, 1, 0, 0, 0] + [0, 0.9, -1.8] * 4, ctrl=[0, 0.9, -1.8] * 4)
    path = tmp_path / "go2_menagerie_style.xml"
    path.write_text(spec.to_xml())
    return str(path)


def test_foreign_model_is_mapped_by_name(tmp_path):
    """Same robot, other names/orders plus a mesh: the env sees identical joints, motors and feet."""
    ours = compile_scene(None, ContactOptions(), Terrain.generate(TerrainConfig()))
    theirs = compile_scene(_menagerie_style_xml(tmp_path), ContactOptions(), Terrain.generate(TerrainConfig()))
    assert theirs.model.nmesh == 0  # visual-only mesh stripped
    for i, name in enumerate(C.JOINT_NAMES):
        assert theirs.model.actuator_trnid[i, 0] == theirs.model.joint(name).id
    np.testing.assert_allclose(theirs.index.torque_limit, ours.index.torque_limit)
    assert theirs.stand_height == pytest.approx(ours.stand_height)
    # the same torques give the same motion
    d1, d2 = mujoco.MjData(ours.model), mujoco.MjData(theirs.model)
    for m, d, sc in ((ours.model, d1, ours), (theirs.model, d2, theirs)):
        d.qpos[2] = sc.stand_height + 0.01
        d.qpos[sc.index.joint_qpos] = sc.default_q
        mujoco.mj_forward(m, d)
    tau = np.linspace(-3, 3, 12)
    for _ in range(100):
        d1.ctrl[:] = tau
        d2.ctrl[:] = tau
        mujoco.mj_step(ours.model, d1)
        mujoco.mj_step(theirs.model, d2)
    np.testing.assert_allclose(d1.qpos[ours.index.joint_qpos], d2.qpos[theirs.index.joint_qpos], atol=1e-6)


def test_missing_joint_and_foot_named_in_one_error(tmp_path):
    spec = mujoco.MjSpec.from_file(default_robot_xml())
    spec.joint("RL_calf_joint").name = "RL_knee"
    spec.actuator("RL_calf").target = "RL_knee"
    spec.geom("FR_foot").name = "toe"
    bad = tmp_path / "bad.xml"
    bad.write_text(spec.to_xml())
    with pytest.raises(RobotModelError) as err:
        compile_scene(str(bad), ContactOptions(), Terrain.generate(TerrainConfig()))
    msg = str(err.value)
    assert "RL_calf_joint" in msg and "foot FR" in msg and "\n" not in msg
    assert "FL_hip_joint" not in msg


def test_cli_bad_robot_xml_is_one_line(tmp_path, lab_main):
    bad = tmp_path / "broken.xml"
    bad.write_text("<mujoco><worldbody>")
    for path in (str(bad), str(tmp_path / "missing.xml")):
        code, out, err = lab_main("env", "check", "--robot-xml", path)
        assert code == 2
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: robot model"), err
        assert out == ""


def test_a_folder_or_an_xml_error_is_named_in_full(tmp_path):
    from trainers.robot.model import load_spec

    with pytest.raises(RobotModelError, match="is a folder, not a file"):
        load_spec(str(tmp_path))
    bad = tmp_path / "mismatched.xml"
    bad.write_text("<mujoco><worldbody><body>")
    with pytest.raises(RobotModelError) as err:
        load_spec(str(bad))
    msg = str(err.value)  # MuJoCo's message spans lines: all of it, on one line
    assert "XML_ERROR_MISMATCHED_ELEMENT" in msg and "\n" not in msg


def test_a_description_tuned_for_other_solver_options_stands_like_ours(tmp_path):
    """Menagerie-style contact values (soft foot solimp, margin 0.001, condim 1 on the body) are replaced in
    preparation: the same 16 randomized robots stand as ours do (as many episodes ended, within 5 mm of our
    mean base height, standing: a GO2 lying down has its base ~0.1 m up, the default pose ~0.25 m)."""
    from lab.tools.envcheck import env_check

    text = open(default_robot_xml()).read()
    text = text.replace('<geom group="3" friction="0.6 0.005 0.0001"/>',
                        '<geom group="3" condim="1" margin="0.001" friction="0.6 0.005 0.0001"/>')
    text = text.replace('<geom group="3" priority="1" condim="3" friction="0.8 0.02 0.01"/>',
                        '<geom group="3" priority="1" condim="6" margin="0.001" solimp="0.015 1 0.031" '
                        'friction="0.4 0.02 0.01"/>')
    assert text.count('margin="0.001"') == 2
    menagerie_style = tmp_path / "go2_menagerie_contacts.xml"
    menagerie_style.write_text(text)
    ours, theirs = env_check(None), env_check(str(menagerie_style))  # 16 robots, 200 steps
    assert theirs["episodes_ended"] == ours["episodes_ended"] <= 2  # an extreme COM draw may fall holding the pose
    assert abs(theirs["mean_base_height_m"] - ours["mean_base_height_m"]) < 0.005
    assert theirs["mean_base_height_m"] > 0.2
