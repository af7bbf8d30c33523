"""Metrics of a lift plan, the same for every method (planners, RL policies, the scripted operator).

Per crane: lift time (first stamp to release) and its ratios to the time-optimal lower bound
(``crane.motion.lower_bound_time``) and to the bound that also counts the vertical approaches
through the corridors (``crane.motion.corridor_bound_time``), hook path length, energy,
smoothness; for the plan: duration, the least external and internal clearances from the
clearance engine's timeline and whether every rule holds at every stamp.

Energy [MJ] = work to raise hook and load (m g per metre raised) + the kinetic energy given to
them each time the hook speeds up (½ m Δ|v|² summed over increases); m = module + 1 t of hook
block and rigging while loaded, 1 t otherwise. Smoothness [1/s] = the mean change of the commanded
actions per second, Σ_t ‖a_{t+1} − a_t‖ / duration (0 for a motion at constant commands; lower is
smoother).
"""

from __future__ import annotations

import numpy as np

from liftpath.crane.motion import lift_bounds
from liftpath.liftplan import ClearanceTimeline, LiftPlan
from liftpath.site.model import Site
from liftpath.site.reach import forward_kinematics, hook_point_for, inverse_kinematics

G = 9.81
HOOK_MASS = 1000.0


def plan_metrics(site: Site, plan: LiftPlan, timeline: ClearanceTimeline | None) -> dict:
    """Metrics of a plan as plain JSON values."""
    cranes = {}
    for track in plan.cranes:
        if track.module is None:
            continue  # a crane that only stands by
        crane = site.crane(track.crane)
        hook = np.array([forward_kinematics(crane, tuple(q)) for q in track.q])
        steps = np.diff(hook, axis=0)
        dt = np.diff(track.t)
        mass = np.where(
            track.loaded[:-1],
            (site.module(track.module).mass if track.module else 0.0) + HOOK_MASS,
            HOOK_MASS,
        )
        raised = np.clip(steps[:, 2], 0, None)
        speed = np.linalg.norm(steps, axis=1) / np.maximum(dt, 1e-9)
        gain = np.clip(np.diff(np.r_[0.0, speed] ** 2), 0, None)
        energy = float(np.sum(mass * G * raised) + np.sum(0.5 * mass * gain)) / 1e6
        release = [e.t for e in track.events if e.kind == "release"]
        lift_time = float((release[-1] if release else track.t[-1]) - track.t[0])
        entry = {
            "module": track.module,
            "lift_time_s": lift_time,
            "path_length_m": float(np.linalg.norm(steps, axis=1).sum()),
            "energy_MJ": energy,
            "smoothness_per_s": float(
                np.linalg.norm(np.diff(track.action, axis=0), axis=1).sum() / max(lift_time, 1e-9)
            ),
            "completed": bool(release),
        }
        if track.module:
            m = site.module(track.module)
            pick, place = (
                inverse_kinematics(crane, hook_point_for(crane, m, pose))
                for pose in (m.pick, m.place)
            )
            bound, corridor = lift_bounds(site, crane, track.q[0], pick, place)
            entry["lower_bound_s"] = bound
            entry["time_ratio"] = lift_time / bound if release else None
            entry["corridor_bound_s"] = corridor
            entry["corridor_ratio"] = lift_time / corridor if release else None
        cranes[track.crane] = entry
    out: dict = {"duration_s": plan.duration, "cranes": cranes}
    if timeline is not None:
        out["min_external_clearance_m"] = float(timeline.external.min())
        out["min_internal_clearance_m"] = (
            float(timeline.internal.min()) if timeline.internal.size else None
        )
        out["rules_ok"] = bool(timeline.external_ok.all() and timeline.internal_ok.all())
    return out
