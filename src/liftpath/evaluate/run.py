"""Running one planning method as the commands and the benchmark run it: plan, then measure.

``run_method`` plans the lifts with a registered method (``liftpath.plan.methods``), tracks the
plan through the shield where asked, fills in the plan's metrics and clearance timeline, and fails
any plan whose timeline breaks a rule. ``plan_or_none`` is the same as a planner of random lifts
for recording demonstrations (``liftpath.learn.record.Planner``).
"""

from __future__ import annotations

import dataclasses

from liftpath.errors import LiftpathError
from liftpath.evaluate.metrics import plan_metrics
from liftpath.liftplan import LiftPlan, clearance_timeline, scene_for_plan
from liftpath.plan.lift import PlanConfig
from liftpath.plan.methods import METHODS, MethodResult
from liftpath.site.model import Site


def run_method(
    site: Site, modules: tuple[str, ...], method: str, config: PlanConfig, options: dict
) -> MethodResult:
    """Plan with a registered method, then fill in the plan's metrics and clearance timeline."""
    if method not in METHODS:
        raise LiftpathError(f"--method: unknown method {method!r} (one of {', '.join(METHODS)})")
    result = METHODS[method](site, modules, config, options)
    plan = result.plan
    if options.get("shield") and method != "rl" and result.ok:  # rl rolls out through it
        from liftpath.plan.guard import guard_plan

        plan = guard_plan(site, modules, plan)
    timeline = clearance_timeline(scene_for_plan(site, plan), plan) if result.ok else None
    metrics = plan.metrics | plan_metrics(site, plan, timeline)
    metrics.update(
        status="planned" if result.ok else "failed",
        reason=result.reason,
        planning_time_s=result.planning_time_s,
        budget_s=config.budget_s,
        lifts=result.details,
    )
    if result.ok and not metrics.get("rules_ok", False):  # never hand out a path through anything
        result.ok = False
        metrics.update(status="failed", reason="the clearance timeline breaks a rule")
    result.plan = dataclasses.replace(plan, metrics=metrics, clearance=timeline)
    return result


def plan_or_none(
    site: Site, modules: tuple[str, ...], method: str, budget_s: float, seed: int
) -> LiftPlan | None:
    """The checked plan of the lifts, or None where the method fails."""
    result = run_method(site, modules, method, PlanConfig(budget_s=budget_s, seed=seed), {})
    return result.plan if result.ok else None
