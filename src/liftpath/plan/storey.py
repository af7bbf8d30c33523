"""The whole storey: every module of a storey lifted by the site's cranes, sequenced, in one plan.

Each crane runs cycles: the empty hook rises vertically out of its last set-down (as operators do
before they slew away), travels to the pick, lifts, sets down; the next cycle's empty leg is its
way back to the truck. A set module is an obstacle to every lift after it, for both cranes.

**The order** of each crane's modules: the far side first, the place farthest from the crane's
truck bay (in plan, pick to place) before the nearer ones, so that the crane always sets its
module beyond the ones it has set and never carries a module low over them; of places equally far
(within ``SAME_DISTANCE_M``), the one farther from the other crane's mast first, where the
cranes' lifts conflict least. The order is fixed before planning: the cranes' conflicts in time
are resolved by waiting, not by reordering.

**Planning** is prioritised in space-time, one lift at a time, taken in the order in which the
cranes come free (the crane that is free earlier plans next, ties by crane). A lift's path is
planned (A*, RRT* or the GA, smoothed and timed optimally; or rolled out by a policy, ``rl``)
against the site, every module set so far (the one the other crane is carrying included: it will
stand at its place), the modules on the trucks, and the other crane standing where its planned
work ends, so that waiting is always a way out. Its start is then the shortest wait (bisection,
as for two lifts at once) with which the separation rule holds along the whole timed motion of
both cranes (``certify_timed``). The plan is re-checked as a whole with a scene per span between
events (``liftplan.plan_clearance``).

>>> storey = plan_storey(site, 7, planned_by(leg_planner("astar")), PlanConfig(budget_s=5))
>>> storey.plan.metrics["makespan_s"]
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from liftpath.crane.motion import lift_bounds
from liftpath.errors import LiftpathError
from liftpath.liftplan import CraneTrack, Event, LiftPlan, plan_clearance
from liftpath.plan.certificate import Checker, certify_path, certify_timed
from liftpath.plan.coordinate import shortest_wait, timed_checker, warm_up
from liftpath.plan.lift import LegPlanner, LiftResult, PlanConfig, lift_points, plan_lift
from liftpath.plan.timing import Chain, Trajectory, time_path
from liftpath.scene import lift_scene, module_obstacle
from liftpath.site.model import Module, Obstacle, Site

SAME_DISTANCE_M = 0.5
"""places whose distances from the truck bay differ by less than this count as equally far"""
WAIT_RESOLUTION_S = 2.0
"""the bisection for a lift's wait stops when it brackets the shortest wait this closely"""
OVERLAP_M = 0.01
"""two boxes that interpenetrate by more than this occupy the same place"""


@dataclass(frozen=True)
class LiftScene:
    """What a storey's lift is planned against, beyond the site."""

    checkers: tuple[Checker, Checker]
    """the empty leg's and the loaded leg's certificates"""
    rest: np.ndarray
    """(n, 3) where every crane stands when the lift's crane comes free"""
    obstacles: tuple[Obstacle, ...]
    """the modules set so far and the ones waiting on the other crane's truck"""


LiftMaker = Callable[[Site, int, str, np.ndarray, LiftScene, PlanConfig], LiftResult]
"""``lift(site, k, module, q_from, scene, config)``: crane k's lift of ``module`` from q_from"""


def planned_by(planner: LegPlanner) -> LiftMaker:
    """Lifts planned by a leg planner (A*, RRT*, the GA): ``plan.lift.plan_lift``."""

    def lift(
        site: Site, k: int, module: str, q_from: np.ndarray, scene: LiftScene, config: PlanConfig
    ) -> LiftResult:
        return plan_lift(site, k, module, q_from, scene.checkers, planner, config)

    return lift


@dataclass
class StoreyLift:
    """One lift of the storey on the storey's clock [s]."""

    result: LiftResult
    order: int
    """its position in its crane's sequence"""
    free_at: float
    """when its crane came free for it"""
    start: float
    """when its crane set off (after waiting for the other crane)"""
    lower_bound_s: float
    corridor_bound_s: float
    """the lower bound with the lift's vertical approaches (``timing.corridor_bound_time``)"""

    @property
    def wait(self) -> float:
        return self.start - self.free_at

    @property
    def end(self) -> float:
        return self.start + self.result.trajectory.duration

    @property
    def pick(self) -> float:
        return self.start + self.result.t_pick

    @property
    def release(self) -> float:
        return self.start + self.result.t_release

    def summary(self) -> dict:
        r = self.result
        return {
            "crane": r.crane,
            "module": r.module,
            "order": self.order,
            "free_s": self.free_at,
            "wait_s": self.wait,
            "start_s": self.start,
            "pick_s": self.pick,
            "release_s": self.release,
            "lower_bound_s": self.lower_bound_s,
            "corridor_bound_s": self.corridor_bound_s,
            "planning_time_s": r.planning_time_s,
        }


@dataclass
class CraneWork:
    """A crane's sequence and the lifts planned of it so far."""

    k: int
    start: np.ndarray
    sequence: tuple[str, ...]
    lifts: list[StoreyLift] = field(default_factory=list)

    @property
    def free_at(self) -> float:
        return self.lifts[-1].end if self.lifts else 0.0

    @property
    def pose(self) -> np.ndarray:
        """Where it stands when it comes free."""
        if not self.lifts:
            return self.start
        traj = self.lifts[-1].result.trajectory
        return traj.sample([traj.duration])[0][0]

    @property
    def next_module(self) -> str | None:
        done = len(self.lifts)
        return self.sequence[done] if done < len(self.sequence) else None

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """q (T, 3) and loaded (T,) at times t (standing between and after its lifts)."""
        t = np.asarray(t, float)
        q = np.repeat(self.start[None], len(t), 0).astype(float)
        loaded = np.zeros(len(t), bool)
        for lift in self.lifts:
            after = t >= lift.start
            q[after] = lift.result.trajectory.sample(t[after] - lift.start)[0]
            loaded |= (t >= lift.pick) & (t < lift.release)
        return q, loaded

    def lifting_during(self, t0: float, t1: float) -> list[str]:
        """The modules it carries or goes for between t0 and t1."""
        return [x.result.module for x in self.lifts if x.start < t1 and x.end > t0]


@dataclass
class StoreyOutcome:
    """What ``plan_storey`` found: the plan (None if a lift failed) and every lift."""

    plan: LiftPlan | None
    lifts: list[StoreyLift]
    reason: str = ""
    planning_time_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.plan is not None


def storey_modules(site: Site, storey: int | None) -> tuple[int, list[Module]]:
    """The storey to plan (default: that of the site's current lifts) and its modules."""
    if storey is None:
        if not site.current_lifts:
            raise LiftpathError(
                "site: no current lifts to take the storey from; name it with --storey"
            )
        storey = site.module(site.current_lifts[0]).storey
    modules = [m for m in site.modules if m.storey == storey]
    if not modules:
        storeys = sorted({m.storey for m in site.modules})
        raise LiftpathError(
            f"--storey {storey}: the site has no module to lift there (storeys with modules: "
            f"{', '.join(map(str, storeys)) or 'none'})"
        )
    return storey, modules


def far_side_first(site: Site, modules: list[Module]) -> dict[str, tuple[str, ...]]:
    """Each crane's modules in the order it lifts them (see the module's docstring)."""
    sequences = {}
    for k, crane in enumerate(site.cranes):
        others = [np.asarray(c.base[:2], float) for j, c in enumerate(site.cranes) if j != k]

        def key(m: Module, others: list = others) -> tuple:
            reach = np.hypot(*np.subtract(m.place.position[:2], m.pick.position[:2]))
            away = min(
                (np.hypot(*(np.asarray(m.place.position[:2]) - b)) for b in others), default=0
            )
            return (-round(reach / SAME_DISTANCE_M), -away, m.id)

        sequences[crane.id] = tuple(
            m.id for m in sorted((m for m in modules if m.crane == crane.id), key=key)
        )
    return sequences


def check_places(site: Site, modules: list[Module]) -> None:
    """LiftpathError naming the first module whose place is taken, by an obstacle or by another
    module of the storey (a site file's modules out of their cranes' reach are refused when it
    is read)."""
    for i, m in enumerate(modules):
        box = module_obstacle(site, m.id, "place")
        for o in site.obstacles:
            if _overlap(box, o):
                raise LiftpathError(f"module {m.id}: its place is occupied by {o.id}")
        for other in modules[:i]:
            if _overlap(box, module_obstacle(site, other.id, "place")):
                raise LiftpathError(f"module {m.id}: its place overlaps module {other.id}'s")


def _overlap(a: Obstacle, b: Obstacle) -> bool:
    """Whether two boxes (yaw about z only) interpenetrate by more than ``OVERLAP_M``."""
    za, zb = a.center[2], b.center[2]
    if abs(za - zb) >= 0.5 * (a.size[2] + b.size[2]) - OVERLAP_M:
        return False
    d = np.subtract(b.center[:2], a.center[:2])
    axes = []
    for box in (a, b):
        c, s = math.cos(box.yaw), math.sin(box.yaw)
        axes += [np.array([c, s]), np.array([-s, c])]

    def half(box: Obstacle, axis: np.ndarray) -> float:
        c, s = math.cos(box.yaw), math.sin(box.yaw)
        u, v = np.array([c, s]), np.array([-s, c])
        return 0.5 * (box.size[0] * abs(u @ axis) + box.size[1] * abs(v @ axis))

    return all(abs(d @ ax) < half(a, ax) + half(b, ax) - OVERLAP_M for ax in axes)


def plan_storey(
    site: Site,
    storey: int | None,
    lifts: LiftMaker,
    config: PlanConfig,
    method: str = "astar",
    progress: Callable[[int, int, str], None] | None = None,
) -> StoreyOutcome:
    """Plan every module of ``storey`` (see the module's docstring), each lift by ``lifts``
    (``planned_by`` a leg planner, or ``plan.rl.policy_lifts``). ``progress(done, total,
    module)`` is called after each lift."""
    storey, modules = storey_modules(site, storey)
    check_places(site, modules)
    sequences = far_side_first(site, modules)
    warm_up(site, tuple(m.id for m in modules[:1]))
    work = [
        CraneWork(k, np.asarray(c.start, float), sequences[c.id]) for k, c in enumerate(site.cranes)
    ]
    t0 = time.perf_counter()
    planned: list[StoreyLift] = []
    while any(w.next_module for w in work):
        crane = min((w for w in work if w.next_module), key=lambda w: (w.free_at, w.k))
        lift, reason = _plan_next(site, crane, work, planned, lifts, config, len(planned))
        if lift is None:
            spent = time.perf_counter() - t0
            return StoreyOutcome(None, planned, f"module {crane.next_module}: {reason}", spent)
        crane.lifts.append(lift)
        planned.append(lift)
        if progress:
            progress(len(planned), len(modules), lift.result.module)
    plan = storey_plan(site, work, method, storey)
    timeline = plan_clearance(site, plan)
    spent = time.perf_counter() - t0
    broken = ~np.concatenate([timeline.external_ok, timeline.internal_ok]).all(0)
    if broken.any():
        when = timeline.t[np.argmax(broken)]
        return StoreyOutcome(
            None, planned, f"the clearance timeline breaks a rule at t={when:.1f} s", spent
        )
    metrics = plan.metrics | {
        "planning_time_s": spent,
        "min_external_clearance_m": float(timeline.external.min()),
        "min_internal_clearance_m": float(timeline.internal.min())
        if timeline.internal.size
        else None,
        "violations": int(broken.sum()),
        "rules_ok": True,
    }
    return StoreyOutcome(
        dataclasses.replace(plan, metrics=metrics, clearance=timeline), planned, "", spent
    )


def _scenes(
    site: Site, crane: CraneWork, other: CraneWork | None, planned: list[StoreyLift], module: str
) -> tuple[tuple, tuple, tuple]:
    """The modules the cranes lift (in crane order), and the extra obstacles of the empty leg's
    and of the loaded leg's scenes."""
    set_down = tuple(module_obstacle(site, x.result.module, "place") for x in planned)
    trucks: tuple[Obstacle, ...] = ()
    lifts: tuple[str | None, ...] = (module,)
    if other is not None:
        waiting = other.next_module
        if other.lifts and other.lifts[-1].pick > crane.free_at:  # not yet picked
            waiting = other.lifts[-1].result.module
        if waiting is not None:
            trucks = (module_obstacle(site, waiting, "pick"),)
            lifts = (module, waiting)
    own = (module_obstacle(site, module, "pick"),)
    return _by_crane(site, lifts), own + trucks + set_down, trucks + set_down


def _plan_next(
    site: Site,
    crane: CraneWork,
    work: list[CraneWork],
    planned: list[StoreyLift],
    lifts: LiftMaker,
    config: PlanConfig,
    n_done: int,
) -> tuple[StoreyLift | None, str]:
    """The crane's next lift, planned and timed, or None and why not."""
    module = crane.next_module
    c = site.cranes[crane.k]
    other = next((w for w in work if w.k != crane.k), None)
    rest = np.array([w.pose for w in work])
    empty, loaded = np.zeros(len(work), bool), np.zeros(len(work), bool)
    loaded[crane.k] = True
    modules, extra_empty, extra_loaded = _scenes(site, crane, other, planned, module)
    checkers = (
        Checker(lift_scene(site, modules, extra_empty), rest, empty),
        Checker(lift_scene(site, modules, extra_loaded), rest, loaded),
    )
    cfg = dataclasses.replace(config, seed=config.seed + 7919 * n_done)
    rise = _rise(site, crane, checkers[0])
    if isinstance(rise, str):
        return None, f"({c.id}) {rise}"
    q_from = crane.pose if rise is None else rise.waypoints[-1]
    result = lifts(site, crane.k, module, q_from, LiftScene(checkers, rest, extra_loaded), cfg)
    if not result.ok:
        return None, f"({c.id}) {result.reason}"
    if rise is not None:
        result = _after(rise, result)
    pts = lift_points(site, c, module)
    bound, corridor = lift_bounds(
        site, c, crane.pose, pts.q_pick, pts.q_place, from_corridor=rise is not None
    )
    lift = StoreyLift(result, len(crane.lifts), crane.free_at, crane.free_at, bound, corridor)
    if other is None:
        return lift, ""
    t_timing = time.perf_counter()
    timed, reason = _wait_for(site, lift, crane, other, config)
    result.planning_time_s += time.perf_counter() - t_timing
    return timed, reason


def _rise(site: Site, crane: CraneWork, checker: Checker) -> Trajectory | str | None:
    """The empty hook's vertical rise out of the last set-down to the height it came in at, as
    crane operators do before they slew away (None before the first lift; why not if it breaks a
    rule)."""
    if not crane.lifts:
        return None
    pts = lift_points(site, site.cranes[crane.k], crane.lifts[-1].result.module)
    up = np.stack([crane.pose, pts.pre_place])
    cert = certify_path(checker, crane.k, up)
    if not cert.ok:
        return f"the rise out of the last set-down: {cert.reason}"
    return time_path(site.cranes[crane.k], up)


def _after(rise: Trajectory, result: LiftResult) -> LiftResult:
    """The lift with the rise before it."""
    traj = result.trajectory
    chain = Chain((rise, *traj.parts), traj.v_max, traj.a_max)
    return dataclasses.replace(
        result,
        trajectory=chain,
        t_pick=result.t_pick + rise.duration,
        t_release=result.t_release + rise.duration,
    )


def _by_crane(site: Site, modules: tuple[str | None, ...]) -> tuple[str | None, ...]:
    """Modules in the order of their cranes (one per crane, as ``Site.current_lifts``)."""
    return tuple(
        sorted((m for m in modules if m), key=lambda m: site.crane_index(site.module(m).crane))
    )


def _wait_for(
    site: Site, lift: StoreyLift, crane: CraneWork, other: CraneWork, config: PlanConfig
) -> tuple[StoreyLift | None, str]:
    """The lift started after the shortest wait that keeps it clear of the other crane's timed
    work, or None."""
    longest = max(0.0, other.free_at - lift.free_at)
    duration = lift.result.trajectory.duration
    # at most the other crane's last lift overlaps: the lift before it ended when that crane
    # came free, no later than this one (the crane free first plans first)
    busy = other.lifting_during(lift.free_at, lift.free_at + longest + duration)
    scene = lift_scene(site, _by_crane(site, (lift.result.module, *busy[-1:])))
    checker, radius, speed = timed_checker(site, scene)
    n = len(site.cranes)
    dt = 2 * config.delta_m / speed

    def passes(wait: float) -> StoreyLift | None:
        timed = dataclasses.replace(lift, start=lift.free_at + wait)
        knots = timed.start + lift.result.trajectory.times
        t = np.unique(
            np.r_[
                np.arange(timed.start, timed.end, dt), timed.end, knots, timed.pick, timed.release
            ]
        )
        q = np.zeros((len(t), n, 3))
        on = np.zeros((len(t), n), bool)
        q[:, crane.k], on[:, crane.k] = CraneWork(crane.k, crane.pose, (), [timed]).sample(t)
        q[:, other.k], on[:, other.k] = other.sample(t)
        return timed if certify_timed(checker, q, on, radius)[0] else None

    best = shortest_wait(passes, longest, WAIT_RESOLUTION_S)
    if best is None:
        return None, (
            f"({lift.result.crane}) its way is blocked by {site.cranes[other.k].id} even after "
            "that crane has finished its work"
        )
    return best, ""


def storey_plan(
    site: Site, work: list[CraneWork], method: str, storey: int, dt: float = 0.5
) -> LiftPlan:
    """The storey's lifts as one ``liftpath-plan/1`` plan: a track per crane over the whole
    storey, with a pick and a release event for every module it lifts, and the storey's metrics."""
    makespan = max((w.free_at for w in work), default=0.0)
    tracks = []
    for w in work:
        c = site.cranes[w.k]
        knots = [x.start + x.result.trajectory.times for x in w.lifts]
        events = [(x.pick, x.release) for x in w.lifts]
        t = np.unique(
            np.concatenate([np.arange(0.0, makespan, dt), [makespan], *knots, *map(list, events)])
        )
        q, loaded = w.sample(t)
        v = np.zeros_like(q)
        for x in w.lifts:
            inside = (t >= x.start) & (t <= x.end)
            v[inside] = x.result.trajectory.sample(t[inside] - x.start)[1]
        action = np.clip(v / np.asarray(c.max_speed, float), -1.0, 1.0)
        tracks.append(
            CraneTrack(
                crane=c.id,
                module=w.lifts[0].result.module if w.lifts else None,
                t=t,
                q=q,
                action=action,
                loaded=loaded,
                events=tuple(
                    e
                    for x in w.lifts
                    for e in (
                        Event("pick", x.pick, x.result.module),
                        Event("release", x.release, x.result.module),
                    )
                ),
            )
        )
    return LiftPlan(
        site=site.name,
        method=method,
        dt=dt,
        cranes=tuple(tracks),
        metrics=storey_metrics(site, work, storey),
    )


def storey_metrics(site: Site, work: list[CraneWork], storey: int) -> dict:
    """Makespan, its lower bound and corridor bound, and each crane's busy, waiting and idle
    time [s]."""
    makespan = max((w.free_at for w in work), default=0.0)
    cranes = {}
    for w in work:
        busy = sum(x.result.trajectory.duration for x in w.lifts)
        waiting = sum(x.wait for x in w.lifts)
        cranes[site.cranes[w.k].id] = {
            "lifts": len(w.lifts),
            "busy_s": busy,
            "waiting_s": waiting,
            "idle_s": max(0.0, makespan - busy - waiting),
            "lower_bound_s": sum(x.lower_bound_s for x in w.lifts),
            "corridor_bound_s": sum(x.corridor_bound_s for x in w.lifts),
        }
    bound = max((c["lower_bound_s"] for c in cranes.values()), default=0.0)
    corridor = max((c["corridor_bound_s"] for c in cranes.values()), default=0.0)
    lifts = sorted((x for w in work for x in w.lifts), key=lambda x: x.start)
    return {
        "storey": storey,
        "modules": sum(len(w.lifts) for w in work),
        "makespan_s": makespan,
        "makespan_lower_bound_s": bound,
        "makespan_ratio": makespan / bound if bound > 0 else None,
        "makespan_corridor_bound_s": corridor,
        "makespan_corridor_ratio": makespan / corridor if corridor > 0 else None,
        "cranes": cranes,
        "sequence": [x.summary() for x in lifts],
    }
