"""The report's numbers: per crane duration, lower bound, path length, energy and clearances.

Definitions (every one is computed from the plan as written, at its own time stamps):

- **duration** [s]: from the crane's first time stamp to its set-down (its last ``release``
  event); a crane that sets nothing down counts to its last time stamp.
- **lower bound** [s]: ``crane.motion.lower_bound_time``, the time-optimal lift with no
  obstacles: each axis at its speed and acceleration limits on a trapezoidal profile, the three
  axes in parallel, start -> pick, then pick -> place. **ratio** = duration / lower bound (1 is
  unbeatable). **corridor bound** [s]: ``crane.motion.corridor_bound_time``, the same with the
  lift's vertical approaches through its corridors; **corridor ratio** = duration / it.
- **hook path** [m]: the summed straight distances between the hook points of successive time
  stamps, over the whole track; **loaded path** [m]: the same from pick to set-down.
- **control effort** [s]: Σ over time steps and axes of action² · Δt, the action being the
  fraction of each drive's top speed commanded over the step (the last stamp drives nothing). A
  proxy for the energy the drives spend: one axis at full speed for 10 s costs 10 s.
- **hoist work** [MJ]: m g Σ max(0, Δz) over the steps the module hangs from the hook, the
  potential energy the hoist puts into the load, counting every rise and crediting no descent.
- **clearances** [m]: from the clearance engine (``clearance_timeline``): the least external
  clearance of the crane (also outside its pick and set-down corridors, where the load may meet
  its neighbours) and the least internal clearance of any pair it belongs to, from pick to
  set-down; the **verdicts** say whether each rule holds at every time stamp of the whole plan
  (the set-down corridor exemption applied, as the engine applies it).
- **shielded steps**: only for a track that carries ``shielded`` flags (a plan made with the
  anti-collision shield, ``liftpath.shield``): the steps at which the shield changed the crane's
  command; the plan's own ``metrics["shield_interventions"]`` (steps at which it changed any
  crane's command) is passed on where the plan has it. Plans without them get neither.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import jax
import jax.numpy as jnp
import numpy as np

from liftpath.crane.motion import lift_bounds
from liftpath.liftplan import ClearanceTimeline, CraneTrack, LiftPlan, lifted_modules, sample_track
from liftpath.scene import Scene
from liftpath.site.model import Crane, Site
from liftpath.site.reach import forward_kinematics, hook_point_for, inverse_kinematics

G = 9.80665
"""standard gravity [m/s²]"""


def lift_configurations(site: Site, track: CraneTrack) -> tuple[np.ndarray, np.ndarray] | None:
    """The crane's configurations (3,) at its module's pick and place points, or None."""
    if track.module is None:
        return None
    crane, module = site.crane(track.crane), site.module(track.module)
    return (
        inverse_kinematics(crane, hook_point_for(crane, module, module.pick)),
        inverse_kinematics(crane, hook_point_for(crane, module, module.place)),
    )


def hook_points(crane: Crane, track: CraneTrack) -> np.ndarray:
    """The hook point (T, 3) at every time stamp of a track."""
    return np.array([forward_kinematics(crane, tuple(q)) for q in track.q])


def lift_span(track: CraneTrack) -> tuple[float, float] | None:
    """(pick, set-down) times [s] of a track, or None where it lifts nothing."""
    picks = [e.t for e in track.events if e.kind == "pick"]
    releases = [e.t for e in track.events if e.kind == "release"]
    if not picks:
        return None
    return picks[0], releases[-1] if releases else float(track.t[-1])


@dataclass(frozen=True)
class CraneSummary:
    """One crane's row of the summary table (plain values, JSON-ready)."""

    crane: str
    module: str | None
    duration_s: float
    """first time stamp to set-down"""
    lower_bound_s: float | None
    ratio: float | None
    """duration / lower bound"""
    corridor_bound_s: float | None
    corridor_ratio: float | None
    """duration / corridor bound"""
    path_m: float
    """hook path over the whole track"""
    loaded_path_m: float
    """hook path from pick to set-down"""
    control_effort_s: float
    hoist_work_mj: float
    min_external_m: float | None
    """least external clearance from pick to set-down"""
    min_external_where: str
    """the crane's part and the obstacle at that least clearance"""
    min_external_outside_m: float | None
    """least external clearance from pick to set-down outside the pick and set-down corridors"""
    min_external_outside_where: str
    min_internal_m: float | None
    """least internal clearance from pick to set-down"""
    external_violations: int
    """time stamps of the whole plan at which the 0.6 m rule breaks"""
    internal_violations: int
    """time stamps at which the 2 m rule breaks for a pair this crane belongs to"""
    shielded_steps: int | None = None
    """steps at which the anti-collision shield changed the crane's command (None: no shield
    ran)"""
    steps: int = 0
    """control steps of the track (its time stamps less one)"""


@dataclass(frozen=True)
class Summary:
    site: str
    method: str
    duration_s: float
    n_stamps: int
    min_clearance_m: float
    min_crane_separation_m: float
    cranes: tuple[CraneSummary, ...]
    stored_timeline: str
    """what the plan's own clearance timeline says beside the engine's: absent, agrees, ..."""
    shield_interventions: int | None = None
    """the plan's ``metrics["shield_interventions"]``: steps at which the shield changed any
    crane's command (None where the plan does not say)"""
    storey: dict | None = None
    """a plan of several lifts a crane: ``storey_summary`` (makespan, its lower bound, each
    crane's busy, waiting and idle time)"""

    @property
    def shielded(self) -> bool:
        """The plan was made with the anti-collision shield (it says so, or a track does)."""
        return self.shield_interventions is not None or any(
            c.shielded_steps is not None for c in self.cranes
        )

    @property
    def passes(self) -> bool:
        """Both rules hold at every time stamp for every crane."""
        return all(c.external_violations == c.internal_violations == 0 for c in self.cranes)

    def to_dict(self) -> dict:
        """Plain JSON data; the shield's fields only where the plan has them."""

        def crane(c: CraneSummary) -> dict:
            d = asdict(c)
            if c.shielded_steps is None:
                del d["shielded_steps"], d["steps"]
            return d

        data = {**asdict(self), "cranes": [crane(c) for c in self.cranes], "pass": self.passes}
        if self.shield_interventions is None:
            del data["shield_interventions"]
        if self.storey is None:
            del data["storey"]
        return data


def path_length(points: np.ndarray) -> float:
    """Summed straight distances between successive points (T, 3) [m]."""
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=-1)))


def control_effort(track: CraneTrack) -> float:
    """Σ action² Δt over the track's steps and axes [s]."""
    dt = np.diff(track.t)
    return float(np.sum(np.square(track.action[:-1]).sum(-1) * dt))


def _carrying(track: CraneTrack, module: str) -> np.ndarray:
    """(T,) the stamps from module's pick to its release."""
    times = {e.kind: e.t for e in track.events if e.module == module}
    pick, release = times.get("pick", np.inf), times.get("release", np.inf)
    return (track.t >= pick - 1e-9) & (track.t < release - 1e-9)


def hoist_work(mass_kg: float, hooks: np.ndarray, loaded: np.ndarray) -> float:
    """m g Σ max(0, Δz) over the steps that start loaded [J]."""
    rise = np.maximum(0.0, np.diff(hooks[:, 2]))
    return float(mass_kg * G * np.sum(rise[np.asarray(loaded[:-1], bool)]))


def _least(tl: ClearanceTimeline, k: int, idx: np.ndarray) -> tuple[float | None, str]:
    """The least external clearance of crane k among the stamps idx, and where it is."""
    if idx.size == 0:
        return None, ""
    i = idx[int(np.argmin(tl.external[k, idx]))]
    return float(
        tl.external[k, i]
    ), f"{tl.external_part[k][i]} / {tl.nearest[k][i]}, {tl.t[i]:.1f} s"


def _crane_summary(
    site: Site, track: CraneTrack, tl: ClearanceTimeline, corridor: np.ndarray
) -> CraneSummary:
    crane = site.crane(track.crane)
    hooks = hook_points(crane, track)
    span = lift_span(track)
    end = span[1] if span is not None else float(track.t[-1])
    duration = end - float(track.t[0])
    modules = lifted_modules(track)
    bound = corridor_bound = None
    if len(modules) > 1:  # a storey: every lift's bounds, each from the last set-down
        cycles = storey_cycles(site, track)
        bound = sum(c.lower_bound_s for c in cycles)
        corridor_bound = sum(c.corridor_bound_s for c in cycles)
    elif (configs := lift_configurations(site, track)) is not None:
        bound, corridor_bound = lift_bounds(site, crane, track.q[0], *configs)
    k = tl.crane_ids.index(track.crane)
    pairs = [p for p, pair in enumerate(tl.pairs) if track.crane in pair]
    min_ext = min_out = min_int = None
    where = where_out = ""
    loaded_path, work = 0.0, 0.0
    if span is not None:
        window = (tl.t >= span[0] - 1e-9) & (tl.t <= span[1] + 1e-9)
        idx = np.flatnonzero(window)
        min_ext, where = _least(tl, k, idx)
        min_out, where_out = _least(tl, k, np.flatnonzero(window & ~corridor[k]))
        if pairs:
            min_int = float(tl.internal[pairs][:, idx].min())
        on = (track.t >= span[0] - 1e-9) & (track.t <= span[1] + 1e-9)
        loaded_path = path_length(hooks[on])
        work = sum(
            hoist_work(site.module(m).mass, hooks, track.loaded & _carrying(track, m))
            for m in modules
        )
    return CraneSummary(
        crane=track.crane,
        module=track.module if len(modules) <= 1 else f"{len(modules)} modules",
        duration_s=duration,
        lower_bound_s=bound,
        ratio=None if not bound else duration / bound,
        corridor_bound_s=corridor_bound,
        corridor_ratio=None if not corridor_bound else duration / corridor_bound,
        path_m=path_length(hooks),
        loaded_path_m=loaded_path,
        control_effort_s=control_effort(track),
        hoist_work_mj=work / 1e6,
        min_external_m=min_ext,
        min_external_where=where,
        min_external_outside_m=min_out,
        min_external_outside_where=where_out,
        min_internal_m=min_int,
        external_violations=int(np.sum(~tl.external_ok[k])),
        internal_violations=int(np.sum((~tl.internal_ok[pairs]).any(0))) if pairs else 0,
        shielded_steps=None if track.shielded is None else int(np.sum(track.shielded)),
        steps=len(track.t) - 1,
    )


def compare_timelines(stored: ClearanceTimeline | None, engine: ClearanceTimeline) -> str:
    """What the plan's own timeline says next to the engine's, in a few words."""
    if stored is None:
        return "absent (the report uses the clearance engine's)"
    if stored.crane_ids != engine.crane_ids or stored.pairs != engine.pairs:
        return "disagrees: other cranes than the engine's"
    if stored.t.shape != engine.t.shape or not np.allclose(stored.t, engine.t):
        return "disagrees: other time stamps than the engine's"
    bad = int(
        np.sum(
            np.any(stored.external_ok != engine.external_ok, 0)
            | np.any(stored.internal_ok != engine.internal_ok, 0)
        )
    )
    off = max(
        float(np.max(np.abs(stored.external - engine.external), initial=0.0)),
        float(np.max(np.abs(stored.internal - engine.internal), initial=0.0)),
    )
    if bad:
        return f"disagrees: other rule verdicts at {bad} time stamps"
    if off > 0.01:
        return f"disagrees: clearances differ by up to {off:.2f} m (verdicts agree)"
    return "agrees with the clearance engine"


def summarize(
    site: Site, plan: LiftPlan, timeline: ClearanceTimeline, corridor: np.ndarray | None = None
) -> Summary:
    """The summary table of a plan, from the clearance engine's ``timeline`` of it and the
    stamps (n, T) at which each load hangs in a corridor (``corridor_timeline``; none if left
    out)."""
    if corridor is None:
        corridor = np.zeros(timeline.external.shape, bool)
    return Summary(
        site=plan.site,
        method=plan.method,
        duration_s=plan.duration,
        n_stamps=len(timeline.t),
        min_clearance_m=timeline.min_clearance_m,
        min_crane_separation_m=timeline.min_crane_separation_m,
        cranes=tuple(_crane_summary(site, track, timeline, corridor) for track in plan.cranes),
        stored_timeline=compare_timelines(plan.clearance, timeline),
        shield_interventions=_shield_interventions(plan),
        storey=(
            storey_summary(site, plan)
            if any(len(lifted_modules(t)) > 1 for t in plan.cranes)
            else None
        ),
    )


def _shield_interventions(plan: LiftPlan) -> int | None:
    """The plan's own count of steps the shield changed, where it has a whole number."""
    value = plan.metrics.get("shield_interventions")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    if not math.isfinite(value) or value != int(value):
        return None
    return int(value)


def corridor_timeline(scene: Scene, plan: LiftPlan, t: np.ndarray) -> np.ndarray:
    """(n, T) true where a crane's load hangs inside its pick or set-down corridor at times t,
    the only place where the engine lets it come closer than the minimum clearance."""
    from liftpath.crane.parts import in_corridors

    n = len(scene.crane_ids)
    q = np.tile(np.asarray(scene.arrays.cranes.start, float), (len(t), 1, 1))  # (T, n, 3)
    loaded = np.zeros((len(t), n), bool)
    for track in plan.cranes:
        i = scene.crane_ids.index(track.crane)
        q[:, i], loaded[:, i] = sample_track(track, t)
    a, r = scene.arrays, scene.arrays.rules

    def inside(q_t: jax.Array) -> jax.Array:
        return in_corridors(a.cranes, q_t, a.load_size, a.corridors, r[2], r[3]).any(-1)

    flags = np.asarray(jax.vmap(inside)(jnp.asarray(q, jnp.float32)), bool)
    return (flags & loaded).T


# A STOREY: SEVERAL LIFTS A CRANE


@dataclass(frozen=True)
class Cycle:
    """One lift of a storey on the plan's clock [s]: the crane comes free (its last set-down, or
    the plan's start), waits, sets off, picks the module and sets it down."""

    crane: str
    module: str
    free_s: float
    start_s: float
    pick_s: float
    release_s: float
    lower_bound_s: float
    corridor_bound_s: float


def storey_cycles(site: Site, track: CraneTrack) -> list[Cycle]:
    """A track's lifts as cycles, from its events and its motion: a crane that stands still
    after coming free is waiting (for the other crane)."""
    crane = site.crane(track.crane)
    moving = np.r_[np.any(np.abs(np.diff(track.q, axis=0)) > 1e-6, 1), False]
    picks = [e for e in track.events if e.kind == "pick"]
    releases = {e.module: e.t for e in track.events if e.kind == "release"}
    cycles, free, q_from = [], float(track.t[0]), np.asarray(track.q[0], float)
    for pick in picks:
        after = np.flatnonzero(moving & (track.t >= free - 1e-9))
        start = float(track.t[after[0]]) if len(after) else free
        release = releases.get(pick.module, float(track.t[-1]))
        module = site.module(pick.module)
        q_pick = inverse_kinematics(crane, hook_point_for(crane, module, module.pick))
        q_place = inverse_kinematics(crane, hook_point_for(crane, module, module.place))
        bounds = lift_bounds(site, crane, q_from, q_pick, q_place, from_corridor=bool(cycles))
        cycles.append(Cycle(track.crane, pick.module, free, start, pick.t, release, *bounds))
        free, q_from = release, q_place
    return cycles


def storey_summary(site: Site, plan: LiftPlan) -> dict:
    """The storey's makespan, its lower bound (per crane the sum of its lifts' lower bounds, the
    larger of the cranes'), its corridor bound (the same with the lifts' corridor bounds), and
    each crane's busy, waiting and idle time [s]."""
    cycles = {track.crane: storey_cycles(site, track) for track in plan.cranes}
    makespan = max((c[-1].release_s for c in cycles.values() if c), default=0.0)
    cranes = {}
    for crane, own in cycles.items():
        busy = sum(c.release_s - c.start_s for c in own)
        waiting = sum(c.start_s - c.free_s for c in own)
        cranes[crane] = {
            "lifts": len(own),
            "busy_s": busy,
            "waiting_s": waiting,
            "idle_s": max(0.0, makespan - busy - waiting),
            "lower_bound_s": sum(c.lower_bound_s for c in own),
            "corridor_bound_s": sum(c.corridor_bound_s for c in own),
        }
    bound = max((c["lower_bound_s"] for c in cranes.values()), default=0.0)
    corridor = max((c["corridor_bound_s"] for c in cranes.values()), default=0.0)
    return {
        "modules": sum(len(c) for c in cycles.values()),
        "makespan_s": makespan,
        "makespan_lower_bound_s": bound,
        "makespan_ratio": makespan / bound if bound > 0 else None,
        "makespan_corridor_bound_s": corridor,
        "cranes": cranes,
    }
