"""Load a GO2 MJCF, check it, strip it for training and give the indices the env needs.

Any GO2 description with the standard joint names (FL_hip_joint ... RR_calf_joint) and a foot per leg
works: the project's own ``go2.xml`` or, say, the MuJoCo Menagerie's ``unitree_go2/go2.xml`` with its
meshes. Joints, feet and motors are found by name, never by position. A foot is a geom named
``FL_foot`` or ``FL`` (Menagerie), or the first geom of a body named ``FL_foot`` (URDF conversions).

What ``prepare_spec`` changes for training:
- visual-only geoms (contype = conaffinity = 0) and the meshes/textures/materials only they used are
  removed (a described GO2 with meshes costs ~60 MB per MjData, ~110 KB without);
- the model's own actuators and keyframes are replaced: one torque motor per joint in the project's
  joint order (ctrl[i] is joint i's torque), limits taken from the model's actuator for that joint when
  it has one, else from ``constants.TORQUE_LIMIT``;
- collision filtering: robot geoms collide with the terrain only (no self-collision);
- feet get priority 1 (their friction/solref decide foot contacts, so randomizing them randomizes the
  contact), ``foot_condim`` and a site for position/velocity sensors;
- every robot geom's contact parameters are set here, not taken from the description (they are tuned
  for a description's own solver options; the Menagerie GO2's soft foot solimp "0.015 1 0.031", margin
  0.001 and condim 1 sank its base ~30 mm under ours): MuJoCo's default solimp (0.9 0.95 0.001 0.5 2)
  and solref (0.02 1), margin and gap 0, condim 3, friction 0.8 on the feet (the randomization's
  nominal value) and 0.6 elsewhere (``ContactOptions``);
- contact sensors (feet, base, thighs, calves without feet), foot position/velocity sensors;
- solver options and a small arena.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from importlib import resources
from typing import Annotated, Literal

import mujoco
import numpy as np

from trainers.errors import UserInputError
from trainers.fields import AT_LEAST_ONE, NON_NEGATIVE, POSITIVE, Checked
from trainers.robot import constants as C

ROBOT_GROUP_CONTYPE = 2  # robot geoms: contype 2, conaffinity 1
TERRAIN_CONTYPE = 1  # terrain geom: contype 1, conaffinity 2 -> collides with robot only
Cone = Literal["pyramidal", "elliptic"]  # ContactOptions.cone
Condim = Literal[1, 3, 4, 6]  # MuJoCo's contact dimensionalities (ContactOptions.foot_condim)


class RobotModelError(UserInputError):
    """A robot description that cannot be used, with a message naming what is wrong."""


def default_robot_xml() -> str:
    """Path of the GO2 model shipped in the package."""
    return str(resources.files("trainers.robot").joinpath("go2.xml"))


def _find_foot_geom(spec: mujoco.MjSpec, leg: str):
    for name in (f"{leg}_foot", leg):
        geom = spec.geom(name)
        if geom is not None:
            return geom
    body = spec.body(f"{leg}_foot")
    if body is not None:
        geoms = [g for g in body.geoms if not (g.contype == 0 and g.conaffinity == 0)]
        if geoms:
            return geoms[0]
    return None


def load_spec(xml_path: str | None) -> mujoco.MjSpec:
    """Parse an MJCF file; raise RobotModelError with one line if it is missing or invalid."""
    path = xml_path or default_robot_xml()
    if os.path.isdir(path):
        raise RobotModelError(f"robot model {path!r} is a folder, not a file; pass --robot-xml PATH to a GO2 MJCF file")
    if not os.path.isfile(path):
        raise RobotModelError(f"robot model {path!r} does not exist; pass --robot-xml PATH to a GO2 MJCF file")
    try:
        return mujoco.MjSpec.from_file(path)
    except Exception as exc:  # mujoco raises ValueError with a multi-line message: keep all of it, on one line
        whole = "; ".join(line.strip() for line in str(exc).strip().splitlines() if line.strip())
        raise RobotModelError(f"robot model {path!r} is not a valid MJCF: {whole or type(exc).__name__}") from None


def check_spec(spec: mujoco.MjSpec, path: str) -> None:
    """Raise RobotModelError naming every missing joint, foot or body the env needs."""
    missing = [name for name in C.JOINT_NAMES if spec.joint(name) is None]
    missing += [f"foot {leg} (geom {leg}_foot or {leg}, or body {leg}_foot)" for leg in C.LEGS
                if _find_foot_geom(spec, leg) is None]
    missing += [f"body {b}" for b in (C.BASE_BODY, *C.THIGH_BODIES, *C.CALF_BODIES) if spec.body(b) is None]
    if missing:
        raise RobotModelError(f"robot model {path!r} lacks {', '.join(missing)}; "
                              "a GO2 MJCF with the standard names is needed (see --robot-xml)")


def _strip_visuals(spec: mujoco.MjSpec) -> None:
    for geom in list(spec.geoms):
        if geom.contype == 0 and geom.conaffinity == 0:
            spec.delete(geom)
    used_meshes = {g.meshname for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH}
    for mesh in list(spec.meshes):
        if mesh.name not in used_meshes:
            spec.delete(mesh)
    for geom in spec.geoms:
        geom.material = ""
    for mat in list(spec.materials):
        spec.delete(mat)
    for tex in list(spec.textures):
        spec.delete(tex)


def _torque_limits(spec: mujoco.MjSpec) -> dict[str, float]:
    limits = dict(C.TORQUE_LIMIT)
    for act in spec.actuators:
        joint = act.target
        if joint in limits:
            if act.forcelimited == mujoco.mjtLimited.mjLIMITED_TRUE or (act.forcerange[1] > act.forcerange[0] > -np.inf and act.forcerange[1] > 0):
                limits[joint] = float(act.forcerange[1])
            elif act.ctrlrange[1] > 0:
                limits[joint] = float(act.ctrlrange[1] * act.gear[0])
    return limits


@dataclass(frozen=True)
class ContactOptions:
    """Solver and contact options (chosen by the measured comparison in BENCHMARKS.md).

    Elliptic cones: with the randomized foot friction (up to 4.5) MuJoCo's pyramidal cone makes the
    normal contact soft (pyramid edges nearly tangential), and GO2 feet sank ~18 mm on average; the
    elliptic cone with impratio 1 keeps them within ~1 mm at ~12% less throughput.
    """

    timestep: Annotated[float, POSITIVE] = 0.005
    cone: Cone = "elliptic"
    impratio: Annotated[float, POSITIVE] = 1.0
    iterations: Annotated[int, AT_LEAST_ONE] = 10
    ls_iterations: Annotated[int, AT_LEAST_ONE] = 10
    foot_condim: Condim = 3
    # MuJoCo's defaults, on every robot geom: (dmin, dmax, width, midpoint, power), checked by check_solimp
    solimp: Annotated[tuple[float, ...], Checked("check_solimp")] = (0.9, 0.95, 0.001, 0.5, 2.0)
    # (timeconst s, damping ratio) > 0, or MuJoCo's direct form (-stiffness, -damping) < 0
    solref: Annotated[tuple[float, float], Checked("check_solref")] = (0.02, 1.0)
    foot_friction: Annotated[tuple[float, float, float], NON_NEGATIVE] = (0.8, 0.02, 0.01)
    body_friction: Annotated[tuple[float, float, float], NON_NEGATIVE] = (0.6, 0.005, 0.0001)


def check_solimp(solimp: tuple[float, ...]) -> None:
    """One line unless ``solimp`` is MuJoCo's (dmin, dmax, width, midpoint, power) with 0 < dmin <= dmax < 1,
    width > 0, 0 < midpoint < 1 and power >= 1 (the ranges of MuJoCo's docs, "solimp")."""
    ok = len(solimp) == 5 and all(math.isfinite(v) for v in solimp)
    if ok:
        dmin, dmax, width, mid, power = solimp
        ok = 0 < dmin <= dmax < 1 and width > 0 and 0 < mid < 1 and power >= 1
    if not ok:
        raise UserInputError(f"env.sim.solimp must be (dmin, dmax, width, midpoint, power) with 0 < dmin <= dmax < 1, "
                             f"width > 0, 0 < midpoint < 1, power >= 1; got {list(solimp)}")


def check_solref(solref: tuple[float, float]) -> None:
    """One line unless ``solref`` is (timeconst, dampratio) with both > 0 or MuJoCo's direct form with both < 0."""
    if not (len(solref) == 2 and all(math.isfinite(v) for v in solref)
            and (min(solref) > 0 or max(solref) < 0)):
        raise UserInputError(f"env.sim.solref must be (timeconst s, damping ratio) both > 0, or (-stiffness, "
                             f"-damping) both < 0; got {list(solref)}")


def prepare_spec(spec: mujoco.MjSpec, options: ContactOptions) -> dict[str, float]:
    """Modify ``spec`` in place for training (see module doc); return the torque limit per joint."""
    limits = _torque_limits(spec)
    _strip_visuals(spec)
    for act in list(spec.actuators):
        spec.delete(act)
    for key in list(spec.keys):
        spec.delete(key)
    for sensor in list(spec.sensors):
        spec.delete(sensor)
    for name in C.JOINT_NAMES:
        lim = limits[name]
        spec.add_actuator(name=f"{name}_motor", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          ctrlrange=[-lim, lim], ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                          gear=[1, 0, 0, 0, 0, 0])
    for geom in spec.geoms:
        geom.contype = ROBOT_GROUP_CONTYPE
        geom.conaffinity = TERRAIN_CONTYPE
        geom.solimp, geom.solref = list(options.solimp), list(options.solref)
        geom.margin = geom.gap = 0.0
        geom.condim = 3
        geom.friction = list(options.body_friction)
    for leg in C.LEGS:
        foot = _find_foot_geom(spec, leg)
        foot.name = f"{leg}_foot"
        foot.priority = 1
        foot.condim = options.foot_condim
        foot.friction = list(options.foot_friction)
        old = spec.site(f"{leg}_foot_site")
        if old is not None:
            spec.delete(old)
        foot.parent.add_site(name=f"{leg}_foot_site", pos=foot.pos, size=[0.01, 0, 0])
    _add_sensors(spec)
    opt = spec.option
    opt.timestep = options.timestep
    opt.cone = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}[options.cone]
    opt.impratio = options.impratio
    opt.iterations = options.iterations
    opt.ls_iterations = options.ls_iterations
    spec.memory = 4 * 1024 * 1024
    return limits


def _contact_sensor(spec: mujoco.MjSpec, name: str, objtype, objname: str, data: int, reduce: int) -> None:
    s = spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=objtype, objname=objname)
    # intprm = [data bits, reduce, num]; data bits: 1 found, 2 force (see mjtConDataField).
    s.intprm[0] = data
    s.intprm[1] = reduce
    s.intprm[2] = 1


def _add_sensors(spec: mujoco.MjSpec) -> None:
    FOUND, FORCE = 1, 2
    NETFORCE = 3
    geom, body, site = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_SITE
    for leg in C.LEGS:
        _contact_sensor(spec, f"{leg}_foot_contact", geom, f"{leg}_foot", FOUND | FORCE, NETFORCE)
    _contact_sensor(spec, "base_contact", body, C.BASE_BODY, FORCE, NETFORCE)
    for b in C.THIGH_BODIES:
        _contact_sensor(spec, f"{b}_contact", body, b, FORCE, NETFORCE)
    for leg, b in zip(C.LEGS, C.CALF_BODIES):
        for i, g in enumerate(g for g in spec.body(b).geoms if g.name != f"{leg}_foot"):
            if not g.name:
                g.name = f"{b}_collision_{i}"
            _contact_sensor(spec, f"calf_geom:{g.name}", geom, g.name, FORCE, NETFORCE)
    for leg in C.LEGS:
        spec.add_sensor(name=f"{leg}_foot_pos", type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=site,
                        objname=f"{leg}_foot_site")
        spec.add_sensor(name=f"{leg}_foot_vel", type=mujoco.mjtSensor.mjSENS_FRAMELINVEL, objtype=site,
                        objname=f"{leg}_foot_site")
        spec.add_sensor(name=f"{leg}_foot_angvel", type=mujoco.mjtSensor.mjSENS_FRAMEANGVEL, objtype=site,
                        objname=f"{leg}_foot_site")


@dataclass
class RobotIndex:
    """Where the env finds each quantity in a compiled model, all in the project's joint/leg order."""

    joint_qpos: np.ndarray  # (12,) qpos addresses
    joint_dof: np.ndarray  # (12,) dof addresses
    torque_limit: np.ndarray  # (12,) N m
    joint_range: np.ndarray  # (12, 2) rad
    base_body: int
    foot_geoms: np.ndarray  # (4,)
    foot_contact: np.ndarray  # (4, 4) sensordata addresses: found, fx, fy, fz
    base_contact: np.ndarray  # (3,) net contact force on the base
    thigh_contact: np.ndarray  # (4, 3) net contact force per thigh
    collision_contact: np.ndarray  # (B, 3) penalized bodies: thighs, then calf geoms other than feet
    foot_pos: np.ndarray  # (4, 3)
    foot_vel: np.ndarray  # (4, 3) linear velocity of the foot sphere's centre, world frame
    foot_angvel: np.ndarray  # (4, 3) angular velocity of the foot (its calf), world frame
    mass: float


def _sensor_slice(model: mujoco.MjModel, name: str) -> np.ndarray:
    s = model.sensor(name)
    return np.arange(s.adr[0], s.adr[0] + s.dim[0])


def index_model(model: mujoco.MjModel, limits: dict[str, float]) -> RobotIndex:
    """Build the RobotIndex of a model prepared by ``prepare_spec``."""
    names = [model.sensor(i).name for i in range(model.nsensor)]
    thigh = np.stack([_sensor_slice(model, f"{b}_contact") for b in C.THIGH_BODIES])
    calf = [_sensor_slice(model, n) for n in names if n.startswith("calf_geom:")]
    return RobotIndex(
        joint_qpos=np.array([model.joint(n).qposadr[0] for n in C.JOINT_NAMES]),
        joint_dof=np.array([model.joint(n).dofadr[0] for n in C.JOINT_NAMES]),
        torque_limit=np.array([limits[n] for n in C.JOINT_NAMES]),
        joint_range=np.array([model.joint(n).range for n in C.JOINT_NAMES]),
        base_body=model.body(C.BASE_BODY).id,
        foot_geoms=np.array([model.geom(f"{leg}_foot").id for leg in C.LEGS]),
        foot_contact=np.stack([_sensor_slice(model, f"{leg}_foot_contact") for leg in C.LEGS]),
        base_contact=_sensor_slice(model, "base_contact"),
        thigh_contact=thigh,
        collision_contact=np.concatenate([thigh, np.stack(calf)]) if calf else thigh,
        foot_pos=np.stack([_sensor_slice(model, f"{leg}_foot_pos") for leg in C.LEGS]),
        foot_vel=np.stack([_sensor_slice(model, f"{leg}_foot_vel") for leg in C.LEGS]),
        foot_angvel=np.stack([_sensor_slice(model, f"{leg}_foot_angvel") for leg in C.LEGS]),
        mass=float(model.body_subtreemass[model.body(C.BASE_BODY).id]),
    )
