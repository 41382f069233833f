"""Domain randomization per the paper's table, drawn per env at every reset.

- COM displacement: the base body's COM (body_ipos) moves by U(lo, hi) on each axis;
- motor strength: actuator output times U(0.9, 1.1) per joint;
- motor offset: the actuator sees e = q_des - q + U(-0.02, 0.02) per joint (an encoder zero error);
- friction: the feet's sliding friction U(0.05, 4.5) (feet have contact priority, so theirs is used);
- restitution e ~ U(0, 0.4): the feet's solref damping ratio zeta = -ln e / sqrt(pi^2 + ln^2 e)
  (a damped spring whose bounce has coefficient of restitution e; e = 0 gives zeta = 1, critical).
Fields are written into the Batch's per-simulation model arrays; other envs are untouched.
"""

from __future__ import annotations

import numpy as np

from trainers.env.config import RandomizationConfig
from trainers.env.sharded_batch import ShardedBatch
from trainers.robot.model import RobotIndex

SOLREF_TIMECONST = 0.02  # s, MuJoCo's default contact time constant


def restitution_to_dampratio(e: np.ndarray) -> np.ndarray:
    """Damping ratio zeta whose contact bounce has restitution e: e = exp(-zeta pi / sqrt(1 - zeta^2))."""
    e = np.clip(e, 1e-9, None)
    log_e = np.log(e)
    return np.where(e <= 1e-9, 1.0, -log_e / np.sqrt(np.pi ** 2 + log_e ** 2))


class DomainRandomizer:
    """Per-env draws and their application to the batch."""

    def __init__(self, cfg: RandomizationConfig, sim: ShardedBatch, index: RobotIndex,
                 num_envs: int, rng: np.random.Generator):
        self.cfg, self.index, self.rng = cfg, index, rng
        self.com_displacement = np.zeros((num_envs, 3))
        self.motor_strength = np.ones((num_envs, 12))
        self.motor_offset = np.zeros((num_envs, 12))
        self.friction = np.zeros(num_envs)
        self.restitution = np.zeros(num_envs)
        self.sim = sim
        self._ipos = sim.expand("body_ipos")  # per shard (n_k, nbody, 3)
        self._friction = sim.expand("geom_friction")
        self._solref = sim.expand("geom_solref")
        self._ipos0 = self._ipos[0][0, index.base_body].copy()
        self.friction[:] = self._friction[0][0, index.foot_geoms[0], 0]
        self.restitution[:] = 0.0

    def draw(self, ids: np.ndarray) -> None:
        """New parameters for envs ``ids``, written into the batch's model."""
        if not self.cfg.enabled or len(ids) == 0:
            return
        c, n, rng = self.cfg, len(ids), self.rng
        self.com_displacement[ids] = rng.uniform(*c.com_displacement, size=(n, 3))
        self.motor_strength[ids] = rng.uniform(*c.motor_strength, size=(n, 12))
        self.motor_offset[ids] = rng.uniform(*c.motor_offset, size=(n, 12))
        self.friction[ids] = rng.uniform(*c.friction, size=n)
        self.restitution[ids] = rng.uniform(*c.restitution, size=n)
        feet, base = self.index.foot_geoms, self.index.base_body
        for k, local, sel in self.sim.split(ids):
            g = ids[sel]
            self._ipos[k][local, base] = self._ipos0 + self.com_displacement[g]
            self._friction[k][np.ix_(local, feet, [0])] = self.friction[g, None, None]
            self._solref[k][np.ix_(local, feet, [0])] = SOLREF_TIMECONST
            self._solref[k][np.ix_(local, feet, [1])] = restitution_to_dampratio(self.restitution[g])[:, None, None]
