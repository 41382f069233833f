"""Physical constants of the Unitree GO2, with their source.

Source: the BSD-3-Clause robot descriptions published by Unitree (go2_description URDF, unitree_ros)
and by the MuJoCo Menagerie (unitree_go2/go2.xml), as collected in the project's parameter sheet
(go2_parameters.toml). The shipped model ``go2.xml`` is written from the same numbers; the test
``tests/test_robot_model.py`` compiles it and checks it against this module.

Order convention everywhere in this project: legs FL, FR, RL, RR; per leg hip, thigh, calf.
"""

from __future__ import annotations

LEGS: tuple[str, ...] = ("FL", "FR", "RL", "RR")
PARTS: tuple[str, ...] = ("hip", "thigh", "calf")

JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{part}_joint" for leg in LEGS for part in PARTS)
"""The 12 actuated joints in the project's order (also the order of actions and observations)."""

FOOT_NAMES: tuple[str, ...] = tuple(f"{leg}_foot" for leg in LEGS)
BASE_BODY = "base"
THIGH_BODIES: tuple[str, ...] = tuple(f"{leg}_thigh" for leg in LEGS)
CALF_BODIES: tuple[str, ...] = tuple(f"{leg}_calf" for leg in LEGS)

# Masses [kg] (Menagerie go2.xml <inertial mass=...>).
TOTAL_MASS = 15.2064
LINK_MASS: dict[str, float] = {"base": 6.921}
for _leg in LEGS:
    LINK_MASS[f"{_leg}_hip"] = 0.678
    LINK_MASS[f"{_leg}_thigh"] = 1.152
    LINK_MASS[f"{_leg}_calf"] = 0.241352

# Joint ranges [rad] (Menagerie go2.xml; identical to Unitree's URDF). Rear thighs reach further back.
_HIP_RANGE = (-1.0472, 1.0472)
_FRONT_THIGH_RANGE = (-1.5708, 3.4907)
_REAR_THIGH_RANGE = (-0.5236, 4.5379)
_CALF_RANGE = (-2.7227, -0.83776)
JOINT_RANGE: dict[str, tuple[float, float]] = {}
for _leg in LEGS:
    JOINT_RANGE[f"{_leg}_hip_joint"] = _HIP_RANGE
    JOINT_RANGE[f"{_leg}_thigh_joint"] = _FRONT_THIGH_RANGE if _leg[0] == "F" else _REAR_THIGH_RANGE
    JOINT_RANGE[f"{_leg}_calf_joint"] = _CALF_RANGE

# Passive joint properties (Menagerie go2.xml default class).
JOINT_DAMPING = 2.0  # N m s / rad
JOINT_ARMATURE = 0.01  # kg m^2
JOINT_FRICTIONLOSS = 0.2  # N m

# Motor torque limits [N m]. Hip/thigh 23.7 (URDF and Menagerie agree); the knee (calf) uses the
# Menagerie's 45.43 (the URDF gives 35.55 per its gearing; see limits_unitree_urdf in the sheet).
TORQUE_LIMIT: dict[str, float] = {}
# Joint velocity limits [rad/s] (Unitree URDF), used by the reference actuator's torque-speed curve.
VELOCITY_LIMIT: dict[str, float] = {}
for _leg in LEGS:
    TORQUE_LIMIT[f"{_leg}_hip_joint"] = 23.7
    TORQUE_LIMIT[f"{_leg}_thigh_joint"] = 23.7
    TORQUE_LIMIT[f"{_leg}_calf_joint"] = 45.43
    VELOCITY_LIMIT[f"{_leg}_hip_joint"] = 30.1
    VELOCITY_LIMIT[f"{_leg}_thigh_joint"] = 30.1
    VELOCITY_LIMIT[f"{_leg}_calf_joint"] = 20.07

# Default standing pose (Unitree's legged_gym GO2 config, unitree_rl_gym): hip +0.1 left / -0.1 right,
# thigh 0.8 front / 1.0 rear, calf -1.5. PD gains of the same config: kp 20 N m/rad, kd 0.5 N m s/rad.
DEFAULT_JOINT_POS: dict[str, float] = {}
for _leg in LEGS:
    DEFAULT_JOINT_POS[f"{_leg}_hip_joint"] = 0.1 if _leg[1] == "L" else -0.1
    DEFAULT_JOINT_POS[f"{_leg}_thigh_joint"] = 0.8 if _leg[0] == "F" else 1.0
    DEFAULT_JOINT_POS[f"{_leg}_calf_joint"] = -1.5
PD_STIFFNESS = 20.0
PD_DAMPING = 0.5
ACTION_SCALE = 0.25  # q_des = q_default + ACTION_SCALE * a

FOOT_RADIUS = 0.022  # m, foot collision sphere
IMU_POS_IN_BASE = (-0.02557, 0.0, 0.04232)
