"""The GO2's left-right mirror (reflection of the world through the robot's sagittal plane, y -> -y) of
every observation group, the torque label and the actions, and rsl-rl's symmetry augmentation over it.

Under the reflection S = diag(1, -1, 1):
- polar vectors (velocities, gravity, forces, COM offsets) flip their y component;
- axial vectors (angular velocities) keep y and flip x and z: S w x S = det(S) S w = (-w_x, w_y, -w_z);
- legs swap FL <-> FR and RL <-> RR; a hip (abduction, axis x) angle, velocity, torque or action flips
  sign, thigh and calf (axis y) keep theirs. The default pose is mirror-symmetric (hip +0.1 left /
  -0.1 right), so q - q_default mirrors like q;
- the terrain-height grid around a foot (3 x 3, row-major over x then y, world axes) reverses its y index;
- yaw-rate commands flip, vy commands flip, vx commands stay.
Each group's mirror is a signed permutation x -> sign * x[perm], an involution (mirror(mirror(x)) = x,
tests/test_symmetry.py). The GO2 model is mirror-symmetric but for its base inertia's ~1e-3 tilt
(go2.xml's principal-axis quaternion): with that tilt removed a mirrored state steps to exactly the
mirrored next state (PD actuator). The shipped actuator net is not exactly odd, and a hip's input
flips sign under the mirror: on steady histories (e in +-0.3 rad, dq in +-5 rad/s, measured)
|tau(x) + tau(-x)| is 0.08 N m on average (p99 0.38) against a mean |tau| of 3.1 N m. With go2.xml
as shipped, 15 steps drift by at most 6e-5 (policy observations), 2.7e-4 (privileged) and 9.6e-4 N m
(torques).
"""

from __future__ import annotations

import numpy as np
import torch

from trainers.env import observations as L
from trainers.rsl_adapter import TensorDict
from trainers.robot import constants as C

LEG_MIRROR = {"FL": "FR", "FR": "FL", "RL": "RR", "RR": "RL"}
GRID_SIDE = 3  # terrain-height samples per axis around each foot (config.TerrainConfig.foot_height_grid)


class SignedPermutation:
    """x -> sign * x[..., perm] over the last axis."""

    def __init__(self, perm: np.ndarray, sign: np.ndarray):
        self.perm = np.asarray(perm, dtype=np.int64)
        self.sign = np.asarray(sign, dtype=np.float64)
        if sorted(self.perm.tolist()) != list(range(len(self.perm))):
            raise ValueError("a mirror must permute its dimensions")
        self._perm_t = torch.from_numpy(self.perm)
        self._sign_t = torch.from_numpy(self.sign).float()

    def __len__(self) -> int:
        return len(self.perm)

    def __call__(self, x):
        if isinstance(x, torch.Tensor):
            return x[..., self._perm_t.to(x.device)] * self._sign_t.to(x.device, x.dtype)
        return x[..., self.perm] * self.sign


def _leg_index(leg: str) -> int:
    return C.LEGS.index(LEG_MIRROR[leg])


def _joints() -> tuple[np.ndarray, np.ndarray]:
    """12 joint-ordered values (FL FR RL RR x hip thigh calf): legs swap, hips flip sign."""
    perm, sign = [], []
    for leg in C.LEGS:
        for p, part in enumerate(C.PARTS):
            perm.append(_leg_index(leg) * len(C.PARTS) + p)
            sign.append(-1.0 if part == "hip" else 1.0)
    return np.array(perm), np.array(sign)


def _per_foot(width: int, inner: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Feet swap; each foot's block of ``width`` values is mirrored by ``inner``."""
    perm, sign = [], []
    for leg in C.LEGS:
        base = _leg_index(leg) * width
        perm += [base + i for i in inner[0]]
        sign += list(inner[1])
    return np.array(perm), np.array(sign)


JOINTS = _joints()
POLAR = (np.arange(3), np.array([1.0, -1.0, 1.0]))
AXIAL = (np.arange(3), np.array([-1.0, 1.0, -1.0]))
SCALAR = (np.arange(1), np.ones(1))
_grid_perm = np.array([ix * GRID_SIDE + (GRID_SIDE - 1 - iy) for ix in range(GRID_SIDE) for iy in range(GRID_SIDE)])
GRID = (_grid_perm, np.ones(GRID_SIDE * GRID_SIDE))

BLOCKS: dict[str, tuple[np.ndarray, np.ndarray]] = {
    "dof_pos": JOINTS, "dof_vel": JOINTS, "last_action": JOINTS, "motor_strength": (JOINTS[0], np.ones(12)),
    "projected_gravity": POLAR, "base_lin_vel": POLAR, "com_displacement": POLAR, "base_ang_vel": AXIAL,
    "lin_vel_command": (np.arange(2), np.array([1.0, -1.0])), "ang_vel_command": (np.arange(1), -np.ones(1)),
    "foot_contact": _per_foot(1, SCALAR), "foot_contact_force_norm": _per_foot(1, SCALAR),
    "foot_contact_force": _per_foot(3, POLAR), "foot_terrain_height": _per_foot(GRID_SIDE ** 2, GRID),
    "friction": SCALAR, "restitution": SCALAR,
}


def layout_mirror(layout: tuple[tuple[str, int], ...]) -> SignedPermutation:
    """The mirror of a whole observation layout, block by block."""
    perm, sign, start = [], [], 0
    for name, n in layout:
        p, s = BLOCKS[name]
        if len(p) != n:
            raise ValueError(f"mirror of block {name!r} has {len(p)} dims, the layout {n}")
        perm.append(start + p)
        sign.append(s)
        start += n
    return SignedPermutation(np.concatenate(perm), np.concatenate(sign))


JOINT_MIRROR = SignedPermutation(*JOINTS)  # actions and the torque label tau_a
POLICY_MIRROR = layout_mirror(L.POLICY_LAYOUT)
PRIVILEGED_MIRROR = layout_mirror(L.PRIVILEGED_LAYOUT)
CRITIC_MIRROR = layout_mirror(L.POLICY_LAYOUT + L.PRIVILEGED_LAYOUT)
GROUP_MIRRORS = {"policy": POLICY_MIRROR, "privileged": PRIVILEGED_MIRROR, "critic": CRITIC_MIRROR,
                 "tau_applied": JOINT_MIRROR}


def mirror_observations(obs: TensorDict) -> TensorDict:
    """Every group of an observation TensorDict (policy, privileged, critic, tau_applied) mirrored."""
    unknown = [g for g in obs.keys() if g not in GROUP_MIRRORS]
    if unknown:
        raise KeyError(f"no mirror for observation group(s) {unknown}")
    return TensorDict({g: GROUP_MIRRORS[g](obs[g]) for g in obs.keys()}, batch_size=obs.batch_size)


def augment_with_mirror(env=None, obs: TensorDict | None = None, actions: torch.Tensor | None = None):
    """rsl-rl's ``data_augmentation_func``: (obs, actions) -> ([obs; mirror(obs)], [a; mirror(a)]),
    each twice the batch (B, ...) -> (2B, ...); None stays None. ``env`` is unused (the layouts are fixed)."""
    out_obs = None
    if obs is not None:
        out_obs = torch.cat([obs, mirror_observations(obs)], dim=0)
    out_actions = None if actions is None else torch.cat([actions, JOINT_MIRROR(actions)], dim=0)
    return out_obs, out_actions


def mirror_mujoco_state(qpos: np.ndarray, qvel: np.ndarray, joint_qpos: np.ndarray,
                        joint_dof: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A GO2 MuJoCo state (N, nq), (N, nv) reflected through the world's xz plane: base position y -> -y,
    orientation R -> S R S (quaternion (w, x, y, z) -> (w, -x, y, -z)), base linear velocity (world) y -> -y,
    base angular velocity (body frame) -> (-w_x, w_y, -w_z), joints by ``JOINT_MIRROR``."""
    qp, qv = qpos.copy(), qvel.copy()
    qp[:, 1] *= -1.0
    qp[:, 4] *= -1.0
    qp[:, 6] *= -1.0
    qv[:, 1] *= -1.0
    qv[:, 3] *= -1.0
    qv[:, 5] *= -1.0
    qp[:, joint_qpos] = JOINT_MIRROR(qpos[:, joint_qpos])
    qv[:, joint_dof] = JOINT_MIRROR(qvel[:, joint_dof])
    return qp, qv
