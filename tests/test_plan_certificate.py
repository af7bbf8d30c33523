import numpy as np
import pytest

from liftpath.plan.certificate import Checker, certify_descent, certify_path
from liftpath.plan.lift import lift_points
from liftpath.scene import lift_scene
from liftpath.site.reach import hook_point_for, inverse_kinematics


@pytest.fixture(scope="module")
def loaded_checker(site):
    start = np.array([c.start for c in site.cranes], float)
    return Checker(lift_scene(site, site.current_lifts, ()), start, np.array([True, False]))


def _tunnel(checker, rng):
    """Two clear configurations of TC1 whose straight motion passes through something."""
    for _ in range(40):
        a = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(10, 40), rng.uniform(15, 30)])
        b = a + np.array([rng.uniform(-1.5, 1.5), rng.uniform(-15, 15), 0.0])
        b[1] = np.clip(b[1], 3, 40)
        s = np.linspace(0, 1, 41)[:, None]
        m = checker.margins(0, a + s * (b - a))
        if m[0] > 1.0 and m[-1] > 1.0 and m.min() < -0.5:
            return a, b
    raise AssertionError("no tunnelling pair found: widen the search (the rng is seeded)")


def test_a_motion_through_an_obstacle_is_refused_though_both_ends_are_clear(loaded_checker):
    a, b = _tunnel(loaded_checker, np.random.default_rng(1))
    assert loaded_checker.margins(0, np.stack([a, b])).min() > 1.0
    cert = certify_path(loaded_checker, 0, np.stack([a, b]))
    assert not cert.ok and cert.bad_segment == 0


def test_certified_motions_keep_the_rules_at_every_point_in_between(loaded_checker):
    rng = np.random.default_rng(2)
    certified = 0
    for _ in range(30):
        a = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(5, 40), rng.uniform(3, 12)])
        b = a + rng.uniform([-0.6, -8, -5], [0.6, 8, 5])
        b[1:] = np.clip(b[1:], [3, 3], [40, 34])
        if not certify_path(loaded_checker, 0, np.stack([a, b])).ok:
            continue
        certified += 1
        dense = a + np.linspace(0, 1, 400)[:, None] * (b - a)
        assert loaded_checker.margins(0, dense).min() >= -1e-4
    assert certified >= 5


def test_the_set_down_approach_is_clear_and_the_same_move_beside_the_slot_is_not(site):
    start = np.array([c.start for c in site.cranes], float)
    checker = Checker(lift_scene(site, site.current_lifts, ()), start, np.array([True, False]))
    pts = lift_points(site, site.cranes[0], "9578")
    assert certify_descent(checker, 0, pts.pre_place, pts.q_place, 1).ok
    crane, module = site.cranes[0], site.module("9578")
    hook = hook_point_for(crane, module, module.place)
    beside = inverse_kinematics(crane, hook + np.array([3.65, 0, 0]))  # onto installed N05
    top = np.array([beside[0], beside[1], pts.pre_place[2]])
    assert not certify_descent(checker, 0, top, beside, 1).ok


def test_batched_segments_are_certified_exactly_as_one_at_a_time(loaded_checker):
    from liftpath.plan.certificate import certify_segments

    rng = np.random.default_rng(4)
    a = np.stack(
        [rng.uniform(-np.pi, np.pi, 40), rng.uniform(5, 40, 40), rng.uniform(3, 30, 40)], 1
    )
    b = a + rng.uniform([-0.8, -10, -8], [0.8, 10, 8], (40, 3))
    b[:, 1:] = np.clip(b[:, 1:], [3, 3], [40, 34])
    batched = certify_segments(loaded_checker, 0, a, b)
    alone = [
        certify_path(loaded_checker, 0, np.stack([x, y])).ok for x, y in zip(a, b, strict=True)
    ]
    np.testing.assert_array_equal(batched, alone)
    assert 0 < batched.sum() < len(batched)  # some pass, some do not: the test can tell them apart
