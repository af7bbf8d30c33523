"""Lifts of one or two cranes, planned together, as one ``liftpath-plan/1`` lift plan.

One lift: the crane plans around the others standing at their start configurations.

Two lifts at once, prioritised in space-time: the first crane plans its lift with the second
standing at its start; the second plans its path clear of the first standing both at its start
and where its lift ends (so that waiting is always a way out), then its timing is
planned around the first crane's timed trajectory as a moving obstacle (path-velocity
decomposition): it waits at its start for the shortest delay (bisection between no wait and the
first crane's whole lift) with which the internal clearance rule (``min_crane_separation_m``)
holds, certified along the whole timed motion of both cranes (``certify_timed``). A module that
has been set down is an obstacle to the other crane, and so are the modules still waiting on the
trucks: conservatively, for the whole lift of the other crane.

Every plan's clearance timeline is re-computed by ``liftplan.clearance_timeline`` before it is
returned; a lift that fails any check is reported as failed, never returned as a path.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from liftpath.crane.motion import lower_bound_time
from liftpath.liftplan import CraneTrack, Event, LiftPlan, clearance_timeline, scene_for_plan
from liftpath.plan.certificate import (
    Checker,
    certify_descent,
    certify_timed,
    reach_radius,
)
from liftpath.plan.lift import LegPlanner, LiftResult, PlanConfig, lift_points, plan_lift
from liftpath.plan.timing import Trajectory
from liftpath.scene import Scene, lift_scene, module_obstacle
from liftpath.site.model import Crane, Site


def _checkers(
    site: Site, lifts: tuple[str, ...], k: int, q_rest: np.ndarray, placed: tuple[str, ...]
) -> tuple[Checker, Checker]:
    """The empty-leg and loaded-leg checkers of crane k."""
    own = next(m for m in lifts if site.module(m).crane == site.cranes[k].id)
    waiting = tuple(module_obstacle(site, m, "pick") for m in lifts)
    set_down = tuple(module_obstacle(site, m, "place") for m in placed)
    n = len(site.cranes)
    empty = np.zeros(n, bool)
    loaded = empty.copy()
    loaded[k] = True
    scene_empty = lift_scene(site, lifts, waiting + set_down)
    others = tuple(o for o in waiting if not o.id.startswith(f"{own}@"))
    scene_loaded = lift_scene(site, lifts, others + set_down)
    return Checker(scene_empty, q_rest, empty), Checker(scene_loaded, q_rest, loaded)


@dataclass
class Outcome:
    """What ``plan_lifts`` found: the plan (None when any lift failed) and each lift's result."""

    plan: LiftPlan | None
    lifts: list[LiftResult]
    method: str
    lower_bounds: dict[str, float]
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.plan is not None


def warm_up(site: Site, modules: tuple[str, ...]) -> float:
    """Compile the clearance queries once (seconds taken); planners' clocks start after this."""
    t0 = time.perf_counter()
    start = np.array([c.start for c in site.cranes], float)
    k = site.crane_index(site.module(modules[0]).crane)
    for checker in _checkers(site, modules, k, start, ()):
        checker.warm_up()
        pts = lift_points(site, site.cranes[k], modules[0])
        certify_descent(checker, k, pts.pre_pick, pts.q_pick, 0)
    return time.perf_counter() - t0


def plan_lifts(
    site: Site, modules: tuple[str, ...], method: str, planner: LegPlanner, config: PlanConfig
) -> Outcome:
    """Plan the lifts of ``modules`` (at most one per crane) with one leg planner."""
    order = sorted(modules, key=lambda m: site.crane_index(site.module(m).crane))
    warm_up(site, tuple(order))
    start = np.array([c.start for c in site.cranes], float)
    results: list[LiftResult] = []
    bounds = {}
    for n_done, m in enumerate(order):
        k = site.crane_index(site.module(m).crane)
        pts = lift_points(site, site.cranes[k], m)
        bounds[m] = lower_bound_time(site.cranes[k], start[k], pts.q_pick, pts.q_place)
        placed = tuple(x for x in order if x != m)  # set down at some time: always an obstacle
        rest = start
        if results:  # the cranes already planned, at their starts and where their lifts end
            end = start.copy()
            for r in results:
                if r.ok:
                    end[site.crane_index(r.crane)] = r.trajectory.sample([r.trajectory.duration])[
                        0
                    ][0]
            rest = np.stack([start, end])
        checkers = _checkers(site, tuple(order), k, rest, placed)
        cfg = dataclasses.replace(config, seed=config.seed + 7919 * n_done)
        results.append(plan_lift(site, k, m, start[k], checkers, planner, cfg))
    if not all(r.ok for r in results):
        bad = next(r for r in results if not r.ok)
        return Outcome(None, results, method, bounds, f"{bad.module} ({bad.crane}): {bad.reason}")
    if len(results) == 2:
        t0 = time.perf_counter()
        scheduled, reason = schedule_second(site, tuple(order), results, config)
        results[1].planning_time_s += time.perf_counter() - t0
        if scheduled is None:
            results[1].ok = False
            results[1].reason = reason
            return Outcome(None, results, method, bounds, f"{results[1].module}: {reason}")
        results[1] = scheduled
    plan = to_lift_plan(site, results, method)
    check = verify(site, plan)
    if check:
        return Outcome(None, results, method, bounds, check)
    return Outcome(plan, results, method, bounds)


def _timed_samples(
    site: Site, results: list[LiftResult], speed_bound: float, delta: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    duration = max(r.trajectory.duration for r in results)
    dt = delta / speed_bound
    t = np.unique(
        np.concatenate(
            [np.arange(0.0, duration, dt), [duration]]
            + [r.trajectory.times for r in results]
            + [[r.t_pick, r.t_release] for r in results]
        )
    )
    n = len(site.cranes)
    q = np.repeat(np.array([c.start for c in site.cranes], float)[None], len(t), 0)
    loaded = np.zeros((len(t), n), bool)
    for r in results:
        k = site.crane_index(r.crane)
        q[:, k] = r.trajectory.sample(t)[0]
        loaded[:, k] = (t >= r.t_pick) & (t < r.t_release)
    return t, q, loaded


def timed_checker(site: Site, scene: Scene) -> tuple[Checker, np.ndarray, float]:
    """The checker of every crane's timed motion in ``scene``, each crane's reach R (n,), and the
    fastest any point of the cranes can move together [m/s] (for ``certify_timed``'s samples)."""
    n = len(site.cranes)
    checker = Checker(scene, np.array([c.start for c in site.cranes], float), np.zeros(n, bool))
    radius = np.array([reach_radius(scene, k, True) for k in range(n)])
    speed = sum(
        radius[k] * c.max_speed[0] + c.max_speed[1] + c.max_speed[2]
        for k, c in enumerate(site.cranes)
    )
    return checker, radius, float(speed)


def schedule_second(
    site: Site, lifts: tuple[str, ...], results: list[LiftResult], config: PlanConfig
) -> tuple[LiftResult | None, str]:
    """The second lift with waits that keep it clear of the first crane's timed trajectory."""
    first, second = results
    checker, radius, speed = timed_checker(site, lift_scene(site, lifts, ()))
    deadline = time.perf_counter() + config.budget_s

    def passes(delay: float) -> LiftResult | None:
        current = _delayed(second, 0, delay) if delay > 0 else second
        _, q, loaded = _timed_samples(site, [first, current], speed, 2 * config.delta_m)
        return current if certify_timed(checker, q, loaded, radius)[0] else None

    best = shortest_wait(passes, first.trajectory.duration, deadline=deadline)
    if best is None:
        return None, (
            "the second crane's path is blocked by the first crane at rest, or its start is in "
            "the first crane's way"
        )
    return best, ""


def shortest_wait(
    passes: Callable[[float], object | None],
    longest: float,
    resolution: float = 2.0,
    deadline: float = math.inf,
) -> object | None:
    """What ``passes(wait)`` returns at the shortest wait in [0, longest] it accepts (not None),
    bisected to ``resolution`` seconds from a failing wait (until ``deadline`` on the
    ``time.perf_counter`` clock); None where it accepts neither no wait nor ``longest``."""
    best = passes(0.0)
    if best is not None:
        return best
    best = passes(longest)
    if best is None:
        return None
    lo, hi = 0.0, longest  # fails at lo, passes at hi
    while hi - lo > resolution and time.perf_counter() < deadline:
        mid = 0.5 * (lo + hi)
        found = passes(mid)
        if found is None:
            lo = mid
        else:
            hi, best = mid, found
    return best


def _delayed(r: LiftResult, index: int, wait: float) -> LiftResult:
    traj: Trajectory = r.trajectory.with_wait(index, wait)
    t_at = r.trajectory.times[index]
    shift = lambda x: x + wait if x >= t_at - 1e-9 else x  # noqa: E731
    return dataclasses.replace(
        r, trajectory=traj, t_pick=shift(r.t_pick), t_release=shift(r.t_release)
    )


def sample_result(r: LiftResult, dt: float, duration: float) -> tuple[np.ndarray, ...]:
    """Time stamps, q, actions and loaded flags of a lift on the plan's clock."""
    traj = r.trajectory
    t = np.unique(
        np.concatenate(
            [np.arange(0.0, duration, dt), [duration], traj.times, [r.t_pick, r.t_release]]
        )
    )
    q, v = traj.sample(t)
    action = np.clip(v / traj.v_max, -1.0, 1.0)
    loaded = (t >= r.t_pick - 1e-9) & (t < r.t_release - 1e-9)
    return t, q, action, loaded


def to_lift_plan(site: Site, results: list[LiftResult], method: str, dt: float = 0.5) -> LiftPlan:
    """Planned lifts as a ``liftpath-plan/1`` plan (metrics filled in by ``evaluate``)."""
    duration = max(r.trajectory.duration for r in results)
    tracks = []
    for r in results:
        t, q, action, loaded = sample_result(r, dt, duration)
        tracks.append(
            CraneTrack(
                crane=r.crane,
                module=r.module,
                t=t,
                q=q,
                action=action,
                loaded=loaded,
                events=(Event("pick", r.t_pick, r.module), Event("release", r.t_release, r.module)),
            )
        )

    moving = {r.crane for r in results}
    t_all = np.unique(np.concatenate([tr.t for tr in tracks]))
    tracks += [standing_track(c, None, t_all) for c in site.cranes if c.id not in moving]
    order = [c.id for c in site.cranes]
    tracks.sort(key=lambda tr: order.index(tr.crane))
    return LiftPlan(site=site.name, method=method, dt=dt, cranes=tuple(tracks))


def verify(site: Site, plan: LiftPlan) -> str:
    """'' if the plan's clearance timeline keeps every rule, else what is wrong."""
    timeline = clearance_timeline(scene_for_plan(site, plan), plan)
    if not timeline.external_ok.all():
        k, i = np.argwhere(~timeline.external_ok)[0]
        crane = timeline.crane_ids[k]
        return f"clearance timeline: {crane} breaks the clearance rule at t={timeline.t[i]:.1f} s"
    if timeline.internal_ok.size and not timeline.internal_ok.all():
        _, i = np.argwhere(~timeline.internal_ok)[0]
        return f"clearance timeline: cranes closer than the rule at t={timeline.t[i]:.1f} s"
    return ""


def standing_track(crane: Crane, module: str | None, t: np.ndarray) -> CraneTrack:
    """A crane standing at its start at times t."""
    return CraneTrack(
        crane=crane.id,
        module=module,
        t=np.asarray(t, float),
        q=np.repeat(np.asarray([crane.start], float), len(t), 0),
        action=np.zeros((len(t), 3)),
        loaded=np.zeros(len(t), bool),
    )
