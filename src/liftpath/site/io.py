"""Reading and writing ``liftpath-site/1`` files (JSON or YAML).

Files state degrees, tonnes, m/min and rpm; this module converts to SI once, on the way in, and
back on the way out. ``load_site`` raises ``SiteError`` with one line naming the file, the field and
what is wrong; nothing else in liftpath needs to look at a file's raw contents.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from liftpath.errors import SiteError
from liftpath.files import atomic_write
from liftpath.site.model import (
    Crane,
    CraneGeometry,
    Module,
    Obstacle,
    Pose,
    Rules,
    ShieldRules,
    Site,
)
from liftpath.site.schema import FORMAT, SITE_SCHEMA
from liftpath.site.validate import validate_site
from liftpath.validation import check_format, check_schema, field_path, read_text

RPM = 2 * math.pi / 60
M_MIN = 1 / 60
TONNE = 1000.0

_VALIDATOR = jsonschema.Draft202012Validator(SITE_SCHEMA)


def parse_text(text: str, suffix: str) -> Any:
    """JSON or YAML text to plain data; the suffix picks the parser (unknown: JSON, then YAML)."""
    if suffix == ".json":
        return _parse_json(text)
    if suffix in (".yaml", ".yml"):
        return _parse_yaml(text)
    try:
        return _parse_json(text)
    except SiteError:
        return _parse_yaml(text)


def _parse_json(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise SiteError(f"not valid JSON: {e.msg} at line {e.lineno} column {e.colno}") from None


def _parse_yaml(text: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1} column {mark.column + 1}" if mark else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise SiteError(f"not valid YAML: {problem}{where}") from None


def _check_finite(data: Any, path: tuple[Any, ...] = ()) -> None:
    if isinstance(data, float) and not math.isfinite(data):
        raise SiteError(f"{field_path(path)}: not a finite number ({data})")
    if isinstance(data, dict):
        for k, v in data.items():
            _check_finite(v, (*path, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            _check_finite(v, (*path, i))


def site_from_dict(data: Any) -> Site:
    """Validate file data (schema, then physics) and convert it to an SI ``Site``."""
    check_format(data, FORMAT, SiteError, "site")
    _check_finite(data)
    check_schema(data, _VALIDATOR, SiteError)
    site = _to_site(data)
    validate_site(site)
    return site


def load_site(path: str | Path) -> Site:
    """Read and validate a site file; ``SiteError`` names the file and the field on bad input."""
    path = Path(path)
    text = read_text(path, SiteError)
    try:
        return site_from_dict(parse_text(text, path.suffix.lower()))
    except SiteError as e:
        raise SiteError(f"{path}: {e}") from None


def save_site(site: Site, path: str | Path) -> Path:
    """Write a site as JSON or YAML (by suffix; YAML unless ``.json``), atomically."""
    path = Path(path)
    data = site_to_dict(site)
    if path.suffix.lower() == ".json":
        text = json.dumps(data, indent=1) + "\n"
    else:
        text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    return atomic_write(path, text)


# DICT <-> SITE


def _id(value: Any) -> str:
    return str(value)


def _pose(d: dict) -> Pose:
    return Pose(position=tuple(d["position"]), yaw=math.radians(d.get("yaw_deg", 0.0)))


def _crane(d: dict) -> Crane:
    s, a, st = d["speeds"], d["accelerations"], d["start"]
    return Crane(
        id=_id(d["id"]),
        base=tuple(d["base"]),
        jib_height=d["jib_height"],
        jib_length=d["jib_length"],
        counter_jib_length=d["counter_jib_length"],
        trolley_range=tuple(d["trolley_range"]),
        hook_range=tuple(d["hook_range"]),
        max_speed=(s["slew_rpm"] * RPM, s["trolley_m_min"] * M_MIN, s["hoist_m_min"] * M_MIN),
        max_accel=(a["slew_rad_s2"], a["trolley_m_s2"], a["hoist_m_s2"]),
        load_chart=tuple((r, t * TONNE) for r, t in d["load_chart"]),
        start=(math.radians(st["slew_deg"]), st["trolley_m"], st["hook_m"]),
        attach_distance=d.get("attach_distance_m", 0.5),
        release_distance=d.get("release_distance_m", 0.3),
        geometry=CraneGeometry(**d.get("geometry", {})),
    )


def _obstacle(d: dict) -> Obstacle:
    return Obstacle(
        id=_id(d["id"]),
        kind=d["kind"],
        center=tuple(d["center"]),
        size=tuple(d["size"]),
        yaw=math.radians(d.get("yaw_deg", 0.0)),
        storey=d.get("storey"),
        name=d.get("name"),
        ifc_class=d.get("ifc_class"),
        global_id=d.get("global_id"),
    )


def _module(d: dict) -> Module:
    return Module(
        id=_id(d["id"]),
        size=tuple(d["size"]),
        mass=d["mass_t"] * TONNE,
        pick=_pose(d["pick"]),
        place=_pose(d["place"]),
        crane=_id(d["crane"]),
        storey=d.get("storey", 0),
    )


def _to_site(d: dict) -> Site:
    r = d.get("rules", {})
    corridor = r.get("approach_corridor", {})
    defaults = Rules()
    rules = Rules(
        min_clearance_m=r.get("min_clearance_m", defaults.min_clearance_m),
        min_crane_separation_m=r.get("min_crane_separation_m", defaults.min_crane_separation_m),
        corridor_radius_m=corridor.get("radius_m", defaults.corridor_radius_m),
        corridor_height_m=corridor.get("height_m", defaults.corridor_height_m),
        corridor_clearance_m=corridor.get("min_clearance_m", defaults.corridor_clearance_m),
        shield=ShieldRules(**r.get("shield", {})),
    )
    return Site(
        name=d["name"],
        rules=rules,
        cranes=tuple(_crane(c) for c in d["cranes"]),
        obstacles=tuple(_obstacle(o) for o in d.get("obstacles", [])),
        modules=tuple(_module(m) for m in d.get("modules", [])),
        current_lifts=tuple(_id(m) for m in d.get("current_lifts", [])),
    )


def _deg(rad: float) -> float:
    return round(math.degrees(rad), 9)


def _pose_dict(p: Pose) -> dict:
    return {"position": list(p.position), "yaw_deg": _deg(p.yaw)}


def site_to_dict(site: Site) -> dict:
    """A Site as file data (degrees, tonnes, m/min, rpm)."""
    r = site.rules
    return {
        "format": FORMAT,
        "name": site.name,
        "rules": {
            "min_clearance_m": r.min_clearance_m,
            "min_crane_separation_m": r.min_crane_separation_m,
            "approach_corridor": {
                "radius_m": r.corridor_radius_m,
                "height_m": r.corridor_height_m,
                "min_clearance_m": r.corridor_clearance_m,
            },
            "shield": dataclasses.asdict(r.shield),
        },
        "cranes": [_crane_dict(c) for c in site.cranes],
        "obstacles": [_obstacle_dict(o) for o in site.obstacles],
        "modules": [
            {
                "id": m.id,
                "size": list(m.size),
                "mass_t": m.mass / TONNE,
                "pick": _pose_dict(m.pick),
                "place": _pose_dict(m.place),
                "crane": m.crane,
                "storey": m.storey,
            }
            for m in site.modules
        ],
        "current_lifts": list(site.current_lifts),
    }


def _crane_dict(c: Crane) -> dict:
    return {
        "id": c.id,
        "base": list(c.base),
        "jib_height": c.jib_height,
        "jib_length": c.jib_length,
        "counter_jib_length": c.counter_jib_length,
        "trolley_range": list(c.trolley_range),
        "hook_range": list(c.hook_range),
        "speeds": {
            "slew_rpm": round(c.max_speed[0] / RPM, 9),
            "trolley_m_min": round(c.max_speed[1] / M_MIN, 9),
            "hoist_m_min": round(c.max_speed[2] / M_MIN, 9),
        },
        "accelerations": dict(
            zip(("slew_rad_s2", "trolley_m_s2", "hoist_m_s2"), c.max_accel, strict=True)
        ),
        "load_chart": [[r, cap / TONNE] for r, cap in c.load_chart],
        "start": {"slew_deg": _deg(c.start[0]), "trolley_m": c.start[1], "hook_m": c.start[2]},
        "attach_distance_m": c.attach_distance,
        "release_distance_m": c.release_distance,
        "geometry": vars(c.geometry).copy(),
    }


def _obstacle_dict(o: Obstacle) -> dict:
    d = {
        "id": o.id,
        "kind": o.kind,
        "center": list(o.center),
        "size": list(o.size),
        "yaw_deg": _deg(o.yaw),
    }
    optional = {
        "storey": o.storey,
        "name": o.name,
        "ifc_class": o.ifc_class,
        "global_id": o.global_id,
    }
    d.update({k: v for k, v in optional.items() if v is not None})
    return d
