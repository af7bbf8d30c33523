import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from liftpath.crane.motion import (
    axis_time_between,
    corridor_bound_time,
    lower_bound_time,
    move_time,
    sync_time,
    trapezoid_time,
)
from liftpath.plan.timing import Sampled, time_path


def test_a_short_move_is_a_triangle_and_a_long_one_a_trapezoid():
    assert trapezoid_time(0.0, 1.0, 0.5) == 0.0
    assert trapezoid_time(1.0, 1.0, 0.5) == pytest.approx(2 * math.sqrt(2.0))
    assert trapezoid_time(10.0, 1.0, 0.5) == pytest.approx(10.0 + 2.0)


def test_the_lower_bound_is_the_pick_leg_plus_the_place_leg_axes_in_parallel(site):
    crane = site.crane("TC1")
    start, pick, place = np.array([0.0, 10, 5]), np.array([0.5, 20, 30]), np.array([3.0, 30, 10])
    expected = move_time(crane, start, pick) + move_time(crane, pick, place)
    assert lower_bound_time(crane, start, pick, place) == pytest.approx(expected)
    slew = trapezoid_time(0.5, crane.max_speed[0], crane.max_accel[0])
    assert move_time(crane, start, pick) == pytest.approx(max(slew, trapezoid_time(25, 1, 0.3)))


def test_the_slew_goes_the_short_way_round_through_pi(site):
    crane = site.crane("TC1")
    a, b = np.array([3.0, 10, 5]), np.array([-3.0, 10, 5])
    assert move_time(crane, a, b) == pytest.approx(
        trapezoid_time(2 * math.pi - 6.0, crane.max_speed[0], crane.max_accel[0])
    )


@settings(max_examples=25)
@given(st.lists(st.tuples(*[st.floats(-1, 1)] * 3), min_size=2, max_size=5))
def test_a_timed_path_keeps_every_axis_within_its_limits_and_on_its_segments(site, points):
    crane = site.crane("TC2")
    path = np.array([[3 * p[0], 25 + 20 * p[1], 20 + 15 * p[2]] for p in points])
    traj = time_path(crane, path)
    if traj.duration == 0:
        return
    t = np.linspace(0, traj.duration, 2001)
    q, v = traj.sample(t)
    v_max, a_max = np.array(crane.max_speed), np.array(crane.max_accel)
    assert np.all(np.abs(v) <= v_max * (1 + 1e-6))
    acc = np.diff(v, axis=0) / np.diff(t)[:, None]
    assert np.all(np.abs(acc) <= a_max * 1.01 + 1e-6)
    for wp, time in zip(traj.waypoints, traj.times, strict=True):  # arrives at every waypoint
        got = traj.sample(np.array([time]))[0][0]
        assert np.allclose(got[1:], wp[1:]) and math.isclose(
            math.remainder(got[0] - wp[0], 2 * math.pi), 0, abs_tol=1e-9
        )
    for i in range(len(traj.times) - 1):  # on the straight segment in between
        inside = (t > traj.times[i]) & (t < traj.times[i + 1])
        d = traj.waypoints[i + 1] - traj.waypoints[i]
        rel = q[inside] - traj.waypoints[i]
        rel[:, 0] = (rel[:, 0] + np.pi) % (2 * np.pi) - np.pi
        assert np.allclose(np.cross(rel, d), 0, atol=1e-6)
    for i in range(len(traj.times) - 1):
        d = traj.waypoints[i + 1] - traj.waypoints[i]
        assert traj.times[i + 1] - traj.times[i] == pytest.approx(sync_time(d, v_max, a_max))
        assert (
            traj.times[i + 1] - traj.times[i]
            >= move_time(crane, traj.waypoints[i], traj.waypoints[i + 1]) - 1e-9
        )


def test_an_axis_entering_or_leaving_at_speed_saves_its_acceleration():
    v, a = 1.0, 0.5
    assert axis_time_between(10.0, 0.0, 0.0, v, a) == pytest.approx(trapezoid_time(10.0, v, a))
    assert axis_time_between(0.5, 0.0, 0.0, v, a) == pytest.approx(trapezoid_time(0.5, v, a))
    assert axis_time_between(10.0, v, v, v, a) == pytest.approx(10.0)  # at top speed throughout
    assert axis_time_between(10.0, v, 0.0, v, a) == pytest.approx(10.0 + v / (2 * a))
    assert axis_time_between(10.0, 0.0, v, v, a) == axis_time_between(10.0, v, 0.0, v, a)
    # too short to reach the speed it may leave at: it accelerates all the way
    assert axis_time_between(0.25, 0.0, v, v, a) == pytest.approx(math.sqrt(2 * 0.25 / a))


@settings(max_examples=50)
@given(st.floats(0.0, 30.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_an_axis_is_never_faster_than_its_top_speed_nor_slower_than_from_rest(d, u_in, u_out, s):
    v, a = 1.0, 0.3
    t = axis_time_between(d, u_in, u_out, v, a)
    assert d / v - 1e-9 <= t <= trapezoid_time(d, v, a) + 1e-9
    assert axis_time_between(d, s * u_in, u_out, v, a) >= t - 1e-9  # slower in, never sooner


@settings(max_examples=40)
@given(st.lists(st.floats(-1, 1), min_size=9, max_size=9))
def test_the_corridor_bound_counts_the_corridors_on_top_of_the_lower_bound(site, x):
    crane = site.crane("TC2")
    start, pick, place = (
        np.array([3 * x[i], 25 + 20 * x[i + 1], 21.5 + 13.5 * x[i + 2]]) for i in (0, 3, 6)
    )
    bound = lower_bound_time(crane, start, pick, place)
    assert corridor_bound_time(crane, start, pick, place, 0.0, 0.0) == pytest.approx(bound)
    tall = corridor_bound_time(crane, start, pick, place, 4.0, 0.0)
    wide = corridor_bound_time(crane, start, pick, place, 4.0, 0.5)
    assert tall >= wide >= bound - 1e-9
    out_of_a_corridor = corridor_bound_time(crane, start, pick, place, 4.0, 0.0, True)
    assert out_of_a_corridor >= tall
    assert (
        tall >= 3 * axis_time_between(4.0, 1.0, 0.0, 1.0, 0.3) - 1e-9
    )  # three approaches, 4 m each


def test_a_wait_holds_the_crane_still(site):
    crane = site.crane("TC1")
    traj = time_path(crane, np.array([[0.0, 10, 5], [0.5, 20, 10]])).with_wait(0, 7.0)
    q, v = traj.sample(np.array([0.0, 3.5, 7.0]))
    assert np.allclose(q, q[0]) and np.allclose(v, 0)
    assert traj.duration == pytest.approx(
        7.0
        + sync_time(np.array([0.5, 10, 5]), np.array(crane.max_speed), np.array(crane.max_accel))
    )


def test_a_sampled_rollout_is_linear_between_its_samples_and_at_rest_after_them():
    t = np.array([0.0, 0.5, 1.0])
    q = np.array([[3.0, 10.0, 5.0], [3.4, 10.5, 5.0], [3.5, 10.5, 4.0]])  # slew past pi
    motion = Sampled(t, q)
    got_q, got_v = motion.sample(np.array([0.25, 0.75, 1.0, 2.0]))
    np.testing.assert_allclose(got_q[0, 1:], [10.25, 5.0])
    assert got_q[0, 0] == pytest.approx(3.2 - 2 * math.pi)  # wrapped
    np.testing.assert_allclose(got_v[0], [0.8, 1.0, 0.0])
    np.testing.assert_allclose(got_v[1], [0.2, 0.0, -2.0])
    np.testing.assert_allclose(got_q[3, 1:], [10.5, 4.0])
    np.testing.assert_allclose(got_v[2:], 0.0)
    assert motion.duration == 1.0
