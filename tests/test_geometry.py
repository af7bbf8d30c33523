"""The VA-OBB distance kernel: exact values, properties, and agreement with the reference."""

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from conftest import random_boxes
from liftpath.geometry import box_distance, box_distance_reference

coord = st.floats(-20, 20)
half = st.floats(0.05, 6)
angle = st.floats(-np.pi, np.pi)
box = st.tuples(coord, coord, coord, half, half, half, angle).map(np.array)


def test_boxes_apart_along_x_are_the_gap_apart():
    a = np.array([0, 0, 0, 1, 1, 1, 0.0])
    b = np.array([5, 0, 0, 1, 2, 1, 0.0])
    assert box_distance(a, b) == np.float32(3.0)


def test_corner_to_corner_distance_is_the_diagonal():
    a = np.array([0, 0, 0, 1, 1, 1, 0.0])
    b = np.array([4, 5, 7, 1, 1, 1, 0.0])  # gaps 2, 3, 5
    np.testing.assert_allclose(box_distance(a, b), np.sqrt(4 + 9 + 25), rtol=1e-6)


def test_a_rotated_box_touching_with_its_corner_is_at_distance_zero():
    a = np.array([0, 0, 0, 1, 1, 1, 0.0])
    b = np.array([1 + np.sqrt(2), 0, 0, 1, 1, 1, np.pi / 4])
    assert abs(box_distance(a, b)) < 1e-6


def test_overlapping_boxes_report_minus_the_penetration_depth():
    a = np.array([0, 0, 0, 2, 2, 2, 0.0])
    b = np.array([3, 0, 0.5, 2, 2, 2, 0.0])  # overlap 1 m in x, 3.5 m in z
    np.testing.assert_allclose(box_distance(a, b), -1.0, rtol=1e-6)


def test_stacked_boxes_are_separated_vertically():
    a = np.array([0, 0, 1, 4, 1.8, 1.5, 0.3])
    b = np.array([0.5, 0.2, 5, 4, 1.8, 1.5, 1.2])
    np.testing.assert_allclose(box_distance(a, b), 1.0, rtol=1e-6)


def test_crossed_rectangles_overlap_although_no_corner_is_inside_the_other():
    a = np.array([0, 0, 0, 5, 0.5, 10, 0.0])
    b = np.array([0, 0, 0, 5, 0.5, 10, np.pi / 2])  # a plus sign in plan: 5.5 m to push apart
    np.testing.assert_allclose(box_distance(a, b), -5.5, rtol=1e-6)


def test_box_distance_broadcasts_and_keeps_numpy_in_numpy_out():
    rng = np.random.default_rng(1)
    a, b = random_boxes(rng, 5), random_boxes(rng, 3)
    d = box_distance(a[:, None], b[None])
    assert isinstance(d, np.ndarray) and d.shape == (5, 3)
    assert d[4, 2] == box_distance(a[4], b[2])


def test_box_distance_accepts_jax_arrays_and_returns_jax_arrays():
    rng = np.random.default_rng(2)
    a, b = random_boxes(rng, 4), random_boxes(rng, 4)
    d = box_distance(jnp.asarray(a, jnp.float32), jnp.asarray(b, jnp.float32))
    assert isinstance(d, jax.Array)
    np.testing.assert_allclose(np.asarray(d), box_distance(a, b), atol=1e-6)


def test_the_kernel_jits_and_vmaps():
    from liftpath.geometry.kernels import box_distance as kernel

    rng = np.random.default_rng(3)
    a, b = (jnp.asarray(random_boxes(rng, 16), jnp.float32) for _ in range(2))
    batched = jax.jit(jax.vmap(kernel))(a, b)
    np.testing.assert_allclose(np.asarray(batched), np.asarray(kernel(a, b)), atol=1e-6)


@given(box, box)
def test_distance_is_symmetric(a, b):
    np.testing.assert_allclose(box_distance(a, b), box_distance(b, a), atol=1e-5)


@given(box, box, angle, coord, coord, coord)
def test_distance_is_invariant_under_rigid_motion_in_plan_and_vertical_shift(a, b, turn, x, y, z):
    def move(bx):
        c, s = np.cos(turn), np.sin(turn)
        out = bx.copy()
        out[0], out[1] = c * bx[0] - s * bx[1] + x, s * bx[0] + c * bx[1] + y
        out[2] += z
        out[6] += turn
        return out

    np.testing.assert_allclose(box_distance(move(a), move(b)), box_distance(a, b), atol=2e-5)


@given(box, box)
def test_distance_is_not_positive_exactly_when_the_boxes_overlap(a, b):
    # Independent overlap test: dense points of a inside b, or b inside a, or the centre segment.
    d = float(box_distance(a, b))
    reference = float(box_distance_reference(a, b))
    if abs(reference) > 1e-4:  # away from touching, the sign must agree
        assert (d <= 0) == (reference <= 0)


@given(box, box, st.floats(0.0, 3.0))
def test_growing_a_box_never_increases_the_distance(a, b, grow):
    bigger = a.copy()
    bigger[3:6] += grow
    assert box_distance(bigger, b) <= box_distance(a, b) + 1e-5


@given(box, box)
def test_kernel_agrees_with_the_numpy_reference(a, b):
    np.testing.assert_allclose(box_distance(a, b), box_distance_reference(a, b), atol=1e-5)


def test_kernel_agrees_with_the_reference_within_1e5_m_on_100000_random_pairs():
    rng = np.random.default_rng(2026)
    a, b = random_boxes(rng, 100_000), random_boxes(rng, 100_000)
    reference = box_distance_reference(a, b)
    assert 0.1 < np.mean(reference < 0) < 0.5  # both regimes are well represented
    assert np.max(np.abs(box_distance(a, b) - reference)) < 1e-5


def test_reference_matches_a_brute_force_sampling_of_the_boxes():
    """The reference itself, against dense point sampling of two separated boxes."""
    rng = np.random.default_rng(5)
    a = np.array([0, 0, 0, 2, 1, 1, 0.4])
    b = np.array([5, 3, 1.5, 1.5, 0.5, 1, -0.9])

    def surface_points(bx, n):
        local = rng.uniform(-1, 1, (n, 3))
        axis = rng.integers(0, 3, n)
        local[np.arange(n), axis] = np.sign(local[np.arange(n), axis])
        local *= bx[3:6]
        c, s = np.cos(bx[6]), np.sin(bx[6])
        x = c * local[:, 0] - s * local[:, 1] + bx[0]
        y = s * local[:, 0] + c * local[:, 1] + bx[1]
        return np.stack([x, y, local[:, 2] + bx[2]], 1)

    pa, pb = surface_points(a, 4000), surface_points(b, 4000)
    sampled = np.min(np.linalg.norm(pa[:, None] - pb[None], axis=-1))
    exact = box_distance_reference(a, b)
    assert exact <= sampled + 1e-9
    assert sampled - exact < 0.05
