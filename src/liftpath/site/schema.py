"""The JSON Schema of ``liftpath-site/1`` files (published by ``liftpath site schema``).

Units are in the field names where a file's unit differs from SI (``_deg``, ``_t``, ``_rpm``,
``_m_min``); every other length is in metres.
"""

from __future__ import annotations

from liftpath.site.model import SHIELD_PRIORITIES

FORMAT = "liftpath-site/1"

_POSITIVE = {"type": "number", "exclusiveMinimum": 0}
_NONNEG = {"type": "number", "minimum": 0}
_NUMBER = {"type": "number"}
_ID = {"type": ["string", "integer"], "description": "identifier, unique within its list"}


def _vec(n: int, item: dict, description: str) -> dict:
    return {
        "type": "array",
        "items": item,
        "minItems": n,
        "maxItems": n,
        "description": description,
    }


def _range(description: str) -> dict:
    return _vec(2, _NONNEG, description + " [min, max]")


def _obj(properties: dict, required: tuple[str, ...] = (), description: str = "") -> dict:
    return {
        "type": "object",
        "description": description,
        "properties": properties,
        "required": list(required),
        "additionalProperties": False,
    }


_POSE = _obj(
    {
        "position": _vec(3, _NUMBER, "centre of the module's bottom face [m]"),
        "yaw_deg": {**_NUMBER, "description": "heading of the long axis, from +x, CCW [deg]"},
    },
    ("position",),
)

_GEOMETRY = _obj(
    {
        "mast_width": _POSITIVE,
        "jib_width": _POSITIVE,
        "jib_depth": _POSITIVE,
        "counterweight_drop": _NONNEG,
        "trolley_length": _POSITIVE,
        "trolley_height": _POSITIVE,
        "hook_block_height": _POSITIVE,
        "rigging_height": _NONNEG,
    },
    description="sizes of the crane's parts [m]; each has a default",
)

_CRANE = _obj(
    {
        "id": _ID,
        "base": _vec(2, _NUMBER, "mast axis x, y [m]"),
        "jib_height": {**_POSITIVE, "description": "height of the jib's bottom chord [m]"},
        "jib_length": _POSITIVE,
        "counter_jib_length": _POSITIVE,
        "trolley_range": _range("trolley radius [m]"),
        "hook_range": _range("hook depth below the jib's bottom chord [m]"),
        "speeds": _obj(
            {"slew_rpm": _POSITIVE, "trolley_m_min": _POSITIVE, "hoist_m_min": _POSITIVE},
            ("slew_rpm", "trolley_m_min", "hoist_m_min"),
        ),
        "accelerations": _obj(
            {"slew_rad_s2": _POSITIVE, "trolley_m_s2": _POSITIVE, "hoist_m_s2": _POSITIVE},
            ("slew_rad_s2", "trolley_m_s2", "hoist_m_s2"),
        ),
        "load_chart": {
            "type": "array",
            "minItems": 1,
            "items": _vec(2, _POSITIVE, "[radius m, rated load t]"),
            "description": "rated load against radius, radius increasing; nothing beyond the last",
        },
        "start": _obj(
            {"slew_deg": _NUMBER, "trolley_m": _NONNEG, "hook_m": _NONNEG},
            ("slew_deg", "trolley_m", "hook_m"),
            "start configuration",
        ),
        "attach_distance_m": {**_POSITIVE, "description": "d_on, default 0.5 m"},
        "release_distance_m": {**_POSITIVE, "description": "d_off, default 0.3 m"},
        "geometry": _GEOMETRY,
    },
    (
        "id",
        "base",
        "jib_height",
        "jib_length",
        "counter_jib_length",
        "trolley_range",
        "hook_range",
        "speeds",
        "accelerations",
        "load_chart",
        "start",
    ),
    "a flat-top tower crane",
)

_OBSTACLE = _obj(
    {
        "id": _ID,
        "kind": {"type": "string", "description": "building, core, module, truck, site_object..."},
        "center": _vec(3, _NUMBER, "box centre [m]"),
        "size": _vec(3, _POSITIVE, "full extents along the box's axes [m]"),
        "yaw_deg": _NUMBER,
        "storey": {"type": "integer"},
        "name": {"type": "string"},
        "ifc_class": {"type": "string"},
        "global_id": {"type": "string"},
    },
    ("id", "kind", "center", "size"),
    "a vertically aligned oriented box",
)

_MODULE = _obj(
    {
        "id": _ID,
        "size": _vec(3, _POSITIVE, "length, width, height [m]"),
        "mass_t": _POSITIVE,
        "pick": _POSE,
        "place": _POSE,
        "crane": _ID,
        "storey": {"type": "integer"},
    },
    ("id", "size", "mass_t", "pick", "place", "crane"),
    "a volumetric module to lift",
)

SITE_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://liftpath.dev/schemas/liftpath-site-1.json",
    "title": FORMAT,
    **_obj(
        {
            "format": {"const": FORMAT},
            "name": {"type": "string"},
            "rules": _obj(
                {
                    "min_clearance_m": _NONNEG,
                    "min_crane_separation_m": _NONNEG,
                    "approach_corridor": _obj(
                        {"radius_m": _NONNEG, "height_m": _NONNEG, "min_clearance_m": _NONNEG},
                        description="the narrow pick-up/set-down exemption",
                    ),
                    "shield": _obj(
                        {
                            "stop_margin_m": _NONNEG,
                            "slow_down_m": _NONNEG,
                            "slow_down_speed": {"type": "number", "minimum": 0, "maximum": 1},
                            "priority": {"enum": list(SHIELD_PRIORITIES)},
                            "back_off_steps": {"type": "integer", "minimum": 0},
                        },
                        description="the anti-collision shield's zones (docs/shield.md)",
                    ),
                }
            ),
            "cranes": {"type": "array", "items": _CRANE, "minItems": 1},
            "obstacles": {"type": "array", "items": _OBSTACLE},
            "modules": {"type": "array", "items": _MODULE},
            "current_lifts": {"type": "array", "items": _ID},
        },
        ("format", "name", "cranes"),
        "a construction site with tower cranes",
    ),
}
