"""Rest-to-rest timing, the lower bound, and chains of timed motions.

Lifts are timed without stops by ``plan.smooth`` (TOPP-RA along blended paths); this module
times a path rest to rest (the joint planner's segments, and the fallback where no blend
certifies), gives the lower bound every benchmark compares with, and chains timed motions.

Every rest-to-rest move is a trapezoidal velocity profile (accelerate at the limit, cruise at
most at top speed, brake at the limit; a triangle where the move is too short to reach top speed).
Along a path the crane stops at every waypoint, and within a segment the three axes are
synchronised: one path parameter s goes from 0 to 1 on a trapezoid whose speed and acceleration
limits are the tightest of the axes' (v_i / |Δq_i|, a_i / |Δq_i|), so all three start and arrive
together, no axis exceeds its limits, and q moves on the straight segment between the waypoints:
exactly the motion the certificate checked.

``lower_bound_time`` is the reference of every benchmark table: a lift's time when each axis runs
at its limits with no obstacles, the axes in parallel.

>>> traj = time_path(crane, path)          # path (k, 3)
>>> q, v = traj.sample(np.arange(0, traj.duration, 0.5))
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from liftpath.site.model import Crane, Site


def wrap(angle: np.ndarray | float) -> np.ndarray | float:
    """Angle wrapped to [-π, π)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def trapezoid_time(distance: float, v_max: float, a_max: float) -> float:
    """Least time [s] to move ``distance`` from rest to rest within speed and acceleration."""
    d = abs(float(distance))
    if d == 0.0:
        return 0.0
    if d <= v_max * v_max / a_max:  # triangle: top speed never reached
        return 2.0 * math.sqrt(d / a_max)
    return d / v_max + v_max / a_max


def steps(q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
    """Per-axis change (3,) from q_from to q_to, the slew the short way round."""
    d = np.asarray(q_to, float) - np.asarray(q_from, float)
    d[0] = float(wrap(d[0]))
    return d


axis_time = trapezoid_time


def _limits(crane: Crane | tuple) -> tuple:
    """(top speeds, accelerations) of a Crane, or a (v_max, a_max) pair as it is."""
    return tuple(crane) if isinstance(crane, tuple) else (crane.max_speed, crane.max_accel)


def move_time(crane: Crane | tuple, q_from: np.ndarray, q_to: np.ndarray) -> float:
    """Least time [s] of one rest-to-rest move, axes in parallel, each at its limits.

    ``crane``: a Crane, or a pair (v_max, a_max) of three numbers each.
    """
    d = steps(q_from, q_to)
    v_max, a_max = _limits(crane)
    return max(trapezoid_time(d[i], v_max[i], a_max[i]) for i in range(3))


def lower_bound_time(
    crane: Crane | tuple, q_start: np.ndarray, q_pick: np.ndarray, q_place: np.ndarray
) -> float:
    """The time-optimal lower bound of a lift [s]: the pick leg (start to pick) then the place leg
    (pick to place), each axis trapezoidal at its limits, the axes in parallel, no obstacles.

    >>> lower_bound_time(site.crane("TC1"), start, pick, place)
    """
    return move_time(crane, q_start, q_pick) + move_time(crane, q_pick, q_place)


def axis_time_between(
    distance: float, u_in: float, u_out: float, v_max: float, a_max: float
) -> float:
    """Least time [s] for one axis to move ``distance`` when it may enter the move at up to
    ``u_in`` and leave it at up to ``u_out`` (0: from or to rest), within v_max and a_max."""
    d = abs(float(distance))
    if d == 0.0:
        return 0.0
    # what one acceleration over the whole distance reaches caps the other end's speed
    u_out = min(u_out, math.sqrt(u_in * u_in + 2.0 * a_max * d))
    u_in = min(u_in, math.sqrt(u_out * u_out + 2.0 * a_max * d))
    peak = math.sqrt(a_max * d + 0.5 * (u_in * u_in + u_out * u_out))
    if peak <= v_max:  # speed up to the peak, then slow down: top speed never reached
        return (2.0 * peak - u_in - u_out) / a_max
    return d / v_max + ((v_max - u_in) ** 2 + (v_max - u_out) ** 2) / (2.0 * a_max * v_max)


def corridor_bound_time(
    crane: Crane | object,
    q_start: np.ndarray,
    q_pick: np.ndarray,
    q_place: np.ndarray,
    corridor_height: float,
    corridor_radius: float,
    from_corridor: bool = False,
) -> float:
    """A lower bound of a lift [s] that counts its vertical approaches, no obstacles. ``crane``:
    a Crane, or anything with its ``max_speed``, ``max_accel`` and ``hook_range``.

    Every liftpath lift meets the module through its corridors: the empty hook comes down the
    last ``corridor_height`` [m] onto the module, the module rises that far off the pick point
    and comes down that far onto its place, each time drifting at most ``corridor_radius`` [m]
    sideways; ``from_corridor``: the empty hook also rises that far out of the corridor it
    starts in (a storey's crane at its last set-down). So on each half of the lift (start to
    pick, pick to place) the slew and the trolley make their moves, less the drift each
    corridor allows, outside the time the hoist needs to cover the corridors, and the hoist
    makes its whole move; each half is as long as the slower of the two, every axis at its
    limits. It is never below ``lower_bound_time``, and a lift faster than it has left a
    corridor sideways.

    >>> corridor_bound_time(site.crane("TC1"), start, pick, place, 4.0, 0.5)
    """
    v_max, a_max = np.asarray(crane.max_speed, float), np.asarray(crane.max_accel, float)
    q_start, q_pick, q_place = (np.asarray(q, float) for q in (q_start, q_pick, q_place))

    def corridor(q: np.ndarray) -> tuple[float, np.ndarray]:
        """The hoist's least time in the corridor at q, and how far the slew [rad] and the
        trolley [m] may drift there."""
        rise = min(corridor_height, float(q[2]) - crane.hook_range[0])
        drift = np.array([corridor_radius / max(float(q[1]), corridor_radius), corridor_radius])
        return axis_time_between(rise, v_max[2], 0.0, v_max[2], a_max[2]), drift

    def half(q_from: np.ndarray, q_to: np.ndarray, ends: tuple) -> float:
        d = np.abs(steps(q_from, q_to))
        (t_in, drift_in), (t_out, drift_out) = ends
        # the fastest the slew and the trolley can be at a corridor's edge, having drifted there
        u_in, u_out = (
            np.minimum(v_max[:2], np.sqrt(2 * a_max[:2] * x)) for x in (drift_in, drift_out)
        )
        outside = max(
            axis_time_between(
                max(0.0, d[i] - drift_in[i] - drift_out[i]), u_in[i], u_out[i], v_max[i], a_max[i]
            )
            for i in range(2)
        )
        return max(trapezoid_time(d[2], v_max[2], a_max[2]), t_in + t_out + outside)

    at_start = corridor(q_start) if from_corridor else (0.0, np.zeros(2))
    at_pick = corridor(q_pick)
    return float(
        half(q_start, q_pick, (at_start, at_pick))
        + half(q_pick, q_place, (at_pick, corridor(q_place)))
    )


def lift_bounds(
    site: Site,
    crane: Crane,
    q_start: np.ndarray,
    q_pick: np.ndarray,
    q_place: np.ndarray,
    from_corridor: bool = False,
) -> tuple[float, float]:
    """A lift's time-optimal lower bound [s] (pick leg then place leg) and its corridor bound
    (the same with the vertical approaches through the corridors; ``from_corridor``: the crane
    starts at its last set-down)."""
    rules = site.rules
    start = np.asarray(q_start, float)
    corridor = corridor_bound_time(
        crane,
        start,
        q_pick,
        q_place,
        rules.corridor_height_m,
        rules.corridor_radius_m,
        from_corridor,
    )
    return lower_bound_time(crane, start, q_pick, q_place), corridor


def sync_limits(delta: np.ndarray, v_max: np.ndarray, a_max: np.ndarray) -> tuple[float, float]:
    """Speed and acceleration limits [1/s, 1/s²] of the path parameter s in [0, 1] of a straight
    move q = q_a + s Δ: the tightest axis sets each (every axis stays within its own limits)."""
    d = np.abs(np.asarray(delta, float))
    moving = d > 1e-12
    if not moving.any():
        return math.inf, math.inf
    return float(np.min(v_max[moving] / d[moving])), float(np.min(a_max[moving] / d[moving]))


def sync_time(delta: np.ndarray, v_max: np.ndarray, a_max: np.ndarray) -> float:
    """Time [s] of a straight, synchronised rest-to-rest move by ``delta`` (3,)."""
    sigma, alpha = sync_limits(delta, v_max, a_max)
    return 0.0 if math.isinf(sigma) else trapezoid_time(1.0, sigma, alpha)


def _path_parameter(
    sigma: float, alpha: float, T: float, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """s(t) and ds/dt of the trapezoid from 0 to 1 in time T under (sigma, alpha)."""
    t = np.clip(t, 0.0, T)
    ta = min(sigma / alpha, 0.5 * T)
    peak = alpha * ta
    acc, dec = t < ta, t > T - ta
    s = np.where(acc, 0.5 * alpha * t * t, peak * (t - 0.5 * ta))
    ds = np.where(acc, alpha * t, peak)
    tb = T - t
    s = np.where(dec, 1.0 - 0.5 * alpha * tb * tb, s)
    ds = np.where(dec, alpha * tb, ds)
    return np.clip(s, 0.0, 1.0), ds


@dataclass(frozen=True)
class Trajectory:
    """A timed path: rest-to-rest synchronised trapezoids between waypoints, holds allowed."""

    waypoints: np.ndarray  # (k, 3) q at each waypoint (slew unwrapped, so steps are explicit)
    times: np.ndarray  # (k,) arrival time at each waypoint [s]; equal q, later time = a wait
    v_max: np.ndarray  # (3,)
    a_max: np.ndarray  # (3,)
    limits: np.ndarray | None = None
    """(k-1, 2) path-parameter speed and acceleration limits per segment where another crane's
    segment sets them (a joint move); None: each segment's own (``sync_limits``)"""

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """q (T, 3) (slew wrapped) and velocity (T, 3) at times t; at rest outside [0, duration]."""
        t = np.asarray(t, float)
        q = np.repeat(self.waypoints[-1][None], len(t), 0).astype(float)
        v = np.zeros((len(t), 3))
        seg = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 1)
        for i in range(len(self.times) - 1):
            mask = seg == i
            d = self.waypoints[i + 1] - self.waypoints[i]
            if not mask.any() or not np.any(d):
                q[mask] = self.waypoints[i]
                continue
            if self.limits is not None:
                sigma, alpha = self.limits[i]
            else:
                sigma, alpha = sync_limits(d, self.v_max, self.a_max)
            T = self.times[i + 1] - self.times[i]
            s, ds = _path_parameter(sigma, alpha, T, t[mask] - self.times[i])
            q[mask] = self.waypoints[i] + s[:, None] * d
            v[mask] = ds[:, None] * d
        q[t < self.times[0]] = self.waypoints[0]
        q[:, 0] = wrap(q[:, 0])
        return q, v

    def with_wait(self, index: int, wait: float) -> Trajectory:
        """The same path with a hold of ``wait`` seconds at waypoint ``index``."""
        wp = np.insert(self.waypoints, index + 1, self.waypoints[index], 0)
        times = np.insert(self.times, index + 1, self.times[index])
        times[index + 1 :] += wait
        limits = None
        if self.limits is not None:
            limits = np.insert(self.limits, index, [1.0, 1.0], 0)
        return Trajectory(wp, times, self.v_max, self.a_max, limits)


@dataclass(frozen=True)
class Chain:
    """Motions one after the other, each starting where the last one ends, after a wait at the
    start. A motion is anything with ``duration`` and ``sample(t) -> (q, v)`` on its own clock
    (a ``Trajectory``, a ``plan.smooth.Smooth``)."""

    parts: tuple
    v_max: np.ndarray
    a_max: np.ndarray
    delay: float = 0.0

    @property
    def times(self) -> np.ndarray:
        """(parts + 1,) when each part starts, and when the last ends [s]"""
        return self.delay + np.r_[0.0, np.cumsum([p.duration for p in self.parts])]

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """q (T, 3) (slew wrapped) and velocity (T, 3) at times t; at rest outside the chain."""
        t = np.asarray(t, float)
        starts = self.times
        part = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.parts) - 1)
        q, v = np.zeros((len(t), 3)), np.zeros((len(t), 3))
        for i, p in enumerate(self.parts):
            mask = part == i
            if mask.any():
                q[mask], v[mask] = p.sample(np.maximum(t[mask] - starts[i], 0.0))
        v[t < self.delay] = 0.0
        return q, v

    def with_wait(self, index: int, wait: float) -> Chain:
        """The same chain with a hold of ``wait`` seconds at its start (``index`` 0 only)."""
        if index != 0:
            raise ValueError("Chain.with_wait: a chain waits at its start only")
        return Chain(self.parts, self.v_max, self.a_max, self.delay + wait)


def unwrap_path(path: np.ndarray) -> np.ndarray:
    """A path (k, 3) with each slew step the short way round (slew may leave [-π, π))."""
    path = np.array(path, float)
    for i in range(1, len(path)):
        path[i, 0] = path[i - 1, 0] + wrap(path[i, 0] - path[i - 1, 0])
    return path


def time_path(crane: Crane, path: np.ndarray, start_time: float = 0.0) -> Trajectory:
    """The timed trajectory of a path (k, 3): rest to rest at each waypoint, axes synchronised."""
    wp = unwrap_path(path)
    v_max, a_max = np.asarray(crane.max_speed, float), np.asarray(crane.max_accel, float)
    times = [start_time]
    for i in range(1, len(wp)):
        times.append(times[-1] + sync_time(wp[i] - wp[i - 1], v_max, a_max))
    keep = np.r_[True, np.diff(times) > 1e-9]  # drop repeated waypoints
    return Trajectory(wp[keep], np.asarray(times)[keep], v_max, a_max)


def concat(parts: list[Trajectory]) -> Trajectory:
    """Trajectories one after the other (each starts where the last one ends)."""
    wp, times, t0 = [parts[0].waypoints[:1]], [np.zeros(1)], 0.0
    limits = []
    for p in parts:
        own = [
            sync_limits(p.waypoints[i + 1] - p.waypoints[i], p.v_max, p.a_max)
            for i in range(len(p.waypoints) - 1)
        ]
        limits.append(np.asarray(own if p.limits is None else p.limits, float).reshape(-1, 2))
        shift = 2 * np.pi * round((wp[-1][-1, 0] - p.waypoints[0, 0]) / (2 * np.pi))
        w = p.waypoints.copy()
        w[:, 0] += shift  # keep the slew continuous
        wp.append(w[1:])
        times.append(t0 + p.times[1:] - p.times[0])
        t0 = times[-1][-1] if len(times[-1]) else t0
    return Trajectory(
        np.concatenate(wp),
        np.concatenate(times),
        parts[0].v_max,
        parts[0].a_max,
        np.concatenate(limits),
    )
