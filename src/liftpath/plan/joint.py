"""The joint planner: both cranes planned together in their 6-D configuration space.

RRT-Connect (OMPL) in (SO(2) x R²)² plans both cranes' empty travel to their pre-pick
configurations at once, then both loaded travels to pre-place; the cranes pick up at once and set
down at once where the 2 m rule allows it, else one after the other (the second waits over its
pick point). A joint state is valid when both cranes keep the clearance rule and the 2 m rule
holds between them; a joint motion is certified sample by sample with each crane's own
displacement bound for its clearance and the sum of both for the separation. Each joint leg is
blended and timed by TOPP-RA as one six-axis path (``plan.smooth``) and certified as timed
(``certify_joint_motion``); where no blend certifies, each straight 6-D segment is timed with one
path parameter for all six axes, so that both cranes move on the segment that was certified,
start together and arrive together.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from liftpath.crane.motion import lower_bound_time, sync_limits, trapezoid_time, wrap
from liftpath.plan.certificate import (
    Checker,
    certify_descent,
    certify_joint_motion,
    certify_timed,
    corridor_risk,
    displacement,
    reach_radius,
)
from liftpath.plan.coordinate import Outcome, _timed_samples, to_lift_plan, verify, warm_up
from liftpath.plan.lift import LiftResult, PlanConfig, hook_length, lift_points
from liftpath.plan.rrt import seeded_ompl, trolley_hook_space
from liftpath.plan.smooth import CraneView, blended, half_segment, time_optimal
from liftpath.plan.timing import Chain, Trajectory, time_path
from liftpath.scene import lift_scene, module_obstacle
from liftpath.site.model import Site


@dataclasses.dataclass
class JointProblem:
    checker: Checker
    idx: tuple[int, int]
    radius: np.ndarray  # (2,)
    deadline: float
    delta: float
    seed: int = 0
    """seed of RRT-Connect's random numbers"""

    def margins(self, q: np.ndarray) -> np.ndarray:
        """(B,) least margin at joint configurations q (B, 2, 3)."""
        full = np.repeat(self.checker.rests[:1], len(q), 0)
        full[:, list(self.idx)] = q
        ext, inn = self.checker.query(full)
        clr, sep = self.checker.rules
        m = np.minimum(ext[:, self.idx[0]], ext[:, self.idx[1]]) - clr
        m = np.minimum(m, inn.min(1) - sep)
        for c, k in enumerate(self.idx):
            crane = self.checker.scene.site.cranes[k]
            (r0, r1), (h0, h1) = crane.trolley_range, crane.hook_range
            bad = (q[:, c, 1] < r0) | (q[:, c, 1] > r1) | (q[:, c, 2] < h0) | (q[:, c, 2] > h1)
            m = np.where(bad, -np.inf, m)
        return m

    def certify(self, a: np.ndarray, b: np.ndarray) -> bool:
        """The straight joint motion a -> b (2, 3 each) keeps every rule."""
        b = b.copy()
        b[:, 0] = a[:, 0] + wrap(b[:, 0] - a[:, 0])
        d_each = displacement(self.radius, b - a)
        n = max(1, int(np.ceil(d_each.sum() / self.delta)))
        s = np.linspace(0, 1, n + 1)[:, None, None]
        q = a + s * (b - a)
        full = np.repeat(self.checker.rests[:1], len(q), 0)
        full[:, list(self.idx)] = q
        ext, inn = self.checker.query(full)
        clr, sep = self.checker.rules
        step = [displacement(self.radius[c], np.diff(q[:, c], axis=0)) for c in range(2)]
        for c, k in enumerate(self.idx):
            if self.checker.loaded[k]:
                step[c] = step[c] + corridor_risk(self.checker.scene, k, q[:, c])
        checks = [(ext[:, k], step[c], clr) for c, k in enumerate(self.idx)]
        checks.append((inn.min(1), step[0] + step[1], sep))
        return all(
            np.all(v >= thr) and np.all(0.5 * (v[:-1] + v[1:] - d) >= thr) for v, d, thr in checks
        )


def _rrt_connect(problem: JointProblem, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    ob, og, _ = seeded_ompl(problem.seed)
    space = ob.CompoundStateSpace()
    cranes = [problem.checker.scene.site.cranes[k] for k in problem.idx]
    for crane in cranes:
        space.addSubspace(ob.SO2StateSpace(), 1.0 / crane.max_speed[0])
        space.addSubspace(trolley_hook_space(ob, crane), 1.0)
    setup = og.SimpleSetup(space)
    si = setup.getSpaceInformation()

    def to_q(s: object) -> np.ndarray:
        return np.array([[s[2 * c].value, s[2 * c + 1][0], s[2 * c + 1][1]] for c in range(2)])

    def state(q: np.ndarray) -> object:
        s = space.allocState()
        for c in range(2):
            s[2 * c].value = float(wrap(q[c, 0]))
            s[2 * c + 1][0], s[2 * c + 1][1] = float(q[c, 1]), float(q[c, 2])
        return s

    class Certified(ob.MotionValidator):
        def checkMotion(self, s1: object, s2: object, *rest: object) -> bool:  # noqa: N802
            return problem.certify(to_q(s1), to_q(s2))

    setup.setStateValidityChecker(lambda s: bool(problem.margins(to_q(s)[None])[0] >= 0))
    validator = Certified(si)
    si.setMotionValidator(validator)
    setup.setStartAndGoalStates(state(a), state(b))
    planner = og.RRTConnect(si)
    planner.setRange(15.0)
    setup.setPlanner(planner)
    budget = problem.deadline - time.perf_counter()
    if budget <= 0 or not setup.solve(budget) or not setup.haveExactSolutionPath():
        return None
    path = setup.getSolutionPath()
    q = np.array([to_q(path.getState(i)) for i in range(path.getStateCount())])
    q[0], q[-1] = a, b
    # certified shortcuts
    rng = np.random.default_rng(0)
    for _ in range(30):
        if len(q) <= 2 or time.perf_counter() > problem.deadline:
            break
        i, j = sorted(rng.choice(len(q), 2, replace=False))
        if j - i >= 2 and problem.certify(q[i], q[j]):
            q = np.concatenate([q[: i + 1], q[j:]])
    return q


def _unwrapped(path: np.ndarray) -> np.ndarray:
    """A joint path (m, 2, 3) with each crane's slew steps the short way round."""
    wp = path.copy()
    for i in range(1, len(wp)):
        wp[i, :, 0] = wp[i - 1, :, 0] + wrap(wp[i, :, 0] - wp[i - 1, :, 0])
    return wp


def _time_joint(cranes: list, path: np.ndarray) -> list[Trajectory]:
    """Both cranes' trajectories along a joint path (m, 2, 3), one path parameter per segment."""
    wp = _unwrapped(path)
    times, limits = [0.0], []
    for i in range(len(wp) - 1):
        lims = [
            sync_limits(
                wp[i + 1, c] - wp[i, c],
                np.asarray(cranes[c].max_speed, float),
                np.asarray(cranes[c].max_accel, float),
            )
            for c in range(2)
        ]
        sigma, alpha = min(x[0] for x in lims), min(x[1] for x in lims)
        times.append(times[-1] + (0.0 if np.isinf(sigma) else trapezoid_time(1.0, sigma, alpha)))
        limits.append((sigma, alpha))
    keep = np.r_[True, np.diff(times) > 1e-9]
    lim = np.asarray(limits)[keep[1:]]
    return [
        Trajectory(
            wp[keep, c],
            np.asarray(times)[keep],
            np.asarray(cranes[c].max_speed, float),
            np.asarray(cranes[c].max_accel, float),
            lim,
        )
        for c in range(2)
    ]


def _smooth_joint(problem: JointProblem, cranes: list, path: np.ndarray) -> list:
    """Both cranes along a joint path (m, 2, 3) as one six-axis motion, blended and timed by
    TOPP-RA (``plan.smooth``) and certified as timed (``certify_joint_motion``): every blend
    halved up to three times where it fails, then the straight 6-D segments rest to rest."""
    wp = _unwrapped(path)
    flat = wp.reshape(len(wp), 6)
    scale = np.concatenate([np.asarray(c.max_speed, float) for c in cranes])
    accel = np.concatenate([np.asarray(c.max_accel, float) for c in cranes])
    blends = np.zeros(len(flat))
    for i in range(1, len(flat) - 1):
        blends[i] = half_segment(flat, scale, i)
    for _ in range(4):
        motion = time_optimal(blended(flat, scale, blends), accel)
        if certify_joint_motion(problem.checker, problem.idx, motion, problem.delta).ok:
            return [CraneView(motion, 0), CraneView(motion, 1)]
        blends *= 0.5
    return _time_joint(cranes, path)


def _assemble(legs: list, pts: list, cranes: list, together: bool) -> tuple[list, list, list]:
    """Each crane's motions, pick-up times and release times: joint travel, the pick-ups, joint
    travel, the set-downs. The approaches run at once (``together``: the quicker crane holds
    over its pick point until the other has hoisted back up), or one crane after the other (the
    first crane's, the second holding meanwhile)."""
    picks = [_approach(cranes[c], pts[c].pre_pick, pts[c].q_pick, back=True) for c in range(2)]
    downs = [_approach(cranes[c], pts[c].pre_place, pts[c].q_place) for c in range(2)]
    parts = [[legs[0][0]], [legs[0][1]]]
    t = legs[0][0].duration
    t_pick, t_release = [0.0, 0.0], [0.0, 0.0]
    if together:
        span = max(p.duration for p in picks)
        for c in range(2):
            parts[c] += [picks[c], _hold(pts[c].pre_pick, cranes[c], span - picks[c].duration)]
            t_pick[c] = t + picks[c].duration / 2
        t += span
    else:
        for c in range(2):
            parts[c].append(picks[c])
            parts[1 - c].append(_hold(pts[1 - c].pre_pick, cranes[1 - c], picks[c].duration))
            t_pick[c] = t + picks[c].duration / 2
            t += picks[c].duration
    for c in range(2):
        parts[c].append(legs[1][c])
    t += legs[1][0].duration
    for c in range(2):
        parts[c].append(downs[c])
        if together:
            t_release[c] = t + downs[c].duration
        else:
            parts[1 - c].append(_hold(_end(parts[1 - c][-1]), cranes[1 - c], downs[c].duration))
            t += downs[c].duration
            t_release[c] = t
    return parts, t_pick, t_release


def _approach(crane: object, pre: np.ndarray, q: np.ndarray, back: bool = False) -> Trajectory:
    """Down from the pre-point to q (and back up: a pick-up), rest to rest."""
    return time_path(crane, np.stack([pre, q, pre] if back else [pre, q]))


def _end(motion: object) -> np.ndarray:
    """Where a motion ends (3,)."""
    return motion.sample(np.array([motion.duration]))[0][0]


def _hold(q: np.ndarray, crane: object, duration: float) -> Trajectory:
    v, a = np.asarray(crane.max_speed, float), np.asarray(crane.max_accel, float)
    duration = max(duration, 0.0)
    return Trajectory(np.stack([q, q]), np.array([0.0, duration]), v, a, np.ones((1, 2)))


def plan_joint(site: Site, modules: tuple[str, ...], config: PlanConfig) -> Outcome:
    """Two lifts (one per crane) planned together; the outcome as ``plan_lifts`` gives it."""
    if len(modules) != 2:
        from liftpath.errors import LiftpathError

        raise LiftpathError("--method joint: plans two lifts at once (one per crane)")
    order = sorted(modules, key=lambda m: site.crane_index(site.module(m).crane))
    warm_up(site, tuple(order))
    t0 = time.perf_counter()
    idx = tuple(site.crane_index(site.module(m).crane) for m in order)
    cranes = [site.cranes[k] for k in idx]
    pts = [lift_points(site, cranes[c], order[c]) for c in range(2)]
    start = np.array([c.start for c in site.cranes], float)
    waiting = tuple(module_obstacle(site, m, "pick") for m in order)
    empty_scene = lift_scene(site, tuple(order), waiting)
    loaded_scene = lift_scene(site, tuple(order), ())
    n = len(site.cranes)
    flags = np.zeros(n, bool)
    both = flags.copy()
    both[list(idx)] = True
    results = [LiftResult(cranes[c].id, order[c], False) for c in range(2)]

    def fail(reason: str) -> Outcome:
        for r in results:
            r.reason, r.planning_time_s = reason, (time.perf_counter() - t0) / 2
        return Outcome(None, results, "joint", {}, reason)

    radius = np.array([reach_radius(loaded_scene, k, True) for k in idx])
    # the approaches, each with the other crane where it waits meanwhile
    a_pre, b_pre = pts[0].pre_pick, pts[1].pre_pick
    checks = []
    for c in range(2):
        other = 1 - c
        rest = start.copy()
        rest[idx[other]] = pts[other].pre_pick
        lo = flags.copy()
        lo[idx[other]] = c == 1  # the first has picked when the second goes down
        checks.append(
            certify_descent(
                Checker(empty_scene, rest, lo), idx[c], pts[c].pre_pick, pts[c].q_pick, 0
            )
        )
        lo[idx[c]] = True
        checks.append(
            certify_descent(
                Checker(loaded_scene, rest, lo), idx[c], pts[c].pre_pick, pts[c].q_pick, 0
            )
        )
        rest2 = start.copy()
        rest2[idx[other]] = pts[other].pre_place if c == 0 else pts[other].q_place
        lo2 = flags.copy()
        lo2[idx[c]] = True
        lo2[idx[other]] = c == 0
        placed = (module_obstacle(site, order[0], "place"),) if c == 1 else ()
        checks.append(
            certify_descent(
                Checker(lift_scene(site, tuple(order), placed), rest2, lo2),
                idx[c],
                pts[c].pre_place,
                pts[c].q_place,
                1,
            )
        )
    bad = next((ch for ch in checks if not ch.ok), None)
    if bad is not None:
        return fail(f"approach: {bad.reason}")
    legs = []
    for scene, loaded, a, b, share in (
        (empty_scene, flags, start[list(idx)], np.stack([a_pre, b_pre]), 0.5),
        (
            loaded_scene,
            both,
            np.stack([a_pre, b_pre]),
            np.stack([pts[0].pre_place, pts[1].pre_place]),
            1.0,
        ),
    ):
        left = 2 * config.budget_s - (time.perf_counter() - t0)
        problem = JointProblem(
            Checker(scene, start, loaded.copy()),
            idx,
            radius,
            time.perf_counter() + share * left,
            2 * config.delta_m,
            config.seed + len(legs),
        )
        if problem.margins(np.stack([a, b])).min() < 0:
            return fail("a joint leg starts or ends in breach of a rule")
        path = _rrt_connect(problem, a, b)
        if path is None:
            return fail("no certified joint path within the budget")
        legs.append(_smooth_joint(problem, cranes, path))
    timed_scene = lift_scene(site, tuple(order), ())
    timed = Checker(timed_scene, start, flags)
    timed_radius = np.array([reach_radius(timed_scene, k, True) for k in range(n)])
    speed = sum(radius[c] * cranes[c].max_speed[0] + 2.0 for c in range(2))
    for together in (True, False):  # the approaches at once if the 2 m rule allows, else in turn
        parts, t_pick, t_release = _assemble(legs, pts, cranes, together)
        for c in range(2):
            v, a = (np.asarray(x, float) for x in (cranes[c].max_speed, cranes[c].max_accel))
            r = results[c]
            r.ok, r.trajectory = True, Chain(tuple(parts[c]), v, a)
            r.t_pick, r.t_release = t_pick[c], t_release[c]
            r.path_length = hook_length(cranes[c], r.trajectory)
        _, q, loaded = _timed_samples(site, results, speed, 2 * config.delta_m)
        if certify_timed(timed, q, loaded, timed_radius)[0]:
            break
    else:
        return fail("the timed joint motion breaks the 2 m rule between samples")
    plan = to_lift_plan(site, results, "joint")
    spent = time.perf_counter() - t0
    for r in results:
        r.planning_time_s = spent / 2
    check = verify(site, plan)
    if check:
        return fail(check)
    bounds = {
        order[c]: lower_bound_time(cranes[c], start[idx[c]], pts[c].q_pick, pts[c].q_place)
        for c in range(2)
    }
    return Outcome(plan, results, "joint", bounds)
