"""Rest-to-rest timing along a path, and chains of timed motions.

Lifts are timed without stops by ``plan.smooth`` (TOPP-RA along blended paths); this module
times a path rest to rest (the joint planner's segments, and the fallback where no blend
certifies) and chains timed motions. Along a path the crane stops at every waypoint, and within a
segment the three axes are synchronised (``liftpath.crane.motion.sync_limits``), so q moves on the
straight segment between the waypoints: exactly the motion the certificate checked.

>>> traj = time_path(crane, path)          # path (k, 3)
>>> q, v = traj.sample(np.arange(0, traj.duration, 0.5))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from liftpath.crane.motion import sync_limits, sync_time, wrap
from liftpath.site.model import Crane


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


@dataclass(frozen=True)
class Sampled:
    """A motion known at its samples (a policy's rollout at the control step), linear between
    them: the configuration the environment checked at each sample, on its own clock."""

    t: np.ndarray  # (k,) sample times [s], from 0, k >= 2
    q: np.ndarray  # (k, 3) q at each (slew unwrapped)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """q (T, 3) (slew wrapped) and velocity (T, 3) at times t; at rest outside the samples."""
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        q = np.stack([np.interp(t, self.t, self.q[:, i]) for i in range(3)], 1)
        seg = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2)
        v = (self.q[seg + 1] - self.q[seg]) / np.diff(self.t)[seg, None]
        v[t >= self.duration] = 0.0
        q[:, 0] = wrap(q[:, 0])
        return q, v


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
