"""Compile the training scene: a prepared GO2 model plus terrain, and its standing pose."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from trainers.env.terrain import Terrain
from trainers.robot import constants as C
from trainers.robot.model import (
    ContactOptions,
    RobotIndex,
    RobotModelError,
    check_spec,
    index_model,
    load_spec,
    prepare_spec,
)


@dataclass
class Scene:
    model: mujoco.MjModel
    index: RobotIndex
    default_q: np.ndarray  # (12,) default joint angles, project order
    stand_height: float  # base height [m] above flat ground with feet touching in the default pose
    xml_path: str


def compile_scene(xml_path: str | None, options: ContactOptions, terrain: Terrain) -> Scene:
    """Load, check and prepare the robot, add the terrain, compile. Raises RobotModelError on a bad model."""
    from trainers.robot.model import default_robot_xml

    path = xml_path or default_robot_xml()
    spec = load_spec(path)
    check_spec(spec, path)
    limits = prepare_spec(spec, options)
    terrain.add_to_spec(spec)
    try:
        model = spec.compile()
    except ValueError as exc:  # e.g. a mesh file the MJCF names is missing: MuJoCo's message, on one line
        whole = "; ".join(line.strip() for line in str(exc).strip().splitlines() if line.strip())
        raise RobotModelError(f"robot model {path!r} does not compile: {whole}") from None
    index = index_model(model, limits)
    default_q = np.array([C.DEFAULT_JOINT_POS[n] for n in C.JOINT_NAMES])
    return Scene(model, index, default_q, _stand_height(model, index, default_q), path)


def _stand_height(model: mujoco.MjModel, index: RobotIndex, q: np.ndarray) -> float:
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    data.qpos[index.joint_qpos] = q
    data.qpos[2] = 0.0
    mujoco.mj_kinematics(model, data)
    lowest = min(data.geom_xpos[g, 2] - model.geom_size[g, 0] for g in index.foot_geoms)
    return float(-lowest)
