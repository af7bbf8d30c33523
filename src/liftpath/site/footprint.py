"""Footprints in plan: the convex hull of points and their smallest enclosing rectangle (the
plan boxes of IFC elements and of the building a crane layout is placed around)."""

from __future__ import annotations

import numpy as np


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (k, 2) of plan points (n, 2), counter-clockwise (Andrew's monotone chain)."""
    pts = np.unique(np.round(np.asarray(points, float), 9), axis=0)
    if len(pts) <= 2:
        return pts

    def half(seq: np.ndarray) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for p in seq:
            while len(out) >= 2:
                (ax, ay), (bx, by) = out[-2], out[-1]
                if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) > 1e-12:
                    break
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def min_area_rectangle(
    points: np.ndarray,
) -> tuple[tuple[float, float], tuple[float, float], float]:
    """Smallest enclosing rectangle of plan points: centre, full sizes, yaw in [-π/4, π/4).

    The candidate orientations are the hull's edge directions (rotating calipers); of equal areas
    the one nearest the world axes wins, so an axis-aligned footprint has yaw 0.
    """
    hull = convex_hull(points)
    if len(hull) < 3:
        angles = np.array([0.0])
    else:
        edges = np.roll(hull, -1, axis=0) - hull
        angles = np.arctan2(edges[:, 1], edges[:, 0])
    angles = (angles + np.pi / 4) % (np.pi / 2) - np.pi / 4
    angles = np.unique(np.concatenate([[0.0], angles]))
    c, s = np.cos(angles), np.sin(angles)
    u = hull[:, 0][None] * c[:, None] + hull[:, 1][None] * s[:, None]  # (a, k)
    v = -hull[:, 0][None] * s[:, None] + hull[:, 1][None] * c[:, None]
    du, dv = u.max(1) - u.min(1), v.max(1) - v.min(1)
    area = du * dv
    best = area.min()
    close = np.flatnonzero(area <= best * (1 + 1e-9) + 1e-12)
    k = close[np.argmin(np.abs(angles[close]))]
    uc, vc = (u[k].max() + u[k].min()) / 2, (v[k].max() + v[k].min()) / 2
    center = (float(uc * c[k] - vc * s[k]), float(uc * s[k] + vc * c[k]))
    return center, (float(du[k]), float(dv[k])), float(angles[k])
