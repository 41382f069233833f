"""Each termination reason on hand-made states."""

from __future__ import annotations

import torch

from trainers.env import terminations as T


def test_body_contact_counts_the_thighs_only_when_configured():
    base = torch.tensor([[0.0, 0.0, 0.2], [0.0, 0.0, 0.05], [0.0, 0.0, 0.0]])  # ||F|| 0.2, 0.05, 0 N
    thigh = torch.zeros(3, 4, 3)
    thigh[2, 1] = torch.tensor([0.06, 0.08, 0.0])  # ||F|| = 0.1: not over 0.1
    thigh[1, 3, 0] = 0.5
    assert T.body_contact(base, thigh, 0.1, "base_thighs").tolist() == [True, True, False]
    assert T.body_contact(base, thigh, 0.1, "base").tolist() == [True, False, False]


def test_flipped_when_gravity_points_up_in_the_base_frame():
    g = torch.tensor([[0.0, 0.0, -1.0], [0.99, 0.0, -0.14], [0.99, 0.0, 0.14], [0.0, 0.0, 1.0]])
    assert T.flipped(g).tolist() == [False, False, True, True]  # past 90 degrees of tilt: g_z > 0


def test_time_out_at_the_episode_length():
    assert T.time_out(torch.tensor([999, 1000, 1001]), 1000).tolist() == [False, True, True]


def test_each_ended_episode_has_one_reason_but_nan_is_always_counted():
    timed_out = torch.tensor([True, False, False, False, True])
    contact = torch.tensor([True, True, False, True, False])
    flip = torch.tensor([True, True, True, False, False])
    nan = torch.tensor([False, False, False, True, True])
    r = T.exclusive_reasons(timed_out, contact, flip, nan)
    assert tuple(r) == T.REASONS
    assert r["time_out"].tolist() == [True, False, False, False, True]
    assert r["contact"].tolist() == [False, True, False, False, False]
    assert r["flipped"].tolist() == [False, False, True, False, False]
    assert r["nan"].tolist() == [False, False, False, True, True]
