"""Motion-time physics of one crane: rest-to-rest trapezoids, the lift's lower bounds, and the
limits of a synchronised straight move.

Every rest-to-rest move is a trapezoidal velocity profile (accelerate at the limit, cruise at
most at top speed, brake at the limit; a triangle where the move is too short to reach top speed).
Within a straight move the three axes are synchronised: one path parameter s goes from 0 to 1 on a
trapezoid whose speed and acceleration limits are the tightest of the axes' (v_i / |Δq_i|,
a_i / |Δq_i|), so all three start and arrive together and no axis exceeds its limits.

``lower_bound_time`` is the reference of every benchmark table: a lift's time when each axis runs
at its limits with no obstacles, the axes in parallel. ``corridor_bound_time`` adds the vertical
approaches through the corridors. The environment's evaluation, the planners, the benchmark and
the report all measure lifts against them.
"""

from __future__ import annotations

import math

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
