"""Time along lift paths: the time-optimal lower bound of a lift.

``lower_bound_time(crane, q_start, q_pick, q_place)``: each axis (slew, trolley, hoist) moves on
its own at its speed and acceleration limits (a trapezoidal or, for short moves, triangular
profile from rest to rest), the axes in parallel, no obstacles; the hook goes from the start to the
pick point, stops, then to the set-down point. No path can be faster, so a lift's time divided by
this bound is at least 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from liftpath.site.model import Crane


def axis_time(distance: float, v_max: float, a_max: float) -> float:
    """Least time [s] to move ``distance`` from rest to rest at |v| <= v_max, |a| <= a_max."""
    d = abs(distance)
    if d <= v_max**2 / a_max:  # triangular: never reaches top speed
        return 2.0 * math.sqrt(d / a_max)
    return d / v_max + v_max / a_max


def _wrapped(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def move_time(
    q_from: Sequence[float], q_to: Sequence[float], v_max: Sequence[float], a_max: Sequence[float]
) -> float:
    """Least time [s] between two configurations (φ, r, h), the slew the short way round."""
    deltas = (_wrapped(q_to[0] - q_from[0]), q_to[1] - q_from[1], q_to[2] - q_from[2])
    return max(axis_time(d, v, a) for d, v, a in zip(deltas, v_max, a_max, strict=True))


def lower_bound_time(
    crane: Crane | tuple[Sequence[float], Sequence[float]],
    q_start: Sequence[float],
    q_pick: Sequence[float],
    q_place: Sequence[float],
) -> float:
    """Time-optimal lower bound [s] of one lift: start -> pick, then pick -> place.

    ``crane``: a Crane (its ``max_speed`` and ``max_accel``, SI) or a pair (v_max, a_max) of
    three numbers each. Example: a crane slewing 90° at 0.1 rad/s (0.05 rad/s²) with nothing
    else to do needs ``pi/2 / 0.1 + 0.1 / 0.05`` = 17.7 s per move.
    """
    v_max, a_max = _limits(crane)
    return move_time(q_start, q_pick, v_max, a_max) + move_time(q_pick, q_place, v_max, a_max)


def _limits(crane: object) -> tuple[Sequence[float], Sequence[float]]:
    if isinstance(crane, tuple):
        return crane
    return tuple(crane.max_speed), tuple(crane.max_accel)
