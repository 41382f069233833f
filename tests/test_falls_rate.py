"""The pooled falls rate beside the walk verdict (lab/evaluation/falls_rate.py): the Poisson count behind
'falls a robot-minute', with Garwood's exact interval, checked against the interval's published table values."""

from __future__ import annotations

import pytest

from lab.evaluation.falls_rate import describe_pooled_falls, pooled_falls_rate

VERDICT_ROLLOUT = 256 * 250 * 0.02 / 60  # 256 robots x 5 s = 21.33 robot-minutes


def test_three_seeds_pool_their_falls_and_minutes_with_the_exact_poisson_interval():
    gaits = [{"falls": f, "robot_minutes": VERDICT_ROLLOUT} for f in (1.0, 2.0, 3.0)]
    r = pooled_falls_rate(gaits)
    assert r.falls == 6 and r.robot_minutes == pytest.approx(64.0)
    assert r.rate == pytest.approx(6 / 64.0)  # 0.094: inside the limit of 0.1
    # Garwood's 95% interval for a count of 6: [2.2019, 13.0595] (the standard table), over 64 robot-minutes
    assert r.low == pytest.approx(2.2019 / 64.0, abs=1e-5) and r.high == pytest.approx(13.0595 / 64.0, abs=1e-5)
    assert r.low < 0.1 < r.high  # the pooled rate cannot tell this policy from one at the limit
    assert describe_pooled_falls(r, 3, 0.1) == ("falls pooled over 3 seeds: 6 in 64.0 robot-minutes, 0.094 a "
                                                "robot-minute [95%: 0.034, 0.204] (limit 0.1; information, not the verdict)")


def test_no_falls_has_a_lower_end_of_zero_and_the_one_sided_upper_end():
    r = pooled_falls_rate([{"falls": 0.0, "robot_minutes": VERDICT_ROLLOUT}])
    # for a count of 0 the upper end is chi2(0.975; 2) / 2 = -ln(0.025) = 3.6889
    assert (r.falls, r.rate, r.low) == (0, 0.0, 0.0) and r.high == pytest.approx(3.6889 / VERDICT_ROLLOUT, abs=1e-4)
    assert describe_pooled_falls(r, 1, 0.1).startswith("falls pooled over 1 seed: 0 in 21.3 robot-minutes")


def test_summaries_without_the_count_give_no_rate():
    assert pooled_falls_rate([]) is None
    assert pooled_falls_rate([{"falls_per_env_minute": 0.05}]) is None  # a summary made before the count was kept


def test_the_fall_clock_times_each_fall_from_its_robots_spawn():
    """Two robots: robot 0 falls at its 3rd step and again 2 steps after its reset; robot 1 times out at step 4 and
    falls 5 steps into its new episode. At dt 0.5 s: falls at 1.5, 1.0 and 2.5 s since spawn."""
    import numpy as np

    from trainers.eval.gait import FallClock

    clock = FallClock(2)
    steps = [((0, 0), (0, 0)), ((0, 0), (0, 0)), ((1, 0), (1, 0)), ((0, 0), (0, 1)), ((1, 0), (1, 0))]
    steps += [((0, 0), (0, 0))] * 3 + [((0, 1), (0, 1))]
    for terminated, reset in steps:
        clock.update(np.array(terminated, bool), np.array(reset, bool))
    assert clock.seconds(0.5) == [1.5, 1.0, 2.5]
    assert clock.summary(0.5) == {"falls_median_s": 1.5, "falls_first_2s": 2.0}
    assert np.isnan(FallClock(3).summary(0.02)["falls_median_s"])


def test_the_fall_times_line_both_ways():
    from lab.evaluation.falls_rate import describe_fall_times

    assert describe_fall_times([0.4, 0.9, 1.2, 3.5], 2.0) == ("falls by time since spawn: median 1.05 s, 3 of 4 in "
                                                              "the first 2 s")
    assert describe_fall_times([], 2.0) == "falls by time since spawn: no falls"
