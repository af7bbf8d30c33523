"""Smooth lifts: blended paths timed by TOPP-RA, and the certificate of the timed motion."""

import numpy as np
import pytest

from liftpath.crane.motion import wrap
from liftpath.plan.certificate import (
    Certificate,
    Checker,
    certify_motion,
    certify_path,
)
from liftpath.plan.smooth import MIN_BLEND_S, blended, time_optimal
from liftpath.plan.timing import time_path, unwrap_path
from liftpath.scene import lift_scene


def _polyline(rng, crane, n):
    lo = np.array([-np.pi, crane.trolley_range[0], crane.hook_range[0]])
    hi = np.array([np.pi, crane.trolley_range[1], crane.hook_range[1]])
    return unwrap_path(rng.uniform(lo, hi, (n, 3)))


@pytest.mark.parametrize("seed", range(4))
def test_a_smooth_motion_never_exceeds_an_axis_speed_or_acceleration(site, seed):
    crane = site.cranes[seed % 2]
    v_max, a_max = np.asarray(crane.max_speed), np.asarray(crane.max_accel)
    wp = _polyline(np.random.default_rng(seed), crane, 5)
    motion = time_optimal(blended(wp, v_max, np.full(5, 20.0)), a_max)
    t = np.linspace(0.0, motion.duration, 40_001)
    q, v = motion.sample(t)
    assert np.all(np.abs(v) <= v_max * (1 + 1e-9))
    # the accelerations of the motion itself: finite differences of its sampled speeds
    accel = np.diff(v, axis=0) / np.diff(t)[:, None]
    assert np.all(np.abs(accel) <= a_max * (1 + 1e-3))
    # ... and the speeds are those of its positions
    dq = np.diff(q, axis=0)
    dq[:, 0] = wrap(dq[:, 0])
    np.testing.assert_allclose(dq / np.diff(t)[:, None], 0.5 * (v[1:] + v[:-1]), atol=1e-3)
    # from rest at the first waypoint to rest at the last
    np.testing.assert_allclose(v[[0, -1]], 0.0, atol=1e-9)
    np.testing.assert_allclose(wrap(q[[0, -1], 0] - wp[[0, -1], 0]), 0.0, atol=1e-9)
    np.testing.assert_allclose(q[[0, -1], 1:], wp[[0, -1], 1:], atol=1e-9)


def test_blended_corners_are_passed_without_stopping_faster_than_rest_to_rest(site):
    crane = site.cranes[0]
    wp = _polyline(np.random.default_rng(7), crane, 6)
    v_max, a_max = np.asarray(crane.max_speed), np.asarray(crane.max_accel)
    smooth = time_optimal(blended(wp, v_max, np.full(6, 20.0)), a_max)
    sharp = time_optimal(blended(wp, v_max, np.full(6, MIN_BLEND_S)), a_max)
    rest_to_rest = time_path(crane, wp).duration
    assert smooth.duration < 0.9 * rest_to_rest
    # a corner blended by a millimetre is all but a stop: about rest to rest
    assert sharp.duration == pytest.approx(rest_to_rest, rel=0.05)
    at_corners = smooth.sample(smooth.time_at(smooth.path.knots[1:-1]))[1]
    assert np.all(np.abs(at_corners).max(1) > 1e-3)  # it moves through every blend


OVER = np.array(  # TC1 lifting its load up, across the installed storey and down again
    [[1.2, 36.42, 18.47], [1.2, 36.42, 3.0], [-0.15, 33.4, 3.0], [-0.15, 33.4, 18.47]]
)


def test_the_certificate_refuses_a_timed_motion_that_cuts_a_corner_into_an_obstacle(site):
    start = np.array([c.start for c in site.cranes], float)
    checker = Checker(lift_scene(site, site.current_lifts, ()), start, np.array([True, False]))
    crane = site.cranes[0]
    chord = OVER[0] + np.linspace(0, 1, 41)[:, None] * (OVER[-1] - OVER[0])
    assert checker.margins(0, chord).min() < 0  # straight across runs into the storey
    assert all(certify_path(checker, 0, OVER[i : i + 2]).ok for i in range(3))
    v_max, a_max = np.asarray(crane.max_speed), np.asarray(crane.max_accel)
    # blends as wide as the legs allow cut both corners towards the chord
    cut = time_optimal(blended(OVER, v_max, np.full(4, 1e3)), a_max)
    dense = cut.sample(np.linspace(0, cut.duration, 2000))[0]
    assert checker.margins(0, dense).min() < 0  # ... and into the storey: refused
    refused = certify_motion(checker, 0, cut)
    assert not refused.ok and 0 < refused.bad_time < cut.duration
    # the corners all but stopped at: the certified polyline, certified as timed too
    assert certify_motion(checker, 0, time_optimal(blended(OVER, v_max, np.zeros(4)), a_max)).ok


def test_a_lift_whose_blends_all_fail_keeps_its_certified_polyline_rest_to_rest(site, monkeypatch):
    import liftpath.plan.lift as lift
    from liftpath.plan.astar import plan_astar
    from liftpath.plan.coordinate import plan_lifts
    from liftpath.plan.smooth import Smooth
    from liftpath.plan.timing import Trajectory

    config = lift.PlanConfig(budget_s=5)
    smooth = plan_lifts(site, ("M07-S04",), "astar", plan_astar, config).lifts[0]
    assert all(isinstance(p, Smooth) for p in smooth.trajectory.parts)
    refusals = []

    def refuse(checker, k, motion, exempt=(), delta=0.25):
        refusals.append(motion.duration)
        return Certificate(False, 0.0, 0.0, 1, "refused", -1, 0.5 * motion.duration)

    monkeypatch.setattr(lift, "certify_motion", refuse)
    stopped = plan_lifts(site, ("M07-S04",), "astar", plan_astar, config).lifts[0]
    assert stopped.ok and len(refusals) >= 2  # every blend tried, then given up
    assert all(isinstance(p, Trajectory) for p in stopped.trajectory.parts)
    assert stopped.t_release > smooth.t_release  # stops at every corner cost time


def test_the_joint_certificate_refuses_one_crane_cutting_a_corner_while_the_other_moves(site):
    from liftpath.plan.certificate import certify_joint_motion

    start = np.array([c.start for c in site.cranes], float)
    checker = Checker(lift_scene(site, site.current_lifts, ()), start, np.array([True, False]))
    other = start[1] + np.linspace(0, 1, 4)[:, None] * np.array([0.3, 5.0, 2.0])  # clear of TC1
    joint = np.concatenate([OVER, other], 1)  # (4, 6): TC1 over the storey, TC2 slewing out
    scale = np.concatenate([site.cranes[0].max_speed, site.cranes[1].max_speed])
    accel = np.concatenate([site.cranes[0].max_accel, site.cranes[1].max_accel])
    cut = time_optimal(blended(joint, scale, np.full(4, 1e3)), accel)
    refused = certify_joint_motion(checker, (0, 1), cut)
    assert not refused.ok and 0 < refused.bad_time < cut.duration
    sharp = time_optimal(blended(joint, scale, np.zeros(4)), accel)
    assert certify_joint_motion(checker, (0, 1), sharp).ok
    q, _ = sharp.sample(np.linspace(0, sharp.duration, 50))
    np.testing.assert_allclose(q[[0, -1], 3:], other[[0, -1]], atol=1e-6)  # TC2 went along
