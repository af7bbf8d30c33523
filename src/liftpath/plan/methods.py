"""The method registry: every way liftpath can plan a lift, by name.

A method takes the site, the modules to lift (at most one per crane, all at once), a
``PlanConfig`` and its options, and returns a ``MethodResult``: the plan (always a plan file can
be written: a failed lift's crane stands at its start), whether every lift was planned, why not,
the planning time and the per-lift lower bounds. Register a new one with ``@register("name")``.

>>> result = METHODS["astar"](site, ("9578",), PlanConfig(budget_s=5), {})
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from liftpath.liftplan import LiftPlan
from liftpath.plan.coordinate import plan_lifts, standing_track
from liftpath.plan.lift import LegPlanner, PlanConfig
from liftpath.site.model import Site


@dataclass
class MethodResult:
    plan: LiftPlan
    ok: bool
    reason: str
    planning_time_s: float
    lower_bounds: dict[str, float] = field(default_factory=dict)
    details: dict = field(default_factory=dict)


Method = Callable[[Site, tuple[str, ...], PlanConfig, dict], MethodResult]
METHODS: dict[str, Method] = {}


def register(name: str) -> Callable[[Method], Method]:
    """Decorator: add a method to ``METHODS`` under ``name``."""

    def add(fn: Method) -> Method:
        METHODS[name] = fn
        return fn

    return add


def standing_plan(site: Site, modules: tuple[str, ...], method: str) -> LiftPlan:
    """The plan of a failed lift: every crane stands at its start, nothing is lifted."""
    lifts = {site.module(m).crane: m for m in modules}
    tracks = tuple(standing_track(c, lifts.get(c.id), np.zeros(1)) for c in site.cranes)
    return LiftPlan(site=site.name, method=method, dt=0.5, cranes=tracks)


def _classical(
    name: str, leg_planner: Callable[[], LegPlanner] | None, **overrides: object
) -> Method:
    def method(
        site: Site, modules: tuple[str, ...], config: PlanConfig, options: dict
    ) -> MethodResult:
        import dataclasses

        cfg = dataclasses.replace(config, **overrides) if overrides else config
        if leg_planner is None:  # the joint planner plans both cranes at once
            from liftpath.plan.joint import plan_joint

            out = plan_joint(site, modules, cfg)
        else:
            out = plan_lifts(site, modules, name, leg_planner(), cfg)
        spent = sum(r.planning_time_s for r in out.lifts)
        plan = out.plan if out.plan is not None else standing_plan(site, modules, name)
        details = {
            r.module: {
                "ok": r.ok,
                "reason": r.reason,
                "planning_time_s": r.planning_time_s,
                "min_travel_clearance_m": (
                    r.min_external_m if r.ok and np.isfinite(r.min_external_m) else None
                ),
                **r.stats,
            }
            for r in out.lifts
        }
        return MethodResult(plan, out.ok, out.reason, spent, out.lower_bounds, details)

    return method


def _astar() -> LegPlanner:
    from liftpath.plan.astar import plan_astar

    return plan_astar


def _rrt() -> LegPlanner:
    from liftpath.plan.rrt import plan_rrt

    return plan_rrt


def _ga() -> LegPlanner:
    from liftpath.plan.ga import plan_ga

    return plan_ga


LEG_PLANNERS = {"astar": _astar, "rrtstar": _rrt, "ga": _ga}


def leg_planner(name: str) -> LegPlanner:
    """The leg planner of a classical method (astar, rrtstar or ga)."""
    return LEG_PLANNERS[name]()


METHODS["astar"] = _classical("astar", _astar)
METHODS["rrtstar"] = _classical("rrtstar", _rrt, rrt_planner="rrtstar")
METHODS["rrtconnect"] = _classical("rrtconnect", _rrt, rrt_planner="rrtconnect")
METHODS["informed"] = _classical("informed", _rrt, rrt_planner="informed")
METHODS["ga"] = _classical("ga", _ga)
METHODS["joint"] = _classical("joint", None)


@register("rl")
def plan_rl(
    site: Site, modules: tuple[str, ...], config: PlanConfig, options: dict
) -> MethodResult:
    """Roll out ``options["policy"]`` (a callable, or a spec for ``load_policy``), through the
    anti-collision shield if ``options["shield"]``."""
    from liftpath.plan.rl import load_policy, rollout_plan

    policy = options.get("policy", "bundled")
    if not callable(policy):
        policy = load_policy(policy, len(site.cranes))
    shield = bool(options.get("shield", False))
    plan, ok, reason, spent = rollout_plan(site, modules, policy, shield=shield)  # not compiling
    return MethodResult(plan, ok, reason, spent, {}, {"policy": plan.method})
