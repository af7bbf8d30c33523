"""Exact distances between vertically aligned oriented boxes (VA-OBBs), as JAX kernels.

A box is a vector of 7 numbers ``(cx, cy, cz, hx, hy, hz, yaw)``: centre and half-extents in
metres, yaw in radians (rotation of the box's x axis from world +x, counter-clockwise).

Because both boxes are prisms over the plan, their Minkowski difference is a prism too, and the
distance splits exactly into a plan part and a vertical part: ``d = sqrt(d_xy² + d_z²)``. When the
boxes overlap in 3D the kernel returns minus the penetration depth, the least translation that
separates them, found by the separating-axis test over the five face normals (x and y of each box,
and z), which are all the face normals of the Minkowski difference.

Every computation starts from the difference of the centres, so precision depends on box sizes and
separation, not on how far the site lies from the origin.
"""

from __future__ import annotations

import jax.numpy as jnp


def _axes(yaw: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Unit x and y axes of a box in plan, each of shape (..., 2)."""
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    return jnp.stack([c, s], -1), jnp.stack([-s, c], -1)


def _corners(centre: jnp.ndarray, half: jnp.ndarray, yaw: jnp.ndarray) -> jnp.ndarray:
    """The four plan corners of a box, shape (..., 4, 2)."""
    ux, uy = _axes(yaw)
    sx = jnp.array([1.0, -1.0, -1.0, 1.0], centre.dtype)
    sy = jnp.array([1.0, 1.0, -1.0, -1.0], centre.dtype)
    return (
        centre[..., None, :]
        + sx[:, None] * (half[..., 0, None, None] * ux[..., None, :])
        + sy[:, None] * (half[..., 1, None, None] * uy[..., None, :])
    )


def _point_rect_distance(p: jnp.ndarray, half: jnp.ndarray, yaw: jnp.ndarray) -> jnp.ndarray:
    """Plan distance from points (..., k, 2), given relative to a rectangle's centre, to it."""
    ux, uy = _axes(yaw)
    local_x = jnp.abs(jnp.sum(p * ux[..., None, :], -1)) - half[..., 0, None]
    local_y = jnp.abs(jnp.sum(p * uy[..., None, :], -1)) - half[..., 1, None]
    return jnp.hypot(jnp.maximum(local_x, 0.0), jnp.maximum(local_y, 0.0))


def _plan_separations(d: jnp.ndarray, a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    """Gap along each of the four plan face normals (positive = separated), shape (..., 4)."""
    axes = jnp.stack([*_axes(a[..., 6]), *_axes(b[..., 6])], -2)  # (..., 4, 2)

    def radius(box: jnp.ndarray) -> jnp.ndarray:
        ux, uy = _axes(box[..., 6])
        return box[..., 3, None] * jnp.abs(jnp.sum(axes * ux[..., None, :], -1)) + box[
            ..., 4, None
        ] * jnp.abs(jnp.sum(axes * uy[..., None, :], -1))

    return jnp.abs(jnp.sum(axes * d[..., None, :], -1)) - radius(a) - radius(b)


def box_distance(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    """Signed distance between VA-OBBs ``a`` and ``b`` of shape (..., 7), broadcasting.

    Returns the exact minimum distance [m] where the boxes are apart, 0 where they touch and minus
    the penetration depth where they overlap.

    >>> box_distance(jnp.array([0, 0, 0, 1, 1, 1, 0.0]), jnp.array([3, 0, 0, 1, 1, 1, 0.0]))
    Array(1., dtype=float32)
    """
    a, b = jnp.broadcast_arrays(jnp.asarray(a), jnp.asarray(b))
    d = b[..., :2] - a[..., :2]  # b's centre relative to a's, in plan
    gap_z = jnp.abs(b[..., 2] - a[..., 2]) - a[..., 5] - b[..., 5]
    plan_gaps = _plan_separations(d, a, b)
    apart_in_plan = jnp.max(plan_gaps, -1) > 0.0

    corners_b = _corners(d, b[..., 3:5], b[..., 6])  # relative to a's centre
    corners_a = _corners(-d, a[..., 3:5], a[..., 6])  # relative to b's centre
    d_xy = jnp.minimum(
        jnp.min(_point_rect_distance(corners_b, a[..., 3:5], a[..., 6]), -1),
        jnp.min(_point_rect_distance(corners_a, b[..., 3:5], b[..., 6]), -1),
    )
    d_xy = jnp.where(apart_in_plan, d_xy, 0.0)
    d_z = jnp.maximum(gap_z, 0.0)
    # hypot without the NaN gradient of sqrt at 0
    sq = d_xy**2 + d_z**2
    separated = jnp.sqrt(jnp.where(sq > 0.0, sq, 1.0)) * (sq > 0.0)
    penetration = jnp.maximum(jnp.max(plan_gaps, -1), gap_z)  # <= 0 when overlapping
    overlapping = jnp.logical_and(~apart_in_plan, gap_z <= 0.0)
    return jnp.where(overlapping, penetration, separated)
