"""One lift, leg by leg: what every planner is asked to solve and how its paths become a lift.

A lift of module m by crane k, from the crane's configuration q_start:

1. travel empty from q_start to the pre-pick configuration (over the pick point, the load's bottom
   just above the top of the approach corridor): a planner's job;
2. lower the empty hook onto the pick point, pick, hoist back to pre-pick (vertical, certified by
   swept boxes);
3. travel loaded from pre-pick to pre-place: a planner's job;
4. lower the module into place and release it (vertical, swept boxes).

Travel legs are planned with the modules waiting on the trucks as obstacles (the own one too while
the hook is empty) and every other crane at rest; each planner's path is shortened (every shortcut
certified) and certified again before it is kept. A leg that finds no certified path within its
time budget fails the lift: no lift is ever returned through an obstacle. The two halves of the
lift (start to pick, pick to set-down) are then blended and timed by TOPP-RA (``plan.smooth``)
and certified again as timed motions.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from liftpath.crane.motion import wrap
from liftpath.plan.certificate import (
    Certificate,
    Checker,
    certify_descent,
    certify_motion,
    certify_path,
    certify_segments,
)
from liftpath.plan.smooth import approach_half, smooth_half
from liftpath.plan.timing import Chain, concat, time_path, unwrap_path
from liftpath.site.model import Crane, Site
from liftpath.site.reach import hook_point_for, inverse_kinematics

PRE_APPROACH_M = 0.3
"""height of the load's bottom above the top of the approach corridor at pre-pick and pre-place"""


@dataclass(frozen=True)
class PlanConfig:
    """Every knob of the classical planners, in one place."""

    budget_s: float = 5.0
    """wall-clock budget of one lift, all its legs together [s]"""
    seed: int = 0
    """seed of the sampling planners and the GA"""
    delta_m: float = 0.25
    """largest displacement bound between two certificate samples [m]"""
    astar_resolution: tuple[float, float, float] = (5.0, 3.0, 3.5)
    """A* grid: slew [deg], trolley [m], hook depth [m]"""
    astar_weight: float = 1.0
    """A* heuristic weight: above 1 (weighted A*) the search expands fewer states and its path
    may cost up to that factor more"""
    astar_clearance_weight: float = 2.0
    """A* cost per metre of clearance missing below ``astar_clearance_soft_m`` [s/m]"""
    astar_clearance_soft_m: float = 3.0
    """clearance margin [m] under which A* pays its clearance penalty"""
    rrt_planner: str = "rrtstar"
    """rrtstar, rrtconnect or informed (Informed RRT*)"""
    rrt_improve_s: float = 0.1
    """how long RRT* and Informed RRT* improve a leg's path after finding one [s]"""
    ga_population: int = 16
    """individuals per generation"""
    ga_generations: int = 40
    """generations at most (the budget may end it sooner)"""
    ga_waypoints: int = 4
    """free waypoints between the leg's ends"""
    ga_mutation_sigma: float = 0.15
    """mutation step as a fraction of each axis's range"""
    ga_crossover: float = 0.8
    """probability of blend crossover"""
    ga_patience: int = 3
    """generations without a 1 % better best after which the GA stops"""
    ga_delta_m: float = 1.0
    """largest displacement bound between the samples with which the GA checks its individuals
    [m]: coarser than ``delta_m``, so stricter (a motion passes only with more room to spare)
    and faster; the path it returns is certified at ``delta_m`` like every planner's"""
    ga_weights: tuple[float, float, float, float] = (1.0, 0.2, 50.0, 2.0)
    """fitness weights: time [1/s], energy [1/MJ], clearance penalty [1/m], smoothness [1/rad]"""


@dataclass
class LegProblem:
    """One travel leg for a planner: crane k from q_from to q_to in the checker's scene."""

    checker: Checker
    k: int
    q_from: np.ndarray
    q_to: np.ndarray
    deadline: float
    config: PlanConfig

    @property
    def crane(self) -> Crane:
        return self.checker.scene.site.cranes[self.k]

    def bounds(self) -> np.ndarray:
        """(3, 2) lower and upper bounds of (slew, trolley, hook depth)."""
        c = self.crane
        return np.array([[-np.pi, np.pi], list(c.trolley_range), list(c.hook_range)])

    def margins(self, q: np.ndarray) -> np.ndarray:
        """(B,) least rule margin [m] at configurations q (B, 3); -inf out of range."""
        m = self.checker.margins(self.k, np.asarray(q, float))
        return np.where(self.checker.in_range(self.k, q), m, -np.inf)

    def certify(self, path: np.ndarray) -> Certificate:
        return certify_path(self.checker, self.k, np.asarray(path, float), self.config.delta_m)

    def unwrapped_ends(self) -> tuple[np.ndarray, np.ndarray]:
        """q_from and q_to with the slew of q_to the short way round from q_from's."""
        b = np.array(self.q_to, float)
        b[0] = self.q_from[0] + float(wrap(b[0] - self.q_from[0]))
        return np.array(self.q_from, float), b

    def time_left(self) -> float:
        return self.deadline - time.perf_counter()


LegPlanner = Callable[[LegProblem], np.ndarray | None]


SHORTCUT_CANDIDATES = 8
"""later waypoints tried at once from each kept one when a path is shortened"""


def shortcut(problem: LegProblem, path: np.ndarray) -> np.ndarray:
    """Shorten a certified path greedily: from each kept waypoint straight on to the farthest of
    several later ones whose motion certifies (all of them in one batched query), in budget."""
    path = unwrap_path(path)
    kept, i = [0], 0
    last = len(path) - 1
    while i < last:
        if i + 2 > last or problem.time_left() <= 0:
            kept += list(range(i + 1, len(path)))
            break
        # the farthest first, the next one excluded: SHORTCUT_CANDIDATES spread in between
        later = np.unique(np.linspace(i + 2, last, SHORTCUT_CANDIDATES).round().astype(int))[::-1]
        ok = certify_segments(
            problem.checker,
            problem.k,
            np.repeat(path[i][None], len(later), 0),
            path[later],
            problem.config.delta_m,
        )
        i = int(later[np.argmax(ok)]) if ok.any() else i + 1
        kept.append(i)
    return path[kept]


@dataclass(frozen=True)
class LiftPoints:
    q_pick: np.ndarray
    q_place: np.ndarray
    pre_pick: np.ndarray
    pre_place: np.ndarray


def lift_points(site: Site, crane: Crane, module_id: str) -> LiftPoints:
    """Pick and place configurations and the pre-pick and pre-place ones over them."""
    m = site.module(module_id)
    rules = site.rules

    def pre(pose: object, q: np.ndarray) -> np.ndarray:
        bottom = pose.position[2] + rules.corridor_height_m + PRE_APPROACH_M
        hook_z = bottom + m.size[2] + crane.geometry.rigging_height
        h = max(crane.hook_range[0], crane.jib_height - hook_z)
        return np.array([q[0], q[1], min(h, q[2])])

    q_pick = inverse_kinematics(crane, hook_point_for(crane, m, m.pick))
    q_place = inverse_kinematics(crane, hook_point_for(crane, m, m.place))
    return LiftPoints(q_pick, q_place, pre(m.pick, q_pick), pre(m.place, q_place))


@dataclass
class LiftResult:
    """A lift's timed trajectory (or why there is none) and what it cost to find."""

    crane: str
    module: str
    ok: bool
    trajectory: Chain | None = None
    """the timed lift: a ``Chain`` of timed motions"""
    t_pick: float = 0.0
    t_release: float = 0.0
    reason: str = ""
    planning_time_s: float = 0.0
    path_length: float = 0.0
    """of the hook [m], along both travel legs and the approaches"""
    min_external_m: float = float("inf")
    min_internal_m: float = float("inf")
    stats: dict = field(default_factory=dict)


def plan_lift(
    site: Site,
    k: int,
    module_id: str,
    q_start: np.ndarray,
    checkers: tuple[Checker, Checker],
    planner: LegPlanner,
    config: PlanConfig,
) -> LiftResult:
    """Plan crane k's lift of ``module_id`` from q_start. ``checkers``: the empty leg's scene and
    the loaded leg's scene (see ``liftpath.plan.coordinate``). The certified paths become a
    smooth, time-optimal lift (``smooth_lift``); the planning time includes that."""
    t0 = time.perf_counter()
    crane = site.cranes[k]
    pts = lift_points(site, crane, module_id)
    result = LiftResult(crane.id, module_id, False)
    paths = []
    checks = [
        (checkers[0], q_start, pts.pre_pick, 0.5),
        (checkers[1], pts.pre_pick, pts.pre_place, 1.0),
    ]
    approaches = [
        certify_descent(checkers[0], k, pts.pre_pick, pts.q_pick, 0),
        certify_descent(checkers[1], k, pts.pre_pick, pts.q_pick, 0),
        certify_descent(checkers[1], k, pts.pre_place, pts.q_place, 1),
    ]
    for name, cert in zip(("empty approach", "pick hoist", "set-down"), approaches, strict=True):
        if not cert.ok:
            result.reason = f"{name}: {cert.reason}"
            result.planning_time_s = time.perf_counter() - t0
            return result
    certs = []
    for checker, qa, qb, share in checks:
        left = config.budget_s - (time.perf_counter() - t0)
        deadline = time.perf_counter() + share * left
        problem = LegProblem(
            checker, k, np.asarray(qa, float), np.asarray(qb, float), deadline, config
        )
        ends = problem.margins(np.stack([qa, qb]))
        if ends[0] < 0 or ends[1] < 0:
            result.reason = "a leg starts or ends in breach of a rule"
            break
        path = planner(problem)
        if path is None:
            result.reason = "no certified path within the budget"
            break
        path = shortcut(problem, path)
        cert = problem.certify(path)
        if not cert.ok:  # a planner's path must pass the certificate as a whole
            result.reason = f"path not certified: {cert.reason}"
            break
        paths.append(unwrap_path(path))
        certs.append(cert)
    if len(paths) < 2:
        result.planning_time_s = time.perf_counter() - t0
        return result
    traj, t_pick, timed = smooth_lift(checkers, k, crane, pts, paths, config.delta_m)
    result.planning_time_s = time.perf_counter() - t0
    result.ok = True
    result.trajectory = traj
    result.t_pick, result.t_release = t_pick, traj.duration
    result.path_length = hook_length(crane, traj)
    travel = [c.min_external for c in certs] + [c.min_external for c in timed]
    result.min_external_m = min(travel)  # travel (rule: 0.6 m)
    result.min_internal_m = min(c.min_internal for c in certs + timed + approaches)
    result.stats = {
        "approach_min_clearance_m": min(c.min_external for c in approaches),
        "waypoints": sum(len(p) for p in paths),
        "states_checked": sum(c.samples for c in certs + timed),
    }
    return result


def smooth_lift(
    checkers: tuple[Checker, Checker],
    k: int,
    crane: Crane,
    pts: LiftPoints,
    paths: list[np.ndarray],
    delta: float,
) -> tuple[Chain, float, list[Certificate]]:
    """A lift's two halves (start to pick, pick to set-down) blended and timed optimally
    (``plan.smooth``), each certified as timed; the chain, the pick's time and the certificates
    of the blended motions."""
    halves = []
    for checker, path, pick, place in (
        (checkers[0], paths[0], None, (pts.pre_pick, pts.q_pick)),
        (checkers[1], paths[1], (pts.pre_pick, pts.q_pick), (pts.pre_place, pts.q_place)),
    ):

        def certify(p: np.ndarray, checker: Checker = checker) -> bool:
            return certify_path(checker, k, p, delta).ok

        def certify_timed(motion: object, exempt: tuple, checker: Checker = checker) -> object:
            return certify_motion(checker, k, motion, exempt, delta)

        half = approach_half(certify, crane, path, pick, place)
        motion, cert, _ = smooth_half(half, crane, certify_timed)
        if motion is None:  # no blend certified: the certified polyline, rest to rest
            up = [np.stack([pick[1], pick[0]])] if pick is not None else []
            legs = [*up, path, np.stack(place)]
            motion, cert = concat([time_path(crane, leg) for leg in legs]), None
        halves.append((motion, cert))
    v, a = np.asarray(crane.max_speed, float), np.asarray(crane.max_accel, float)
    chain = Chain(tuple(m for m, _ in halves), v, a)
    return chain, halves[0][0].duration, [c for _, c in halves if c is not None]


def hook_length(crane: Crane, motion: object, dt: float = 0.1) -> float:
    """Length [m] of the hook's path along a timed motion, sampled every dt seconds."""
    q, _ = motion.sample(np.r_[np.arange(0.0, motion.duration, dt), motion.duration])
    x = q[:, 1] * np.cos(q[:, 0])
    y = q[:, 1] * np.sin(q[:, 0])
    pts = np.stack([x, y, -q[:, 2]], -1)
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=-1).sum())


__all__ = ["LegProblem", "LiftResult", "PlanConfig", "lift_points", "plan_lift", "wrap"]
