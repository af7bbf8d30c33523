"""A plain NumPy reference for the VA-OBB distance, built a different way from the kernels.

The kernels use corner-to-rectangle distances and five separating axes. This reference works on
the Minkowski difference of the two plan rectangles directly: it is the convex hull of the sixteen
corner differences. Outside the hull, the distance from the origin to the hull equals the least
distance from the origin to any of the 120 segments between those points (segments inside the hull
are never closer than its boundary). Inside, the penetration in plan is the least support value
over the normals of all those segments, a set that contains every face normal of the hull.
Slow, exact, and used by the tests to check the kernels.
"""

from __future__ import annotations

import itertools

import numpy as np

_PAIRS = np.array(list(itertools.combinations(range(16), 2)))


def _corners(box: np.ndarray) -> np.ndarray:
    c, s = np.cos(box[..., 6]), np.sin(box[..., 6])
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
    lx = signs[:, 0] * box[..., 3, None]
    ly = signs[:, 1] * box[..., 4, None]
    x = box[..., 0, None] + lx * c[..., None] - ly * s[..., None]
    y = box[..., 1, None] + lx * s[..., None] + ly * c[..., None]
    return np.stack([x, y], -1)  # (..., 4, 2)


def _segment_distance_to_origin(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    seg = q - p
    length2 = np.sum(seg * seg, -1)
    t = np.clip(-np.sum(p * seg, -1) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    closest = p + t[..., None] * seg
    return np.hypot(closest[..., 0], closest[..., 1])


def _plan_signed_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Signed plan distance between rectangles: >0 apart, <0 overlap (penetration in plan)."""
    diff = (_corners(b)[..., None, :, :] - _corners(a)[..., :, None, :]).reshape(
        *a.shape[:-1], 16, 2
    )
    p, q = diff[..., _PAIRS[:, 0], :], diff[..., _PAIRS[:, 1], :]
    seg = q - p
    normals = np.stack([seg[..., 1], -seg[..., 0]], -1)
    length = np.linalg.norm(normals, axis=-1, keepdims=True)
    degenerate = np.concatenate([length[..., 0] < 1e-9] * 2, -1)  # coincident points
    normals = normals / np.maximum(length, 1e-300)
    normals = np.concatenate([normals, -normals], -2)  # (..., 240, 2)
    support = np.max(np.einsum("...kd,...nd->...kn", normals, diff), -1)  # (..., 240)
    support = np.where(degenerate, np.inf, support)
    least_support = np.min(support, -1)
    outside = least_support < 0.0
    distance = np.min(_segment_distance_to_origin(p, q), -1)
    return np.where(outside, distance, -least_support)


def box_distance_reference(a: np.ndarray, b: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """Signed VA-OBB distance in float64 NumPy, same contract as ``kernels.box_distance``."""
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    shape = a.shape[:-1]
    a, b = a.reshape(-1, 7), b.reshape(-1, 7)
    plan = np.concatenate(
        [_plan_signed_distance(a[i : i + chunk], b[i : i + chunk]) for i in range(0, len(a), chunk)]
        or [np.zeros(0)]
    )
    z = np.abs(b[..., 2] - a[..., 2]) - a[..., 5] - b[..., 5]
    apart = np.hypot(np.maximum(plan, 0.0), np.maximum(z, 0.0))
    signed = np.where((plan <= 0.0) & (z <= 0.0), np.maximum(plan, z), apart)
    return signed.reshape(shape)
