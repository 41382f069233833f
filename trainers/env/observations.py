"""Observation layouts: every dimension of o_t (policy), s_hat_t (privileged) and the critic input, in one place.

o_t (``policy`` group, 42 dims, with noise):
    [0:12)   q - q_default            rad x obs_scales.dof_pos   noise U(+-0.01 rad)
    [12:24)  dq                       rad/s x obs_scales.dof_vel noise U(+-1.5 rad/s)
    [24:27)  projected gravity g      unit vector, base frame    noise U(+-0.05)
    [27:39)  a_{t-1}                  previous action
    [39:41)  v_cmd (vx, vy)           m/s x obs_scales.lin_vel
    [41:42)  w_cmd (wz)               rad/s x obs_scales.ang_vel
s_hat_t (``privileged`` group, 79 dims, no noise), per the paper's privileged table:
    [0:3)    base linear velocity     base frame, m/s x obs_scales.lin_vel
    [3:6)    base angular velocity    base frame, rad/s x obs_scales.ang_vel
    [6:9)    COM displacement         m (randomized)
    [9:13)   foot contact states      0/1, FL FR RL RR
    [13:25)  foot contact forces      ground reaction on each foot, world frame, N / (m g)
    [25:29)  contact force magnitudes N / (m g)
    [29:30)  surface friction         foot sliding friction
    [30:31)  restitution              coefficient of restitution
    [31:67)  terrain height around feet: foot z - terrain height at a 3x3 grid (+-0.1 m) around each
             foot, m, clipped to [-1, 1]; feet in order FL FR RL RR, grid row-major (x, then y)
    [67:79)  motor strength           x nominal, per joint
critic (``critic`` group, 121 dims) = [o_t without noise, s_hat_t].
tau_applied (12): mean torque applied over the previous policy step, N m, joint order; a training label
(the ID head's target tau_a), never a network input.
"""

from __future__ import annotations

POLICY_LAYOUT: tuple[tuple[str, int], ...] = (
    ("dof_pos", 12), ("dof_vel", 12), ("projected_gravity", 3), ("last_action", 12),
    ("lin_vel_command", 2), ("ang_vel_command", 1),
)
PRIVILEGED_LAYOUT: tuple[tuple[str, int], ...] = (
    ("base_lin_vel", 3), ("base_ang_vel", 3), ("com_displacement", 3), ("foot_contact", 4),
    ("foot_contact_force", 12), ("foot_contact_force_norm", 4), ("friction", 1), ("restitution", 1),
    ("foot_terrain_height", 36), ("motor_strength", 12),
)
NUM_POLICY_OBS = sum(n for _, n in POLICY_LAYOUT)
NUM_PRIVILEGED_OBS = sum(n for _, n in PRIVILEGED_LAYOUT)
NUM_CRITIC_OBS = NUM_POLICY_OBS + NUM_PRIVILEGED_OBS


def layout_slices(layout: tuple[tuple[str, int], ...]) -> dict[str, slice]:
    """Name -> slice of each block of a layout."""
    out, start = {}, 0
    for name, n in layout:
        out[name] = slice(start, start + n)
        start += n
    return out


POLICY_SLICES = layout_slices(POLICY_LAYOUT)
PRIVILEGED_SLICES = layout_slices(PRIVILEGED_LAYOUT)
