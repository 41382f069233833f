"""Each reward term on hand-made states, against values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from trainers.env import rewards as R
from trainers.env.config import RewardConfig
from trainers.names import ENV_TERMS, REWARD_TERMS


def state(**over) -> R.StepState:
    n = 2
    base = dict(
        lin_vel_b=np.zeros((n, 3)), ang_vel_b=np.zeros((n, 3)), projected_gravity=np.tile([0, 0, -1.0], (n, 1)),
        base_height=np.full(n, 0.25), commands=np.zeros((n, 3)), q=np.zeros((n, 12)), dq=np.zeros((n, 12)),
        dq_prev=np.zeros((n, 12)), tau=np.zeros((n, 12)), actions=np.zeros((n, 12)),
        actions_prev=np.zeros((n, 12)), q_des=np.zeros((n, 12)), q_des_prev=np.zeros((n, 12)),
        q_des_prev2=np.zeros((n, 12)), foot_contact=np.zeros((n, 4), bool), foot_vel=np.zeros((n, 4, 3)),
        collision_contacts=np.zeros((n, 12)), soft_q_lower=np.full(12, -1.0), soft_q_upper=np.full(12, 1.0),
        dt=0.02)
    base.update(over)  # the terms are torch (the env's tensors): hand-made numpy states go in as tensors
    return R.StepState(**{k: torch.as_tensor(v) if isinstance(v, np.ndarray) else v for k, v in base.items()})


def test_weight_table_is_the_papers():
    assert tuple(R.PAPER_WEIGHTS) == REWARD_TERMS and len(REWARD_TERMS) == 16
    assert R.PAPER_WEIGHTS["base_height"] == -30.0 and R.PAPER_WEIGHTS["dof_acc"] == -2.5e-7
    assert R.resolve_weights({"power": -1.0})["power"] == -1.0
    with pytest.raises(ValueError, match="unknown reward term"):
        R.resolve_weights({"powr": -1.0})


def test_tracking_lin_vel_saturates_at_the_commanded_speed():
    cmd = np.array([[0.6, 0, 0], [0.6, 0, 0]])
    v = np.array([[0.8, 0.3, 0], [0.3, 0.0, 0]])  # ahead of the target (lateral ignored); 0.3 short of it
    r = R.tracking_lin_vel(state(commands=cmd, lin_vel_b=v), sigma=0.25)
    assert r[0] == 1.0
    assert r[1] == pytest.approx(math.exp(-(0.3 - 0.6) ** 2 / 0.25))  # exp(-0.36) = 0.6977
    # command along -y at 0.5: v_pr = v . (0, -1)
    r = R.tracking_lin_vel(state(commands=np.array([[0, -0.5, 0]] * 2), lin_vel_b=np.array([[0, -0.1, 0]] * 2)), 0.25)
    assert r[0] == pytest.approx(math.exp(-0.16 / 0.25))


def test_tracking_lin_vel_zero_command_rewards_standing_still():
    v = np.array([[0.0, 0.0, 0.0], [0.3, 0.4, 0.0]])
    r = R.tracking_lin_vel(state(lin_vel_b=v), sigma=0.25)
    assert r[0] == 1.0 and r[1] == pytest.approx(math.exp(-0.25 / 0.25))


def test_two_sided_tracking_penalises_overspeed_and_drift():
    cmd = np.array([[0.6, 0, 0], [0.6, 0, 0]])
    v = np.array([[0.8, 0.3, 0], [0.6, 0.0, 0]])  # 0.2 too fast and 0.3 sideways; exactly on command
    r = R.tracking_lin_vel_two_sided(state(commands=cmd, lin_vel_b=v), sigma=0.25)
    assert r[0] == pytest.approx(math.exp(-(0.04 + 0.09) / 0.25))  # exp(-0.52) = 0.5945
    assert r[1] == 1.0
    terms = R.compute_terms(state(commands=cmd, lin_vel_b=v), RewardConfig(lin_vel_form="two_sided"))
    assert terms["tracking_lin_vel"][0] == pytest.approx(math.exp(-0.52))


def test_two_sided_tracking_with_its_own_lateral_sigma():
    cmd = np.array([[0.6, 0, 0], [0.6, 0.2, 0]])
    v = np.array([[0.8, 0.3, 0], [0.6, 0.2, 0]])  # 0.2 fast, 0.3 sideways; exactly on command
    r = R.tracking_lin_vel_two_sided(state(commands=cmd, lin_vel_b=v), sigma=0.25, sigma_y=0.1)
    assert r[0] == pytest.approx(math.exp(-0.04 / 0.25 - 0.09 / 0.1))  # exp(-1.06) = 0.3465
    assert r[1] == 1.0
    terms = R.compute_terms(state(commands=cmd, lin_vel_b=v),
                             RewardConfig(lin_vel_form="two_sided", tracking_lateral_sigma=0.1))
    assert terms["tracking_lin_vel"][0] == pytest.approx(math.exp(-1.06))
    saturating = R.compute_terms(state(commands=cmd, lin_vel_b=v), RewardConfig())
    assert saturating["tracking_lin_vel"][0] == 1.0  # v_pr 0.8 >= 0.6: the paper's form pays in full


def test_tracking_ang_vel():
    s = state(commands=np.array([[0, 0, 1.0], [0, 0, 0]]), ang_vel_b=np.array([[0, 0, 0.5], [0, 0, 0]]))
    np.testing.assert_allclose(R.tracking_ang_vel(s, 0.25), [math.exp(-1.0), 1.0])


def test_penalty_terms_by_hand():
    q = np.zeros((2, 12))
    q[0, 0], q[0, 1], q[1, 2] = 1.5, -1.2, 0.9  # 0.5 + 0.2 outside [-1, 1]; 0 inside
    tau = np.zeros((2, 12))
    tau[0, :3] = [1, 2, 3]
    dq = np.zeros((2, 12))
    dq[0, :3] = [2, -1, 0.5]
    dq_prev = dq.copy()
    dq_prev[0, 0] = 3.0
    a, a_prev = np.zeros((2, 12)), np.zeros((2, 12))
    a[0, :2] = [0.5, -0.5]
    qd, qd1, qd2 = np.zeros((2, 12)), np.zeros((2, 12)), np.zeros((2, 12))
    qd[0, 0], qd1[0, 0], qd2[0, 0] = 0.3, 0.1, 0.2
    feet_v = np.zeros((2, 4, 3))
    feet_v[0, 0] = [0.1, 0.2, 0.0]
    feet_v[0, 1] = [1.0, 0.0, 0.0]  # in the air: not counted
    contact = np.array([[True, False, False, True], [False] * 4])
    coll = np.zeros((2, 12))
    coll[0, :3] = [0.05, 0.2, 30.0]
    s = state(q=q, tau=tau, dq=dq, dq_prev=dq_prev, actions=a, actions_prev=a_prev, q_des=qd, q_des_prev=qd1,
              q_des_prev2=qd2, foot_vel=feet_v, foot_contact=contact, collision_contacts=coll,
              projected_gravity=np.array([[0.1, -0.2, -0.97], [0, 0, -1]]), lin_vel_b=np.array([[0, 0, 0.3], [0] * 3]),
              ang_vel_b=np.array([[0.2, 0.1, 5.0], [0] * 3]), base_height=np.array([0.35, 0.25]))
    t = R.compute_terms(s, RewardConfig())
    np.testing.assert_allclose(t["orientation"], [0.01 + 0.04, 0])
    np.testing.assert_allclose(t["lin_vel_z"], [0.09, 0])
    np.testing.assert_allclose(t["ang_vel_xy"], [0.05, 0])
    np.testing.assert_allclose(t["base_height"], [0.01, 0], atol=1e-15)
    np.testing.assert_allclose(t["collision"], [2, 0])  # 0.2 N and 30 N exceed 0.1 N
    np.testing.assert_allclose(t["feet_slip"], [0.05, 0])
    np.testing.assert_allclose(t["torques"], [14, 0])
    np.testing.assert_allclose(t["dof_pos_limits"], [0.7, 0])
    np.testing.assert_allclose(t["dof_vel"], [4 + 1 + 0.25, 0])
    np.testing.assert_allclose(t["dof_acc"], [(1 / 0.02) ** 2, 0])  # (3 - 2) / 0.02 = 50 -> 2500
    np.testing.assert_allclose(t["power"], [2 + 2 + 1.5, 0])
    np.testing.assert_allclose(t["action_rate"], [0.5, 0])
    np.testing.assert_allclose(t["smoothness_1"], [0.04, 0])
    np.testing.assert_allclose(t["smoothness_2"], [(0.3 - 0.2 + 0.2) ** 2, 0])
    assert set(t) == set(ENV_TERMS) and all(v.shape == (2,) for v in t.values())


def test_compute_terms_skips_zero_weight_terms_and_reads_each_terms_parameters_from_the_config():
    weights = R.resolve_weights({})  # the shaping terms are 0: not computed
    s = state(base_height=np.array([0.35, 0.25]))
    t = R.compute_terms(s, RewardConfig(base_height_target=0.45), weights)
    assert tuple(t) == REWARD_TERMS  # the paper's 16, in its order
    np.testing.assert_allclose(t["base_height"], [0.01, 0.04])  # (0.35 - 0.45)^2, (0.25 - 0.45)^2
    t = R.compute_terms(s, RewardConfig(), {**weights, "base_height": 0.0, "feet_contact_slip": -1.0})
    assert "base_height" not in t and "feet_contact_slip" in t


def test_every_term_parameter_is_a_reward_config_field():
    fields = set(RewardConfig.__dataclass_fields__)
    for term in R.TERMS:
        assert set(term.params.values()) <= fields, term.name
    assert R.TERM_NAMES == ENV_TERMS and len(set(R.TERM_NAMES)) == len(R.TERMS)


def test_feet_air_time_pays_touchdowns_after_the_target_only_while_commanded_to_move():
    cmd = np.array([[0.5, 0, 0], [0.0, 0.05, 0.8]])  # moving; |v_xy| 0.05 <= 0.1: turning in place pays nothing
    air = np.array([[0.3, 0.6, 0.9, 0.0], [0.7, 0.0, 0.0, 0.0]])
    first = np.array([[True, True, False, False], [True, False, False, False]])
    r = R.feet_air_time(state(commands=cmd, foot_air_time=air, foot_first_contact=first), target=0.5)
    np.testing.assert_allclose(r, [(0.3 - 0.5) + (0.6 - 0.5), 0.0])  # the foot still in the air (0.9) waits
    assert R.feet_air_time(state(commands=cmd), target=0.5).tolist() == [0.0, 0.0]  # no bookkeeping: 0


def test_air_time_bookkeeping_over_a_hand_made_step_sequence():
    # one foot, dt 0.1: stance, 3 steps in the air, a one-step flicker of contact loss, stance again
    contacts = [True, False, False, False, True, False, True, True]
    air, prev = torch.zeros((1, 4), dtype=torch.float64), torch.zeros((1, 4), dtype=torch.bool)
    counted, firsts = [], []
    for c in contacts:
        now = torch.zeros((1, 4), dtype=torch.bool)
        now[0, 0] = c
        a, first, air = R.air_time_step(air, now, prev, 0.1)
        prev = now
        counted.append(round(float(a[0, 0]), 6))
        firsts.append(bool(first[0, 0]))
    # step 1 still touches (contact at step 0 counts); air from step 2; touchdown at step 4 after 0.3 s
    # counted (0.2 + 0.1); the lost contact at 5 is bridged by 4 and 6, so no second touchdown
    assert firsts == [False, False, False, False, True, False, False, False]
    assert counted[4] == pytest.approx(0.3) and counted[2] == pytest.approx(0.1)
    assert R.resolve_weights({})["feet_air_time"] == 0.0  # off unless set: the paper's table has no such term


def test_feet_contact_slip_counts_the_touching_point_of_feet_in_contact():
    r = 0.022
    v = np.zeros((2, 4, 3))
    w = np.zeros((2, 4, 3))
    v[0, 0], w[0, 0] = (0.3, 0.0, 0.0), (0.0, 5.0, 0.0)  # skids: 0.3 - 0.022 x 5 = 0.19 m/s at the ground
    v[0, 1], w[0, 1] = (0.11, 0.0, 0.0), (0.0, 5.0, 0.0)  # rolls: 0.11 - 0.11 = 0
    v[0, 2] = (0.0, -0.2, 0.4)  # sideways 0.2 m/s (the vertical 0.4 does not count)
    v[0, 3] = (3.0, 0.0, 0.0)  # swinging, not in contact
    contact = np.array([[True, True, True, False], [False] * 4])
    got = R.feet_contact_slip(state(foot_contact=contact, foot_vel=v, foot_angvel=w, foot_radius=np.full(4, r)))
    np.testing.assert_allclose(got, [0.19 ** 2 + 0.0 + 0.2 ** 2, 0.0], atol=1e-12)
    assert R.resolve_weights({})["feet_contact_slip"] == 0.0  # off unless set


def test_feet_clearance_speed_charges_horizontal_travel_off_the_swing_height():
    v = np.zeros((2, 4, 3))
    v[0, 0] = (1.5, 0.0, 0.0)  # swings at the target height 0.08 m: free
    v[0, 1] = (0.3, 0.4, -1.0)  # lands at 0.5 m/s horizontal, 0.02 m up: |0.08 - 0.02| x 0.5 = 0.03
    v[0, 2] = (0.0, 0.0, 0.5)  # lifts straight up from the ground: no horizontal travel, free
    v[0, 3] = (0.1, 0.0, 0.0)  # skates on the ground: 0.08 x 0.1 = 0.008
    v[1, 0] = (2.0, 0.0, 0.0)  # too high (0.18 m): |0.08 - 0.18| x 2 = 0.2
    clearance = np.array([[0.08, 0.02, 0.0, 0.0], [0.18, 0.0, 0.0, 0.0]])
    got = R.feet_clearance_speed(state(foot_vel=v, foot_clearance=clearance), 0.08)
    np.testing.assert_allclose(got, [0.03 + 0.008, 0.2], atol=1e-12)
    assert R.resolve_weights({})["feet_clearance_speed"] == 0.0  # off unless set
