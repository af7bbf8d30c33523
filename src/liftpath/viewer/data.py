"""What the browser gets: the site as boxes, the crane geometry, the plan and its clearances.

The browser recomputes every crane part from q with the same formulas as
``liftpath.crane.parts.crane_boxes`` (``assets/cranes.js``); the crane geometry here is exactly
what that function reads, and the browser test checks that the two agree box by box.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from liftpath import __version__
from liftpath.crane.params import GEOMETRY_FIELDS
from liftpath.crane.parts import HOOK_HALF_WIDTH, PART_NAMES, ROPE_HALF_WIDTH
from liftpath.liftplan import (
    LiftPlan,
    lifted_modules,
    plan_clearance,
    plan_to_dict,
    timeline_to_dict,
)
from liftpath.site.model import Pose, Site
from liftpath.site.reach import hook_point_for

VIEWER_FORMAT = "liftpath-viewer/1"


def _pose(p: Pose) -> dict:
    return {"position": list(p.position), "yaw": p.yaw}


def site_view(site: Site, plan: LiftPlan) -> dict:
    """The site in SI units (radians), as the viewer draws it."""
    lifts = []
    for track in plan.cranes:
        for module_id in lifted_modules(track):  # in the order the crane lifts them
            crane, module = site.crane(track.crane), site.module(module_id)
            lifts.append(
                {
                    "crane": track.crane,
                    "module": module.id,
                    "size": list(module.size),
                    "pick": _pose(module.pick),
                    "place": _pose(module.place),
                    "pick_hook": [float(v) for v in hook_point_for(crane, module, module.pick)],
                    "place_hook": [float(v) for v in hook_point_for(crane, module, module.place)],
                }
            )
    return {
        "name": site.name,
        "rules": {
            "min_clearance_m": site.rules.min_clearance_m,
            "min_crane_separation_m": site.rules.min_crane_separation_m,
        },
        "obstacles": [
            {
                "id": o.id,
                "kind": o.kind,
                "name": o.name or o.id,
                "box": [*o.center, *(0.5 * np.asarray(o.size)).tolist(), o.yaw],
            }
            for o in site.obstacles
        ],
        "cranes": [
            {
                "id": c.id,
                "base": list(c.base),
                "jib_z": c.jib_height,
                "jib_length": c.jib_length,
                "counter_jib_length": c.counter_jib_length,
                "start": list(c.start),
                "geometry": {f: getattr(c.geometry, f) for f in GEOMETRY_FIELDS},
            }
            for c in site.cranes
        ],
        "lifts": lifts,
        "parts": list(PART_NAMES),
        "rope_half_width": ROPE_HALF_WIDTH,
        "hook_half_width": HOOK_HALF_WIDTH,
    }


def viewer_data(site: Site, plan: LiftPlan, source: str = "") -> dict[str, Any]:
    """Everything the page embeds: the site, the plan (less any clearance timeline it stores) and
    the clearance timeline, always recomputed from the plan by the clearance engine.

    The plan keeps each crane's ``shielded`` flags where it has them (a plan made with the
    anti-collision shield): the page marks the crane and the timeline where the shield changed
    a command."""
    timeline = plan_clearance(site, plan)
    return {
        "format": VIEWER_FORMAT,
        "liftpath": __version__,
        "source": source,
        "site": site_view(site, plan),
        "plan": plan_to_dict(dataclasses.replace(plan, clearance=None)),
        "clearance": timeline_to_dict(timeline),
    }
