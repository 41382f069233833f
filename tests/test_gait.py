"""Gait figures: the contact-point slip of a rolling sphere (MuJoCo) and GaitMeter's bookkeeping."""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
import torch

from trainers.eval.gait import GaitMeter, contact_point_slip

BALL = """
<mujoco><option timestep="0.001" cone="elliptic"/>
  <worldbody><geom type="plane" size="5 5 .1" friction="1 0 0"/>
    <body pos="0 0 0.022"><freejoint/>
      <geom type="sphere" size="0.022" mass="0.1" friction="1 0 0" condim="3"/><site name="c"/></body>
  </worldbody>
  <sensor><framelinvel objtype="site" objname="c"/><frameangvel objtype="site" objname="c"/></sensor>
</mujoco>"""


def test_sliding_ball_ends_rolling_at_five_sevenths_with_zero_contact_point_slip():
    # a solid sphere launched at v0 without spin slides until it rolls at v = 5/7 v0 (angular momentum
    # about the contact point is conserved: m r v0 = (2/5 m r^2 + m r^2) v / r)
    m = mujoco.MjModel.from_xml_string(BALL)
    d = mujoco.MjData(m)
    d.qvel[0] = 1.0
    mujoco.mj_forward(m, d)
    v, w = d.sensordata[:3], d.sensordata[3:]
    assert float(contact_point_slip(torch.as_tensor(v), torch.as_tensor(w), 0.022)) == pytest.approx(1.0, abs=1e-6)  # no spin yet: slips at v0
    for _ in range(1000):
        mujoco.mj_step(m, d)
    v, w = d.sensordata[:3], d.sensordata[3:]
    assert np.linalg.norm(v[:2]) == pytest.approx(5 / 7, abs=0.01)  # the centre still moves...
    assert float(contact_point_slip(torch.as_tensor(v), torch.as_tensor(w), 0.022)) < 0.01  # ...the touching point does not


def _fake_env(contact, vel, angvel, z):
    """One env, four feet of radius 0.02 m over flat ground at height 0; sensordata laid out per foot."""
    sd = np.concatenate([contact.astype(float), z, vel.ravel(), angvel.ravel()])[None]
    feet = np.arange(4)
    idx = SimpleNamespace(foot_contact=feet[:, None], foot_pos=np.repeat((4 + feet)[:, None], 3, 1),  # x = y = z = z_i
                          foot_vel=8 + 3 * feet[:, None] + np.arange(3), foot_angvel=20 + 3 * feet[:, None] + np.arange(3),
                          foot_geoms=feet)
    terrain = SimpleNamespace(height_at=lambda xy: np.zeros(xy.shape[:-1]))
    return SimpleNamespace(sensordata=sd, index=idx, foot_radius=np.full(4, 0.02), terrain=terrain)


def test_gait_meter_counts_rolling_feet_as_trotting_and_skating_feet_not():
    meter = GaitMeter(num_envs=1)
    rolling_v, rolling_w = np.tile([0.2, 0.0, 0.0], (4, 1)), np.tile([0.0, 10.0, 0.0], (4, 1))  # 0.2 = 10 * 0.02
    # step 1: FL, RR in contact and rolling; FR, RL swing; every foot position component reads z = 0.07
    meter.update(_fake_env(np.array([1, 0, 0, 1]), rolling_v, rolling_w, np.full(4, 0.07)), np.zeros(1, bool))
    meter.update(_fake_env(np.array([0, 1, 1, 0]), rolling_v, rolling_w, np.full(4, 0.07)), np.zeros(1, bool))
    s = meter.summary(dt=0.02)
    assert s["FL_contact_fraction"] == 0.5 and s["stance_speed_m_s"] == pytest.approx(0.2)
    assert s["stance_slip_m_s"] == pytest.approx(0.0, abs=1e-12)
    assert s["FL_swing_height_m"] == pytest.approx(0.05)  # 0.07 - radius 0.02 - ground 0
    assert s["trots"] == 1.0
    skating = GaitMeter(num_envs=1)
    for contact in ([1, 0, 0, 1], [0, 1, 1, 0]):
        skating.update(_fake_env(np.array(contact), rolling_v, np.zeros((4, 3)), np.full(4, 0.07)), np.zeros(1, bool))
    s = skating.summary(dt=0.02)
    assert s["stance_slip_m_s"] == pytest.approx(0.2) and s["trots"] == 0.0


def test_gait_meter_splits_contact_slip_into_touchdown_lift_off_and_mid_stance():
    # FL's contact and slip (a skating foot without spin: slip = v_x) over 9 steps; the other feet swing
    contacts = [1, 1, 0, 1, 1, 1, 0, 1, 0]
    slips = [0.1, 0.2, 0.0, 0.5, 0.05, 0.3, 0.0, 0.6, 0.0]
    meter = GaitMeter(num_envs=1)
    for c, v in zip(contacts, slips):
        vel = np.zeros((4, 3))
        vel[0, 0] = v
        meter.update(_fake_env(np.array([c, 0, 0, 0]), vel, np.zeros((4, 3)), np.full(4, 0.07)), np.zeros(1, bool))
    s = meter.summary(dt=0.02)
    # step 0 is unknown (no step before it): mid-stance; lift-offs at 1 and 5, touchdowns at 3 and 7 (7 also
    # lifts off: counted once); mid-stance 0 and 4
    assert s["transition_share"] == pytest.approx(4 / 6)
    assert s["transition_slip_m_s"] == pytest.approx((0.2 + 0.5 + 0.3 + 0.6) / 4)
    assert s["mid_stance_slip_m_s"] == pytest.approx((0.1 + 0.05) / 2)
    assert s["stance_slip_m_s"] == pytest.approx(1.75 / 6)


def test_gait_meter_counts_no_touchdown_or_lift_off_across_a_reset():
    # FL over 7 steps (slip = v_x); resets at steps 1 and 3: step 1 starts a new episode with FL down, step 3
    # another with FL up; steps 4-5 are a real touchdown and lift-off
    steps = [(0, 0.0, False), (1, 0.1, True), (1, 0.2, False), (0, 0.0, True), (1, 0.3, False), (1, 0.4, False),
             (0, 0.0, False)]

    def run(with_resets: bool) -> dict:
        meter = GaitMeter(num_envs=1)
        for c, v, reset in steps:
            vel = np.zeros((4, 3))
            vel[0, 0] = v
            meter.update(_fake_env(np.array([c, 0, 0, 0]), vel, np.zeros((4, 3)), np.full(4, 0.07)),
                         np.zeros(1, bool), np.array([reset and with_resets]))
        return meter.summary(dt=0.02)

    s = run(with_resets=True)  # 1 and 2 straddle resets: mid-stance; 4 touches down, 5 lifts off
    assert s["transition_share"] == pytest.approx(2 / 4)
    assert s["transition_slip_m_s"] == pytest.approx((0.3 + 0.4) / 2)
    assert s["mid_stance_slip_m_s"] == pytest.approx((0.1 + 0.2) / 2)
    s = run(with_resets=False)  # read as one episode, all four contact samples are transitions
    assert s["transition_share"] == pytest.approx(1.0)
    assert s["transition_slip_m_s"] == pytest.approx((0.1 + 0.2 + 0.3 + 0.4) / 4)


def test_gait_meter_reads_the_footfall_pattern_from_contact_correlations():
    from trainers.eval.gait import describe_footfalls, footfall_pattern, pair_correlations

    still, spin = np.zeros((4, 3)), np.zeros((4, 3))
    meter = GaitMeter(num_envs=1)
    # three steps of FL+RR, one of FR+RL: diagonal pairs always agree, every other pair disagrees always
    for contact in ([1, 0, 0, 1], [1, 0, 0, 1], [1, 0, 0, 1], [0, 1, 1, 0]):
        meter.update(_fake_env(np.array(contact), still, spin, np.full(4, 0.05)), np.zeros(1, bool))
    s = meter.summary(dt=0.02)
    assert s["diagonal_contact_corr"] == pytest.approx(1.0) and s["lateral_contact_corr"] == pytest.approx(-1.0)
    assert s["ipsilateral_contact_corr"] == pytest.approx(-1.0)
    assert footfall_pattern({k: s[f"{k}_contact_corr"] for k in ("diagonal", "lateral", "ipsilateral")}) == "trot"
    # by hand, one robot over 4 steps: FL = (1, 1, 0, 0), RR = (1, 0, 1, 0): means 0.5, joint mean 0.25 -> corr 0;
    # FR = (1, 1, 0, 0) with FL: corr 1; RL = (0, 0, 1, 1): corr -1 with FL
    c = np.array([[1, 1, 0, 1], [1, 1, 0, 0], [0, 0, 1, 1], [0, 0, 1, 0]], float)  # columns FL, FR, RL, RR
    corr = pair_correlations(np.array([4]), c.sum(0)[None], (c.T @ c)[None])
    # diagonal: FL+RR 0, FR+RL -1 -> -0.5; lateral: FL+FR 1, RL+RR 0 -> 0.5; ipsilateral: FL+RL -1, FR+RR 0 -> -0.5
    assert corr == pytest.approx({"diagonal": -0.5, "lateral": 0.5, "ipsilateral": -0.5})
    assert footfall_pattern(corr) == "bound"
    assert describe_footfalls(s) == "footfalls trot (diagonal +1.00, lateral -1.00, ipsilateral -1.00)"


@pytest.mark.parametrize("folder, run, pattern", [
    ("cpu-paper", "9500fa3f724947cd988550779285dafc", "trot"),       # no_aux seed 0: lateral -0.73
    ("cpu-dyn-coeffs", "c7cf6feae9f5489baf67d2d1e0e29ce1", "pronk"),  # the map's alpha 0, w -0.1: all in phase
    ("cpu-paper", "16641eed0eef48b986b15a83583f6e09", "mixed"),      # baseline seed 1: lateral +0.30
])
def test_the_paper_gait_is_the_trot_of_a_committed_teacher_not_its_pronk_or_mixed_gait(folder, run, pattern):
    """The footfalls of committed teachers' end-of-run walk-checks (their walk.json): a trot is the paper's gait,
    the pronk and the mixed gait are not, though all three pass `walks`' lift-and-slip criterion."""
    import json

    from lab.store.paths import PROJECT_ROOT
    from trainers.eval.gait import PAPER_GAIT, footfalls_of

    metrics = json.load(open(PROJECT_ROOT / "results" / folder / "runs" / run / "walk.json"))["metrics"]
    gait = {k.split("/", 1)[1]: v for k, v in metrics.items() if k.startswith("gait/")}
    assert gait["trots"] == 1.0  # every foot lifts, little slip: the old criterion cannot tell them apart
    assert footfalls_of(gait) == pattern and (footfalls_of(gait) == PAPER_GAIT) == (pattern == "trot")
