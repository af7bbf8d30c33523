"""Crane kinematics: round trips, limits, end stops, the load chart and the attach rule."""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from liftpath.crane.kinematics import capacity, hook_position, step_motion, within, wrap_angle
from liftpath.crane.params import crane_params
from liftpath.errors import UnreachableError
from liftpath.site.reach import forward_kinematics, inverse_kinematics


@pytest.fixture(scope="module")
def params(site):
    return crane_params(site.cranes)


@given(st.floats(-math.pi, math.pi - 1e-6), st.floats(2.5, 41.0), st.floats(3.0, 35.0))
def test_inverse_kinematics_undoes_forward_kinematics(site, phi, r, h):
    crane = site.cranes[0]
    q = inverse_kinematics(crane, forward_kinematics(crane, (phi, r, h)))
    np.testing.assert_allclose(q[1:], (r, h), atol=1e-9)
    assert abs(wrap_angle(q[0] - phi)) < 1e-9


def test_the_array_forward_kinematics_agrees_with_the_single_crane_one(site, params):
    q = np.array([[0.3, 20.0, 10.0], [-2.0, 35.0, 25.0]])
    hooks = np.asarray(hook_position(params, jnp.asarray(q, jnp.float32)))
    for k, crane in enumerate(site.cranes):
        np.testing.assert_allclose(hooks[k], forward_kinematics(crane, q[k]), atol=1e-4)


def test_a_point_beyond_the_jib_is_unreachable_with_a_clear_reason(site):
    with pytest.raises(
        UnreachableError, match=r"crane TC1 cannot reach .* radius 60.00 m is outside"
    ):
        inverse_kinematics(site.cranes[0], (-18.0 + 60.0, -16.0, 10.0))


def test_a_point_above_the_raised_hook_is_unreachable(site):
    with pytest.raises(
        UnreachableError, match=r"hook depth 1\.00 m is outside its hook range 3-35"
    ):
        inverse_kinematics(site.cranes[0], (0.0, -16.0, 35.0))


def test_drives_never_exceed_their_speed_or_acceleration_limits(params):
    dt = 0.5
    q = jnp.asarray(np.array([[0.0, 20.0, 10.0], [1.0, 20.0, 10.0]], np.float32))
    v = jnp.zeros((2, 3))
    rng = np.random.default_rng(0)
    for _ in range(200):
        action = jnp.asarray(rng.uniform(-1.5, 1.5, (2, 3)), jnp.float32)
        q_new, v_new = step_motion(params, q, v, action, dt)
        assert np.all(np.abs(np.asarray(v_new)) <= np.asarray(params.v_max) * (1 + 1e-5))
        assert np.all(
            np.abs(np.asarray(v_new - v)) <= np.asarray(params.a_max) * dt * (1 + 1e-4) + 1e-7
        )
        q, v = q_new, v_new


def test_full_speed_is_reached_after_the_acceleration_time(params):
    q, v = params.start, jnp.zeros((2, 3))
    for _ in range(20):  # 10 s: trolley and hoist need 3.3 s, slew 4.2 s
        q, v = step_motion(params, q, v, jnp.ones((2, 3)), 0.5)
    np.testing.assert_allclose(np.asarray(v), np.asarray(params.v_max), rtol=1e-5)


def test_trolley_and_hook_stop_at_their_end_stops(params):
    q, v = params.start, jnp.zeros((2, 3))
    for _ in range(400):
        q, v = step_motion(params, q, v, jnp.array([[0.0, 1.0, -1.0]] * 2), 0.5)
    np.testing.assert_allclose(np.asarray(q[:, 1]), np.asarray(params.q_max[:, 1]))
    np.testing.assert_allclose(np.asarray(q[:, 2]), np.asarray(params.q_min[:, 2]))
    assert np.all(np.asarray(v[:, 1:]) == 0)


def test_slew_wraps_to_minus_pi_to_pi(params):
    q = params.start.at[:, 0].set(3.1)
    v = params.v_max * jnp.array([1.0, 0.0, 0.0])
    q_new, _ = step_motion(params, q, v, jnp.array([[1.0, 0, 0]] * 2), 1.0)
    assert np.all(np.asarray(q_new[:, 0]) < -3.0)


def test_the_load_chart_interpolates_and_is_zero_beyond_its_reach(site, params):
    crane = site.cranes[0]
    assert crane.capacity_kg(10.0) == 40_000
    assert crane.capacity_kg(20.0) == pytest.approx((40_000 + 32_700) / 2)
    assert crane.capacity_kg(43.0) == 0
    caps = np.asarray(capacity(params, jnp.array([20.0, 55.0])))
    assert caps[0] == pytest.approx(36_350, rel=1e-5) and caps[1] == 0


def test_the_hook_attaches_within_d_on_and_not_beyond():
    hook = jnp.array([[0.0, 0.0, 10.0], [0.0, 0.0, 10.0]])
    target = jnp.array([[0.3, 0.0, 10.3], [0.6, 0.0, 10.0]])
    assert np.asarray(within(hook, target, jnp.array([0.5, 0.5]))).tolist() == [True, False]
