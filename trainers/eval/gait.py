"""Gait figures from contact sensors: is the policy stepping, or skating on soft contacts?

Per foot: contact fraction (share of steps its contact sensor fires), horizontal speed while in
contact (m/s) in two forms, swing height (mean clearance of the foot sphere's bottom above the terrain
while in the air, m); falls (episodes ended by a base/thigh contact or a flip, per env-minute).

- stance speed: the foot sphere's centre. It also moves when a foot rolls without slipping
  (|v| = |omega| r for the calf's angular velocity omega and foot radius r); on the policies trained
  so far it read 4-19% above the slip (BENCHMARKS.md, "Training");
- stance slip: the velocity of the sphere's lowest point, where it touches (locally level) ground,
  v_p = v_c + omega x (-r z) = (v_x - r omega_y, v_y + r omega_x): zero when the foot rolls, the
  foot's sliding speed when it skates.

Contact samples split into transitions (a touchdown: in contact now, not one step before; a lift-off: in
contact now, not one step after) and mid-stance (the rest), each with its mean slip: is the slip a skating
stance or feet landing and leaving with horizontal speed? Across an env's reset neither is known: the first
step of a new episode is no touchdown, and the old episode's last contact sample is no lift-off.

A run "trots" when every foot lifts (contact fraction < 0.95) and the stance slip is <= 0.15 m/s: the
project's criterion (issue "Teachers that walk"), which does not look at the order of footfalls. Beside it,
the footfall pattern: per robot the Pearson correlation of two feet's contact signals over the rollout,
averaged over robots and over the two pairs of a group (``PAIRS``: diagonal FL+RR / FR+RL, lateral FL+FR /
RL+RR, ipsilateral FL+RL / FR+RR; +1 in phase, -1 in antiphase), and ``footfall_pattern`` naming it: "trot"
when the diagonal pairs are in phase (>= 0.5) and the other groups not (<= 0), "pace" (ipsilateral),
"bound" (lateral), "pronk" (all three >= 0.5), else "mixed". The paper's gait is the trot (``PAPER_GAIT``): the
walk-check reports the pattern beside its verdict, whose "trots" (every foot lifts, little slip) does not look at
the order of the feet.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from trainers.env.rewards import contact_point_slip
from trainers.host import to_host
from trainers.robot import constants as C

TROT_MAX_STANCE_SLIP = 0.15  # m/s, contact-point speed of a foot in contact
LIFT_MAX_CONTACT_FRACTION = 0.95
IN_PHASE, NOT_IN_PHASE = 0.5, 0.0  # contact correlation thresholds of ``footfall_pattern``
_LEG = {leg: i for i, leg in enumerate(C.LEGS)}
PAIRS = {"diagonal": (("FL", "RR"), ("FR", "RL")), "lateral": (("FL", "FR"), ("RL", "RR")),
         "ipsilateral": (("FL", "RL"), ("FR", "RR"))}
PATTERN_OF_GROUP = {"diagonal": "trot", "ipsilateral": "pace", "lateral": "bound"}


def pair_correlations(n: np.ndarray, s: np.ndarray, ss: np.ndarray) -> dict[str, float]:
    """Contact correlation per pair group (module doc) from per-robot sums over n steps: s (R, 4) = sum of
    c_i, ss (R, 4, 4) = sum of c_i c_j. corr_ij = (ss_ij/n - m_i m_j) / sqrt(m_i (1 - m_i) m_j (1 - m_j)),
    m = s / n (c is 0/1, so its variance is m (1 - m)); robots where a foot of the pair never or always
    touches are left out; nan when no robot is left."""
    n = np.maximum(np.asarray(n, dtype=float), 1.0)[:, None]
    m = s / n
    var = m * (1 - m)
    out = {}
    for group, pairs in PAIRS.items():
        values = []
        for a, b in pairs:
            i, j = _LEG[a], _LEG[b]
            ok = (var[:, i] > 1e-12) & (var[:, j] > 1e-12)
            cov = ss[:, i, j] / n[:, 0] - m[:, i] * m[:, j]
            values.append(cov[ok] / np.sqrt(var[ok, i] * var[ok, j]))
        joined = np.concatenate(values)
        out[group] = float(joined.mean()) if len(joined) else float("nan")
    return out


def footfall_pattern(corr: dict[str, float]) -> str:
    """The pattern the pair groups' correlations make (module doc)."""
    if any(np.isnan(v) for v in corr.values()):
        return "standing"
    if min(corr.values()) >= IN_PHASE:
        return "pronk"
    return next((PATTERN_OF_GROUP[g] for g in PATTERN_OF_GROUP
                 if corr[g] >= IN_PHASE and all(v <= NOT_IN_PHASE for k, v in corr.items() if k != g)), "mixed")


PAPER_GAIT = "trot"  # the paper's robot trots: the footfall pattern a teacher must show to walk as it does


def footfalls_of(summary: dict[str, float]) -> str:
    """The footfall pattern (``footfall_pattern``) of a gait summary's contact correlations ("standing" without
    them)."""
    keys = {g: f"{g}_contact_corr" for g in PAIRS}
    if not all(k in summary for k in keys.values()):
        return "standing"
    return footfall_pattern({g: float(summary[k]) for g, k in keys.items()})


def describe_footfalls(summary: dict[str, float]) -> str:
    """'footfalls trot (diagonal +0.85, lateral -0.80, ipsilateral -0.78)' from a GaitMeter summary."""
    corr = {g: summary.get(f"{g}_contact_corr", float("nan")) for g in PAIRS}
    return (f"footfalls {footfall_pattern(corr)} (" + ", ".join(f"{g} {v:+.2f}" for g, v in corr.items()) + ")")


def contact_sums(contacts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n, s, ss) of ``pair_correlations`` for one robot's contact series (T, 4) bool."""
    c = np.asarray(contacts, dtype=float)
    return np.array([len(c)]), c.sum(0)[None], np.einsum("ti,tj->ij", c, c)[None]


EARLY_FALL_S = 2.0  # a fall this soon after a spawn is a start-up fall (the students issue's question)


class FallClock:
    """When each robot fell: the seconds since its episode began (its spawn, or its reset after a fall), per fall."""

    def __init__(self, num_envs: int) -> None:
        self.age = np.zeros(num_envs, dtype=np.int64)  # policy steps lived in the current episode
        self.fall_steps: list[int] = []

    def update(self, terminated: np.ndarray, reset: np.ndarray) -> None:
        """One policy step: ``terminated`` (N,) the falls it ended, ``reset`` (N,) every episode it ended."""
        self.age += 1
        self.fall_steps += self.age[np.asarray(terminated, bool)].tolist()
        self.age[np.asarray(reset, bool)] = 0

    def summary(self, dt: float) -> dict[str, float]:
        """The falls' median time since spawn [s] (nan without falls) and how many came in the first ``EARLY_FALL_S``."""
        seconds = np.asarray(self.fall_steps, float) * dt
        return {"falls_median_s": float(np.median(seconds)) if len(seconds) else float("nan"),
                "falls_first_2s": float((seconds <= EARLY_FALL_S).sum())}

    def seconds(self, dt: float) -> list[float]:
        return [k * dt for k in self.fall_steps]


@dataclass
class GaitMeter:
    num_envs: int
    steps: int = 0
    contact_steps: np.ndarray = field(default_factory=lambda: np.zeros(4))
    stance_speed_sum: np.ndarray = field(default_factory=lambda: np.zeros(4))
    stance_slip_sum: np.ndarray = field(default_factory=lambda: np.zeros(4))
    swing_height_sum: np.ndarray = field(default_factory=lambda: np.zeros(4))
    falls: int = 0
    transition_steps: np.ndarray = field(default_factory=lambda: np.zeros(4))
    transition_slip_sum: np.ndarray = field(default_factory=lambda: np.zeros(4))
    _prev: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # last step's (contact, slip, touchdown)
    # per robot over the ``steps`` updates: sum of c_i (num_envs, 4), sum of c_i c_j (num_envs, 4, 4)
    robot_contact_sum: np.ndarray = field(init=False)
    robot_pair_sum: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.robot_contact_sum = np.zeros((self.num_envs, 4))
        self.robot_pair_sum = np.zeros((self.num_envs, 4, 4))
        self.clock = FallClock(self.num_envs)

    def update(self, env, terminated: np.ndarray, reset: np.ndarray | None = None) -> None:
        """Add one policy step of ``env`` (a GO2Env) and its (N,) non-time-out terminations; ``reset`` (N,):
        the envs this step ended (terminations and time-outs), whose state is now a new episode's."""
        sd, idx = to_host(env.sensordata), env.index
        contact = sd[:, idx.foot_contact[:, 0]] > 0  # (N, 4)
        pos = sd[:, idx.foot_pos]
        v, w = sd[:, idx.foot_vel], sd[:, idx.foot_angvel]  # (N, 4, 3) world frame
        speed = np.linalg.norm(v[..., :2], axis=2)
        radius = to_host(env.foot_radius)
        slip = to_host(contact_point_slip(*(torch.as_tensor(x) for x in (v, w, radius))))
        clearance = pos[..., 2] - radius - to_host(env.terrain.height_at(torch.as_tensor(pos[..., :2])))
        self.steps += 1
        self.contact_steps += contact.sum(0)
        self.stance_speed_sum += np.where(contact, speed, 0.0).sum(0)
        self.stance_slip_sum += np.where(contact, slip, 0.0).sum(0)
        self.swing_height_sum += np.where(contact, 0.0, clearance).sum(0)
        self.falls += int(terminated.sum())
        self.clock.update(terminated, terminated if reset is None else reset)
        c = contact.astype(float)
        self.robot_contact_sum += c
        self.robot_pair_sum += c[:, :, None] * c[:, None, :]
        fresh = np.zeros(contact.shape[0], bool) if reset is None else np.asarray(reset, bool)
        # a touchdown is contact now and not one step before in the same episode (step 0 and resets: unknown)
        touchdown = np.zeros_like(contact) if self._prev is None else contact & ~self._prev[0] & ~fresh[:, None]
        self.transition_steps += touchdown.sum(0)
        self.transition_slip_sum += np.where(touchdown, slip, 0.0).sum(0)
        if self._prev is not None:  # last step's contact samples that lifted off now and were not a touchdown
            prev_contact, prev_slip, prev_touchdown = self._prev
            lift_off = prev_contact & ~contact & ~prev_touchdown & ~fresh[:, None]
            self.transition_steps += lift_off.sum(0)
            self.transition_slip_sum += np.where(lift_off, prev_slip, 0.0).sum(0)
        self._prev = (contact, slip, touchdown)

    def summary(self, dt: float) -> dict[str, float]:
        samples = self.steps * self.num_envs
        contact = self.contact_steps / max(samples, 1)
        stance_speed = self.stance_speed_sum / np.maximum(self.contact_steps, 1)
        stance_slip = self.stance_slip_sum / np.maximum(self.contact_steps, 1)
        swing = self.swing_height_sum / np.maximum(samples - self.contact_steps, 1)
        out: dict[str, float] = {}
        for i, leg in enumerate(C.LEGS):
            out[f"{leg}_contact_fraction"] = float(contact[i])
            out[f"{leg}_stance_speed_m_s"] = float(stance_speed[i])
            out[f"{leg}_stance_slip_m_s"] = float(stance_slip[i])
            out[f"{leg}_swing_height_m"] = float(swing[i])
        in_contact = max(self.contact_steps.sum(), 1)
        out["stance_speed_m_s"] = float(self.stance_speed_sum.sum() / in_contact)
        out["stance_slip_m_s"] = total_slip = float(self.stance_slip_sum.sum() / in_contact)
        mid = in_contact - self.transition_steps.sum()
        out["transition_share"] = float(self.transition_steps.sum() / in_contact)
        out["transition_slip_m_s"] = float(self.transition_slip_sum.sum() / max(self.transition_steps.sum(), 1))
        out["mid_stance_slip_m_s"] = float((self.stance_slip_sum.sum() - self.transition_slip_sum.sum()) / max(mid, 1))
        out["falls"] = float(self.falls)  # the count behind the rate: a Poisson count (lab/evaluation/falls_rate.py)
        out["robot_minutes"] = minutes = samples * dt / 60.0
        out["falls_per_env_minute"] = self.falls / max(minutes, 1e-9)
        out.update(self.clock.summary(dt))  # when the falls came: seconds since spawn
        out["trots"] = float(bool((contact < LIFT_MAX_CONTACT_FRACTION).all() and total_slip <= TROT_MAX_STANCE_SLIP))
        steps = np.full(self.num_envs, self.steps)
        for group, value in pair_correlations(steps, self.robot_contact_sum, self.robot_pair_sum).items():
            out[f"{group}_contact_corr"] = value
        return out


def measure_gait(policy, env, steps: int, fall_seconds: list[float] | None = None) -> dict[str, float]:
    """The gait (``GaitMeter.summary``) of ``policy`` over ``steps`` policy steps of every env of ``env`` (a
    GO2Env), without assistance and under the full randomization ranges (the curricula's end state; every
    env starts afresh). Terminations other than time-outs count as falls; ``fall_seconds``, when given, gets each
    fall's time since its robot's spawn."""
    env.finish_curriculum()
    meter = GaitMeter(env.num_envs)
    obs = env.get_observations()
    with torch.inference_mode():
        for _ in range(steps):
            obs, _, dones, extras = env.step(policy(obs))
            terminated = to_host(dones & ~extras["time_outs"])
            meter.update(env, terminated, to_host(dones).astype(bool))
    if fall_seconds is not None:
        fall_seconds += meter.clock.seconds(env.dt)
    return meter.summary(env.dt)
