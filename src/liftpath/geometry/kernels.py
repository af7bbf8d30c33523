"""Exact distances between vertically aligned oriented boxes (VA-OBBs), as JAX kernels.

A box is a vector of 7 numbers ``(cx, cy, cz, hx, hy, hz, yaw)``: centre and half-extents in
metres, yaw in radians (rotation of the box's x axis from world +x, counter-clockwise).

Because both boxes are prisms over the plan, their Minkowski difference is a prism too, and the
distance splits exactly into a plan part and a vertical part: ``d = sqrt(d_xy² + d_z²)``. In plan,
two rectangles are apart exactly when one of the four face normals separates them; then the
closest pair of points always includes a corner, so ``d_xy`` is the least of the eight
corner-to-rectangle distances. When the boxes overlap in 3D the kernel returns minus the
penetration depth, the least translation that separates them: the smallest overlap along the five
face normals (x and y of each box, and z), which are all the face normals of the Minkowski
difference.

The kernel is written as one expression of elementwise operations on separate components
(``distance_components``), so that XLA fuses a whole batch into a single loop; it is 20x faster
than the same mathematics on stacked (..., 4, 2) corner arrays. Every computation starts from the
difference of the centres, so precision depends on box sizes and separation, not on how far the
site lies from the origin.
"""

from __future__ import annotations

import jax.numpy as jnp

Array = jnp.ndarray

ROUNDING = 1.0e-4
"""[m] float32 rounding of a distance at contact: rule checks allow it (a module resting on
its truck deck measures -2.4e-7 m), so touching is never mistaken for penetrating"""


def _corner_gap2(px: Array, py: Array, hx: Array, hy: Array) -> Array:
    """Squared plan distance from a point (in a rectangle's frame) to that rectangle."""
    ex = jnp.maximum(jnp.abs(px) - hx, 0.0)
    ey = jnp.maximum(jnp.abs(py) - hy, 0.0)
    return ex * ex + ey * ey


def distance_components(a: tuple[Array, ...], b: tuple[Array, ...]) -> Array:
    """Signed distance of boxes given as components ``(cx, cy, cz, hx, hy, hz, cos, sin)``.

    Each component broadcasts; cos and sin are those of the box's yaw, so that callers whose boxes
    share or keep a yaw (a crane's parts, static obstacles) compute them once.
    """
    ax, ay, az, ahx, ahy, ahz, ac, as_ = a
    bx, by, bz, bhx, bhy, bhz, bc, bs = b
    dx, dy = bx - ax, by - ay
    gap_z = jnp.abs(bz - az) - ahz - bhz
    cab, sab = ac * bc + as_ * bs, ac * bs - as_ * bc  # cos and sin of yaw_b - yaw_a
    acab, asab = jnp.abs(cab), jnp.abs(sab)
    dax, day = dx * ac + dy * as_, dy * ac - dx * as_  # b's centre in a's frame
    dbx, dby = dx * bc + dy * bs, dy * bc - dx * bs  # b's centre from a, in b's frame

    # SEPARATING AXES: gap along each face normal, positive where it separates
    gap = jnp.maximum(
        jnp.maximum(
            jnp.abs(dax) - ahx - (bhx * acab + bhy * asab),
            jnp.abs(day) - ahy - (bhx * asab + bhy * acab),
        ),
        jnp.maximum(
            jnp.abs(dbx) - bhx - (ahx * acab + ahy * asab),
            jnp.abs(dby) - bhy - (ahx * asab + ahy * acab),
        ),
    )

    # CORNERS: b's corners against a, and a's corners against b
    d2 = None
    for sx in (1.0, -1.0):
        for sy in (1.0, -1.0):
            b_corner = _corner_gap2(
                dax + sx * bhx * cab - sy * bhy * sab,
                day + sx * bhx * sab + sy * bhy * cab,
                ahx,
                ahy,
            )
            a_corner = _corner_gap2(
                -dbx + sx * ahx * cab + sy * ahy * sab,
                -dby - sx * ahx * sab + sy * ahy * cab,
                bhx,
                bhy,
            )
            pair = jnp.minimum(b_corner, a_corner)
            d2 = pair if d2 is None else jnp.minimum(d2, pair)

    dz = jnp.maximum(gap_z, 0.0)
    sq = jnp.where(gap > 0.0, d2, 0.0) + dz * dz
    apart = jnp.sqrt(jnp.where(sq > 0.0, sq, 1.0)) * (sq > 0.0)  # no NaN gradient at 0
    overlapping = (gap <= 0.0) & (gap_z <= 0.0)
    return jnp.where(overlapping, jnp.maximum(gap, gap_z), apart)


def components(box: Array) -> tuple[Array, ...]:
    """A (..., 7) box array as the components ``distance_components`` takes."""
    yaw = box[..., 6]
    return (*(box[..., i] for i in range(6)), jnp.cos(yaw), jnp.sin(yaw))


def box_distance(a: Array, b: Array) -> Array:
    """Signed distance between VA-OBBs ``a`` and ``b`` of shape (..., 7), broadcasting.

    Returns the exact minimum distance [m] where the boxes are apart, 0 where they touch and minus
    the penetration depth where they overlap.

    >>> box_distance(jnp.array([0, 0, 0, 1, 1, 1, 0.0]), jnp.array([3, 0, 0, 1, 1, 1, 0.0]))
    Array(1., dtype=float32)
    """
    return distance_components(components(jnp.asarray(a)), components(jnp.asarray(b)))
