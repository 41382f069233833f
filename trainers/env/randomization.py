"""Domain randomization per the paper's table, drawn per env at every reset.

- COM displacement: the base body's COM (body_ipos) moves by U(lo, hi) on each axis;
- motor strength: actuator output times U(0.9, 1.1) per joint;
- motor offset: the actuator sees e = q_des - q + U(-0.02, 0.02) per joint (an encoder zero error);
- friction: the foot material's sliding friction U(0.05, 4.5);
- restitution e ~ U(0, 0.4): the foot material's coefficient of restitution;
- how a foot material meets the ground (``material_combine``): the paper's Isaac Gym combines the two
  materials of a contact by PhysX's default rule, the average (PxCombineMode::eAVERAGE), with the terrain's
  own material (legged_gym: friction 1, restitution 0): mu = (mu_foot + 1) / 2 in [0.525, 2.75] and
  e = e_foot / 2 in [0, 0.2] ("average", the default); "foot" takes the draw as the contact's coefficient
  (mu in [0.05, 4.5], e in [0, 0.4]). PhysX also applies restitution only to impacts faster than
  legged_gym's bounce_threshold_velocity (0.5 m/s); MuJoCo's contacts have no such threshold.
- the contact's friction is written to the feet (they have contact priority, so theirs is used); its
  restitution e sets the feet's contact damping ratio (solref[1], time constant 0.02 s) to the zeta whose
  bounce has coefficient of restitution e. MuJoCo's unilateral soft contact does not
  follow the linear spring-damper formula e = exp(-zeta pi / sqrt(1 - zeta^2)) (it bounces higher, and
  depends on the timestep), so e(zeta) is measured once per timestep by dropping a foot-sized sphere
  (``restitution_curve``) and inverted by interpolation.
Fields are written into the physics backend's per-simulation model tensors (its own memory: MuJoCo C's on the
CPU, warp's on its device); other envs are untouched.
``scale`` (the randomization curriculum, trainers/env/curriculum.py) shrinks every range about its
nominal value (COM 0, strength 1, offset 0, the MJCF's foot friction, restitution 0) for later draws.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import torch
from torch import Tensor

from trainers.env.config import RandomizationConfig
from trainers.env.curriculum import scaled_range
from trainers.env.sharded_batch import ShardedBatch
from trainers.robot.model import RobotIndex

SOLREF_TIMECONST = 0.02  # s, MuJoCo's default contact time constant


DAMPRATIO_GRID = np.round(np.arange(0.30, 1.0001, 0.05), 2)


def measure_restitution(dampratio: float, timestep: float, drop_height: float = 0.3) -> float:
    """Bounce ratio v_out / v_in of a 22 mm, 1 kg sphere dropped on a plane with solref (0.02, dampratio)."""
    xml = f"""<mujoco><option timestep="{timestep}"/><worldbody><geom type="plane" size="0 0 1"/>
      <body pos="0 0 {drop_height}"><freejoint/>
      <geom type="sphere" size="0.022" mass="1" priority="1" solref="{SOLREF_TIMECONST} {dampratio}"/></body>
      </worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    v_in, touching = 0.0, False
    for _ in range(int(2.0 / timestep)):
        v = d.qvel[2]
        mujoco.mj_step(m, d)
        if d.ncon > 0 and not touching:
            touching, v_in = True, -v
        elif touching and d.ncon == 0:
            return float(d.qvel[2] / v_in)
    return 0.0


@functools.lru_cache(maxsize=8)
def restitution_curve(timestep: float) -> tuple[np.ndarray, np.ndarray]:
    """(dampratio grid, measured restitution), restitution made non-increasing in dampratio."""
    e = np.array([measure_restitution(z, timestep) for z in DAMPRATIO_GRID])
    return DAMPRATIO_GRID, np.minimum.accumulate(np.clip(e, 0.0, None))


def restitution_to_dampratio(e: np.ndarray, timestep: float) -> np.ndarray:
    """Damping ratio whose measured bounce at ``timestep`` has restitution e (clamped to the curve's range)."""
    zeta, e_curve = restitution_curve(timestep)
    # np.interp needs increasing x: walk the curve from high dampratio (low e) to low dampratio (high e),
    # keeping of a plateau (e = 0 for every zeta above ~0.8) its first point, critical damping
    x, y = e_curve[::-1], zeta[::-1]
    keep = np.r_[True, np.diff(x) > 0]
    return np.interp(e, x[keep], y[keep])


class DomainRandomizer:
    """Per-env draws (tensors on ``device``, read by the env's math) and their application to the physics
    backend's per-simulation model tensors. Draws come from the env's numpy generator."""

    def __init__(self, cfg: RandomizationConfig, sim: ShardedBatch, index: RobotIndex,
                 num_envs: int, rng: np.random.Generator, timestep: float, device: str | torch.device = "cpu"):
        self.cfg, self.index, self.rng, self.timestep = cfg, index, rng, timestep
        f64 = dict(dtype=torch.float64, device=device)
        self.com_displacement = torch.zeros((num_envs, 3), **f64)
        self.motor_strength = torch.ones((num_envs, 12), **f64)
        self.motor_offset = torch.zeros((num_envs, 12), **f64)
        self.sim = sim
        self._ipos = sim.expand("body_ipos")  # per shard (n_k, nbody, 3)
        self._friction = sim.expand("geom_friction")
        self._solref = sim.expand("geom_solref")
        self._ipos0 = self._ipos[0][0, index.base_body].clone()
        self._feet = torch.as_tensor(index.foot_geoms, device=self._ipos[0].device)
        self.friction = torch.full((num_envs,), float(self._friction[0][0, index.foot_geoms[0], 0]), **f64)
        self.restitution = torch.zeros(num_envs, **f64)
        self.nominal = {"com_displacement": 0.0, "motor_strength": 1.0, "motor_offset": 0.0,
                        "friction": float(self.friction[0]), "restitution": 0.0}
        self.scale = 1.0  # share of each range's extent about its nominal value used by draw()

    def range(self, name: str) -> tuple[float, float]:
        """The range ``name`` draws from at the current scale."""
        return scaled_range(getattr(self.cfg, name), self.nominal[name], self.scale)

    def draw(self, ids: np.ndarray) -> None:
        """New parameters for envs ``ids`` (host indices), written into the batch's model."""
        if not self.cfg.enabled or len(ids) == 0:
            return
        n, rng, r = len(ids), self.rng, self.range
        draws = {"com_displacement": rng.uniform(*r("com_displacement"), size=(n, 3)),
                 "motor_strength": rng.uniform(*r("motor_strength"), size=(n, 12)),
                 "motor_offset": rng.uniform(*r("motor_offset"), size=(n, 12)),
                 "friction": rng.uniform(*r("friction"), size=n),
                 "restitution": rng.uniform(*r("restitution"), size=n)}
        rows = torch.as_tensor(ids, device=self.friction.device)
        for name, value in draws.items():
            getattr(self, name)[rows] = torch.as_tensor(value, device=rows.device)
        mu, e = self.contact_coefficients(rows)
        zeta = torch.as_tensor(restitution_to_dampratio(e.cpu().numpy(), self.timestep))  # per env, (n,)
        feet, base = self._feet, self.index.base_body
        for k, local, sel in self.sim.split(ids):
            ipos, friction, solref = self._ipos[k], self._friction[k], self._solref[k]
            at = torch.as_tensor(local, device=ipos.device)
            pick = torch.as_tensor(sel)
            ipos[at, base] = (self._ipos0 + self.com_displacement[rows[pick]].to(ipos.device)).to(ipos.dtype)
            mesh = (at[:, None], feet[None, :])  # (len, 4): the feet of these envs
            friction[mesh + (0,)] = mu[pick].to(friction)[:, None]
            solref[mesh + (0,)] = SOLREF_TIMECONST
            solref[mesh + (1,)] = zeta[pick].to(solref)[:, None]

    def contact_coefficients(self, ids) -> tuple[Tensor, Tensor]:
        """(friction, restitution) of envs ``ids``' foot-ground contacts from their foot materials (module doc)."""
        c = self.cfg
        if c.material_combine == "average":  # PhysX eAVERAGE: (a + b) / 2
            return (self.friction[ids] + c.ground_friction) / 2, (self.restitution[ids] + c.ground_restitution) / 2
        return self.friction[ids], self.restitution[ids]
