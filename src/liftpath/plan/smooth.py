"""Smooth lifts: a planner's certified waypoints blended at every corner and timed optimally.

Every planner finds a polyline in q = (slew, trolley, hook depth), certified segment by segment.
Timed rest to rest (``plan.timing``) the crane would stop at each of its corners. Here each corner
is replaced by a parabolic blend (a quadratic Bézier curve tangent to both segments), so that the
path is C¹, and TOPP-RA (the ``toppra`` package: Pham and Pham, "A New Approach to Time-Optimal
Path Parameterization Based on Reachability Analysis", 2018) finds the fastest timing along it
within every axis's top speed and acceleration: the crane passes its waypoints without stopping
and stops only where it must, at the pick-up and the set-down.

Paths are built in time-scaled coordinates (each axis divided by its top speed), so that a
blend's size is measured in seconds of travel on every axis alike and the speed limits are ±1.

TOPP-RA rather than ruckig: the path's geometry is what the certificate checks, and TOPP-RA times
a given path without leaving it; ruckig's jerk-limited profiles choose their own way between two
states (its intermediate waypoints are not in the community edition), so every profile would
have to be found, then certified, again.

TOPP-RA keeps the limits at its grid points; between them the velocity is checked on a finer grid
and the acceleration exactly (it is linear in s within a grid interval on these pieces), and the
whole motion is slowed uniformly by the factor that brings both within the limits (``Smooth``).

>>> motion = time_optimal(blended(waypoints, crane.max_speed, blends), crane)
>>> q, v = motion.sample(np.arange(0.0, motion.duration, 0.5))
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PPoly

from liftpath.crane.motion import wrap

GRID_PER_S = 4.0
"""TOPP-RA grid points per second of scaled path length (a straight piece at top speed)"""
MIN_GRID = 40
"""grid points of the shortest path"""
PER_PIECE = 8
"""grid intervals in every piece at least"""
CHECK_POINTS = 4
"""points inside every grid interval at which the speed limit is checked"""
MIN_BLEND_S = 1e-3
"""[scaled s] the least blend: a corner where the crane all but stops (TOPP-RA needs a path whose
tangent is continuous; at a sharp corner it would jump the speed)"""
LIMIT_MARGIN = 1e-4
"""relative margin under the limits with which a motion is slowed to fit them"""


@dataclass(frozen=True)
class BlendedPath:
    """A C¹ path in scaled q (q / top speeds): straight pieces and quadratic blends."""

    poly: PPoly
    """s -> scaled q (3,), s in [0, length] (3c for c cranes)"""
    scale: np.ndarray
    """(3,) the top speeds that scale each axis"""

    @property
    def dof(self) -> int:
        return len(self.scale)

    @property
    def knots(self) -> np.ndarray:
        """the pieces' boundaries in s"""
        return self.poly.x

    @property
    def length(self) -> float:
        return float(self.poly.x[-1])


def _line(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    length = float(np.linalg.norm(b - a))
    return np.stack([np.zeros_like(a), (b - a) / length, a]), length


def _bezier(a: np.ndarray, corner: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """A quadratic Bézier from a to b with its control point at the corner, |a - corner| =
    |b - corner| = ell, over s in [0, 2 ell]: its tangent is then of unit length at both ends,
    as on the straight pieces, so that q'(s) is continuous and the speeds never jump."""
    length = 2.0 * float(np.linalg.norm(corner - a))
    return np.stack([(a - 2 * corner + b) / length**2, 2 * (corner - a) / length, a]), length


def blended(waypoints: np.ndarray, scale: np.ndarray, blends: np.ndarray) -> BlendedPath:
    """The path through waypoints (k, 3) (slew unwrapped; or (k, 3c) for c cranes at once, each
    crane's slew, trolley and hook in turn), corner i rounded off by a blend that
    leaves each of its segments ``blends[i]`` seconds (scaled length) from the corner, at most
    half the segment and at least ``MIN_BLEND_S``, where the crane all but stops."""
    scale = np.asarray(scale, float)
    w = np.asarray(waypoints, float) / scale
    keep = np.r_[True, np.linalg.norm(np.diff(w, axis=0), axis=1) > 1e-9]
    w, blends = w[keep], np.asarray(blends, float)[keep]
    if len(w) < 2:
        raise ValueError("blended: a path needs two distinct waypoints")
    pieces, at = [], w[0]
    for i in range(1, len(w) - 1):
        d_in, d_out = w[i] - w[i - 1], w[i + 1] - w[i]
        n_in, n_out = np.linalg.norm(d_in), np.linalg.norm(d_out)
        bend = 1.0 - float(d_in @ d_out) / (n_in * n_out)
        ell = min(max(blends[i], MIN_BLEND_S), 0.5 * n_in, 0.5 * n_out)
        if bend <= 1e-12:  # no corner at all
            pieces.append(_line(at, w[i]))
            at = w[i]
            continue
        a, b = w[i] - ell * d_in / n_in, w[i] + ell * d_out / n_out
        if np.linalg.norm(a - at) > 1e-9:
            pieces.append(_line(at, a))
        pieces.append(_bezier(a, w[i], b))
        at = b
    pieces.append(_line(at, w[-1]))
    x = np.r_[0.0, np.cumsum([length for _, length in pieces])]
    return BlendedPath(PPoly(np.stack([c for c, _ in pieces], 1), x), scale)


@dataclass(frozen=True)
class Smooth:
    """A motion along a blended path: path speed sd at grid points s, constant path acceleration
    between them (TOPP-RA's parameterisation), slowed by ``stretch`` to fit the limits."""

    path: BlendedPath
    s: np.ndarray
    """(N,) grid points"""
    t: np.ndarray
    """(N,) the time at each grid point [s]"""
    sd: np.ndarray
    """(N,) path speed at each grid point [1/s]"""
    v_max: np.ndarray
    a_max: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def time_at(self, s: np.ndarray) -> np.ndarray:
        """The times [s] at which the motion passes path positions s (grid points among them)."""
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.s) - 2)
        ds = np.asarray(s, float) - self.s[i]
        a, b = self.sd[i], self.sd[i + 1]
        span = self.s[i + 1] - self.s[i]
        # constant acceleration: the mean speed over ds is (sd_i + sd(s)) / 2
        sd_at = np.sqrt(np.maximum(a * a + (b * b - a * a) * ds / span, 0.0))
        return self.t[i] + np.where(ds > 0, 2.0 * ds / np.maximum(a + sd_at, 1e-12), 0.0)

    def _params(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2)
        dt = t - self.t[i]
        span = np.maximum(self.t[i + 1] - self.t[i], 1e-12)
        u = (self.sd[i + 1] - self.sd[i]) / span
        s = self.s[i] + self.sd[i] * dt + 0.5 * u * dt * dt
        return np.minimum(s, self.s[i + 1]), self.sd[i] + u * dt, u

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """q (T, 3) (slew wrapped) and velocity (T, 3) at times t; at rest outside the motion."""
        s, sd, _ = self._params(t)
        scale = self.path.scale
        q = self.path.poly(s) * scale
        q[:, 0::3] = wrap(q[:, 0::3])  # every crane's slew
        return q, self.path.poly(s, 1) * sd[:, None] * scale

    def acceleration(self, t: np.ndarray) -> np.ndarray:
        """(T, 3) the axes' accelerations at times t."""
        s, sd, u = self._params(t)
        p = self.path.poly
        return (p(s, 2) * sd[:, None] ** 2 + p(s, 1) * u[:, None]) * self.path.scale


@dataclass(frozen=True)
class CraneView:
    """One crane's axes of a motion of several cranes (``Smooth`` over 3c axes)."""

    motion: Smooth
    crane: int
    """which crane of the motion (its axes 3 crane ... 3 crane + 2)"""

    @property
    def duration(self) -> float:
        return self.motion.duration

    @property
    def v_max(self) -> np.ndarray:
        return self.motion.v_max[3 * self.crane : 3 * self.crane + 3]

    @property
    def a_max(self) -> np.ndarray:
        return self.motion.a_max[3 * self.crane : 3 * self.crane + 3]

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cols = slice(3 * self.crane, 3 * self.crane + 3)
        q, v = self.motion.sample(t)
        return q[:, cols], v[:, cols]


def _path_for_toppra(path: BlendedPath) -> object:
    import toppra

    class Geometric(toppra.interpolator.AbstractGeometricPath):
        derivatives = (path.poly, path.poly.derivative(), path.poly.derivative(2))

        def __call__(self, s: np.ndarray, order: int = 0) -> np.ndarray:
            return self.derivatives[order](s)

        @property
        def dof(self) -> int:
            return path.dof

        @property
        def path_interval(self) -> np.ndarray:
            return np.array([0.0, path.length])

        @property
        def waypoints(self) -> None:
            return None

    return Geometric()


def _grid(path: BlendedPath) -> np.ndarray:
    """Grid points: evenly spaced, every piece boundary among them and ``PER_PIECE`` intervals in
    every piece at least (a small blend turns sharply: its accelerations need their own points)."""
    n = max(MIN_GRID, math.ceil(path.length * GRID_PER_S))
    knots = path.knots
    pieces = knots[:-1, None] + np.diff(knots)[:, None] * np.linspace(0, 1, PER_PIECE + 1)
    return np.unique(np.concatenate([np.linspace(0.0, path.length, n + 1), pieces.ravel()]))


def time_optimal(path: BlendedPath, a_max: np.ndarray) -> Smooth:
    """The fastest motion along a blended path from rest to rest within the axes' top speeds
    (the path's scale) and accelerations ``a_max`` (3,) (3c for c cranes moving together)."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    logging.getLogger("toppra").setLevel(logging.ERROR)
    v_max, a_max = path.scale, np.asarray(a_max, float)
    ones = np.ones(path.dof)
    grid = _grid(path)
    constraints = [
        toppra.constraint.JointVelocityConstraint(np.stack([-ones, ones], 1)),
        toppra.constraint.JointAccelerationConstraint(np.stack([-a_max / v_max, a_max / v_max], 1)),
    ]
    solver = toppra.algorithm.TOPPRA(
        constraints, _path_for_toppra(path), gridpoints=grid, solver_wrapper="seidel"
    )
    _, sd, _ = solver.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise ValueError("time_optimal: TOPP-RA found no parameterisation of the path")
    sd = np.maximum(sd, 0.0)
    t = np.r_[0.0, np.cumsum(2.0 * np.diff(grid) / np.maximum(sd[:-1] + sd[1:], 1e-12))]
    motion = Smooth(path, grid, t, sd, v_max, a_max)
    return _within_limits(motion)


def _within_limits(motion: Smooth) -> Smooth:
    """The motion slowed uniformly (time x k, speeds / k, accelerations / k²) by the least k >= 1
    that keeps every axis within its limits."""
    t = motion.t
    inside = (t[:-1, None] + np.diff(t)[:, None] * np.linspace(0, 1, CHECK_POINTS + 2)).ravel()
    _, v = motion.sample(inside)
    speed = np.max(np.abs(v) / motion.v_max)
    # the acceleration is linear in s within an interval: its extremes are at the ends
    eps = 1e-9 * np.maximum(np.diff(t), 1e-9)
    ends = np.concatenate([t[:-1] + eps, t[1:] - eps])
    accel = np.max(np.abs(motion.acceleration(ends)) / motion.a_max)
    k = max(1.0, speed, math.sqrt(accel)) * (1.0 + LIMIT_MARGIN)
    return Smooth(motion.path, motion.s, motion.t * k, motion.sd / k, motion.v_max, motion.a_max)


# A LIFT: TWO HALVES, EACH FROM REST TO REST

RISE_M = 3.0
"""[m] how far above its pre-pick or pre-place point a vertical approach starts at most: the
blend into it stays above that point, so the module enters the corridor vertically"""
SHRINK_TRIES = 6
"""blends halved (each time the one nearest where the certificate failed) before giving up"""


@dataclass(frozen=True)
class Half:
    """One half of a lift as a polyline with its vertical approaches marked."""

    waypoints: np.ndarray
    """(k, 3) slew unwrapped"""
    caps: np.ndarray
    """(k,) the largest blend at each waypoint [scaled s]; 0 at the ends"""
    vertical_start: bool
    """the first piece is a vertical approach (the hoist off the pick point); the last always is
    one (down to the pick or set-down point)"""


def _rise(crane: object, pre: np.ndarray, rise: float) -> np.ndarray:
    return np.array([pre[0], pre[1], max(crane.hook_range[0], pre[2] - rise)])


def _junction(
    certify: object, crane: object, pre: np.ndarray, neighbour: np.ndarray
) -> tuple[np.ndarray, float]:
    """The highest point over ``pre`` (up to RISE_M) from which the way to ``neighbour`` and the
    way down to ``pre`` are both certified, and how far above ``pre`` it is."""
    for rise in (RISE_M, RISE_M / 2, RISE_M / 4):
        top = _rise(crane, pre, rise)
        up = pre[2] - top[2]
        if up > 1e-3 and certify(np.stack([top, pre])) and certify(np.stack([neighbour, top])):
            return top, up
    return pre, 0.0


def approach_half(
    certify: object,
    crane: object,
    path: np.ndarray,
    pick: tuple[np.ndarray, np.ndarray] | None,
    place: tuple[np.ndarray, np.ndarray],
) -> Half:
    """A half of a lift: the travel path (pre-point to pre-point, certified by ``certify``) with
    its vertical approaches, the hoist off the pick point first when ``pick`` = (pre, q) is given,
    down to ``place`` = (pre, q) at its end, each raised to its junction."""
    from liftpath.plan.timing import unwrap_path

    points = [np.asarray(p, float) for p in path]
    v_hoist = float(crane.max_speed[2])
    caps = [np.inf] * (len(points) + 1)
    pre, q = place
    points[-1], up = _junction(certify, crane, pre, points[-2])
    points.append(q)
    caps[-2] = up / v_hoist
    if pick is not None:  # after the end's junction, so that a two-point path's middle is checked
        pre, q = pick
        points[0], up = _junction(certify, crane, pre, points[1])
        points.insert(0, q)
        caps.insert(0, 0.0)
        caps[1] = up / v_hoist
    caps[0] = caps[-1] = 0.0
    wp = unwrap_path(np.stack(points))
    return Half(wp, np.asarray(caps, float), pick is not None)


def smooth_half(
    half: Half, crane: object, certify_timed: object
) -> tuple[Smooth, object, tuple[tuple[float, float], ...]]:
    """The fastest certified motion of a half: blends as large as allowed, the one nearest a
    failure halved until the timed certificate passes. Returns the motion (None when no blend
    passes: the caller keeps the polyline, timed rest to rest), its certificate and its
    vertical approaches' times."""
    scale = np.asarray(crane.max_speed, float)
    a_max = np.asarray(crane.max_accel, float)
    blends = np.maximum(half.caps, MIN_BLEND_S)
    inner = np.arange(1, len(blends) - 1)
    for _ in range(SHRINK_TRIES + 1):
        motion = time_optimal(blended(half.waypoints, scale, blends), a_max)
        knots = motion.time_at(motion.path.knots)
        exempt = [(float(knots[-2]), motion.duration)]
        if half.vertical_start:
            exempt.insert(0, (0.0, float(knots[1])))
        cert = certify_timed(motion, tuple(exempt))
        if cert.ok:
            return motion, cert, tuple(exempt)
        q_bad = motion.sample([cert.bad_time])[0][0]
        gap = half.waypoints[inner] - q_bad
        gap[:, 0] = wrap(gap[:, 0])
        shrinkable = blends[inner] > MIN_BLEND_S
        if not shrinkable.any():
            break
        far = np.where(shrinkable, np.linalg.norm(gap / scale, axis=1), np.inf)
        i = inner[int(np.argmin(far))]
        blends[i] = 0.5 * min(blends[i], half_segment(half.waypoints, scale, i))
        if blends[i] < 0.05:
            blends[i] = MIN_BLEND_S
    return None, cert, ()


def half_segment(waypoints: np.ndarray, scale: np.ndarray, i: int) -> float:
    w = waypoints / scale
    return 0.5 * min(np.linalg.norm(w[i] - w[i - 1]), np.linalg.norm(w[i + 1] - w[i]))
