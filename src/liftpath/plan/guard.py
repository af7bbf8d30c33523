"""Plans of the classical planners driven through the anti-collision shield.

A planned motion is certified before it is handed out; on site a controller tracks it. Here the
plan's tracking controller (``liftpath.operator.track.track_plan``, the one that records planner
demonstrations) drives the environment along the plan with every command through the shield
(``liftpath.shield``), and the plan records at which time stamps the shield changed a command.
Where the plan passes within the slow-down zone of an obstacle or the other crane the shield
slows the tracker down; where it brakes, the tracked motion came closer than the plan allows.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from liftpath.liftplan import LiftPlan
from liftpath.site.model import Site


def guard_plan(site: Site, modules: tuple[str, ...], plan: LiftPlan) -> LiftPlan:
    """``plan`` with each crane's ``shielded`` flags and ``metrics["shield_interventions"]`` (the
    control steps in which the shield changed any crane's command while tracking it)."""
    from liftpath.env import make
    from liftpath.env.tasks import case_study_tasks
    from liftpath.operator.track import track_plan
    from liftpath.shield import shielded

    lifting = dataclasses.replace(site, current_lifts=tuple(modules))
    stage = "c3" if len(site.cranes) == 2 else "c1"
    steps = int(np.ceil(plan.duration / plan.dt)) + 200  # room for the tracker to lag
    env, params = make(
        site=lifting, tasks=case_study_tasks(lifting, stage), dt=plan.dt, max_steps=steps
    )
    rows, _ = track_plan(shielded(env, lifting, plan.dt), params, 0, plan, lifting)
    held = rows["shielded"][:, 0]  # (steps, n): step i ends at (i + 1) dt
    tracks = []
    for k, track in enumerate(plan.cranes):
        ending = np.clip(np.ceil(track.t / plan.dt).astype(int) - 1, 0, len(held) - 1)
        flags = held[ending, k] & (track.t > 0)
        tracks.append(dataclasses.replace(track, shielded=flags))
    count = int(np.sum(np.any(held, -1)))
    metrics = plan.metrics | {"shield_interventions": count}
    return dataclasses.replace(plan, cranes=tuple(tracks), metrics=metrics)
