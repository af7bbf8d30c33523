"""Lift plans: the ``liftpath-plan/1`` file that every planner writes and the viewer reads.

A ``LiftPlan`` holds, for each crane that moves, its time stamps, configurations q = (slew [rad],
trolley [m], hook depth [m]), the actions in [-1, 1] that drove it, its loaded flags and its pick
and release events; then the plan's metrics and, optionally, its clearance timeline (external
clearance of every crane and internal clearance of every pair of cranes over time, as the
clearance engine computes them).

Files state slew angles in degrees and carry the unit in every field name (``slew_deg``,
``trolley_m``, ``t_s``); this module converts once, at the boundary. ``load_plan`` checks a file
against ``PLAN_SCHEMA`` and a few rules a schema cannot state (equal lengths, increasing time) and
raises ``LiftpathError`` with one line naming the file and the field.

``scripted_plan(site)`` makes a plan without planning: it drives each crane of the site's current
lifts through fixed waypoints. It is a demonstration and a test fixture, not a planner; whether
its motion keeps the clearance rules is for ``clearance_timeline`` to say.

>>> site = case_study()
>>> plan = scripted_plan(site)
>>> plan = replace(plan, clearance=clearance_timeline(scene_for_plan(site, plan), plan))
>>> save_plan(plan, "out/casestudy.plan.json")
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import jsonschema
import numpy as np

from liftpath.crane.kinematics import step_motion, wrap_angle
from liftpath.crane.params import crane_params
from liftpath.crane.parts import PART_NAMES
from liftpath.errors import LiftpathError
from liftpath.files import atomic_write
from liftpath.scene import Scene, clearance, crane_pairs, lift_scene, module_obstacle
from liftpath.site.model import Site
from liftpath.site.reach import forward_kinematics, hook_point_for, inverse_kinematics
from liftpath.validation import check_format, check_schema, read_text

FORMAT = "liftpath-plan/1"
EVENT_KINDS = ("pick", "release")


@dataclass(frozen=True)
class Event:
    """A pick (the hook takes the module) or a release (the hook sets it down)."""

    kind: str
    """``pick`` or ``release``"""
    t: float
    """[s]"""
    module: str


@dataclass(frozen=True)
class CraneTrack:
    """One crane's motion: every array has the time steps as its leading axis."""

    crane: str
    module: str | None
    """the module this crane lifts (None: it only moves)"""
    t: np.ndarray  # (T,) time stamps [s], strictly increasing
    q: np.ndarray  # (T, 3) slew [rad], trolley [m], hook depth [m]
    action: np.ndarray  # (T, 3) commanded fraction of top speed, slew, trolley, hoist, in [-1, 1]
    loaded: np.ndarray  # (T,) bool, the module hangs from the hook
    events: tuple[Event, ...] = ()
    shielded: np.ndarray | None = None
    """(T,) bool: the anti-collision shield changed the command of the step that ended here
    (``liftpath.shield``); None where no shield guarded the motion"""


@dataclass(frozen=True)
class ClearanceTimeline:
    """Clearances of a plan over time, from the clearance engine (``Scene.query`` per step)."""

    t: np.ndarray  # (T,) [s]
    crane_ids: tuple[str, ...]
    external: np.ndarray  # (n, T) least distance of each crane to the environment [m]
    nearest: tuple[tuple[str, ...], ...]  # (n, T) nearest obstacle id, "<crane>.mast" for its own
    external_part: tuple[tuple[str, ...], ...]  # (n, T) the crane's closest part
    external_ok: np.ndarray  # (n, T) bool, the clearance rule holds (corridor exemption applied)
    pairs: tuple[tuple[str, str], ...]
    internal: np.ndarray  # (n_pairs, T) least distance between the two cranes of each pair [m]
    internal_parts: tuple[tuple[tuple[str, str], ...], ...]  # (n_pairs, T) closest parts
    internal_ok: np.ndarray  # (n_pairs, T) bool, the separation rule holds
    min_clearance_m: float
    min_crane_separation_m: float


@dataclass(frozen=True)
class LiftPlan:
    """A lift plan for one site: what each crane does, how well, and how close it comes."""

    site: str
    """the site's name, as in its site file"""
    method: str
    """what made the plan: astar, rrt, ga, rl, scripted, ..."""
    dt: float
    """control step [s]"""
    cranes: tuple[CraneTrack, ...]
    metrics: dict[str, Any] = field(default_factory=dict)
    """plain JSON values: numbers, strings, booleans, and lists or mappings of them"""
    clearance: ClearanceTimeline | None = None

    def track(self, crane_id: str) -> CraneTrack:
        """The track of the crane with this id."""
        for track in self.cranes:
            if track.crane == crane_id:
                return track
        raise KeyError(crane_id)

    @property
    def duration(self) -> float:
        """From the first time stamp of any crane to the last [s]."""
        return float(max(c.t[-1] for c in self.cranes) - min(c.t[0] for c in self.cranes))


# SCHEMA

_NUMBERS = {"type": "array", "items": {"type": "number"}, "minItems": 1}
_ACTIONS = {
    "type": "array",
    "items": {"type": "number", "minimum": -1, "maximum": 1},
    "minItems": 1,
}
_BOOLS = {"type": "array", "items": {"type": "boolean"}, "minItems": 1}
_STRINGS = {"type": "array", "items": {"type": "string"}, "minItems": 1}
_ID = {"type": "string", "minLength": 1}


def _object(properties: dict, required: list[str], description: str = "") -> dict:
    out = {
        "type": "object",
        "properties": properties,
        "required": required,
        "additionalProperties": False,
    }
    if description:
        out["description"] = description
    return out


PLAN_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "liftpath lift plan (liftpath-plan/1)",
    **_object(
        {
            "format": {"const": FORMAT},
            "site": {"type": "string", "description": "name of the site the plan is for"},
            "method": {"type": "string", "description": "what made it: astar, rrt, ga, rl, ..."},
            "dt_s": {"type": "number", "exclusiveMinimum": 0, "description": "control step [s]"},
            "cranes": {
                "type": "array",
                "minItems": 1,
                "items": _object(
                    {
                        "id": _ID,
                        "module": {"type": ["string", "null"]},
                        "t_s": {**_NUMBERS, "description": "time stamps [s], increasing"},
                        "q": _object(
                            {"slew_deg": _NUMBERS, "trolley_m": _NUMBERS, "hook_m": _NUMBERS},
                            ["slew_deg", "trolley_m", "hook_m"],
                            "configuration per time stamp; hook_m is the depth below the jib",
                        ),
                        "action": _object(
                            {"slew": _ACTIONS, "trolley": _ACTIONS, "hoist": _ACTIONS},
                            ["slew", "trolley", "hoist"],
                            "commanded fraction of each drive's top speed, in [-1, 1]",
                        ),
                        "loaded": {**_BOOLS, "description": "the module hangs from the hook"},
                        "shielded": {
                            **_BOOLS,
                            "description": "the anti-collision shield changed the command of "
                            "the step that ended at this time stamp (only where a shield ran)",
                        },
                        "events": {
                            "type": "array",
                            "items": _object(
                                {
                                    "kind": {"enum": list(EVENT_KINDS)},
                                    "t_s": {"type": "number"},
                                    "module": _ID,
                                },
                                ["kind", "t_s", "module"],
                            ),
                        },
                    },
                    ["id", "module", "t_s", "q", "action", "loaded", "events"],
                ),
            },
            "metrics": {"type": "object"},
            "clearance": _object(
                {
                    "t_s": _NUMBERS,
                    "rules": _object(
                        {
                            "min_clearance_m": {"type": "number"},
                            "min_crane_separation_m": {"type": "number"},
                        },
                        ["min_clearance_m", "min_crane_separation_m"],
                    ),
                    "external": {
                        "type": "array",
                        "items": _object(
                            {
                                "crane": _ID,
                                "clearance_m": _NUMBERS,
                                "nearest": _STRINGS,
                                "part": _STRINGS,
                                "ok": _BOOLS,
                            },
                            ["crane", "clearance_m", "nearest", "part", "ok"],
                        ),
                    },
                    "internal": {
                        "type": "array",
                        "items": _object(
                            {
                                "cranes": {
                                    "type": "array",
                                    "items": _ID,
                                    "minItems": 2,
                                    "maxItems": 2,
                                },
                                "clearance_m": _NUMBERS,
                                "parts": {
                                    "type": "array",
                                    "items": {
                                        "type": "array",
                                        "items": {"type": "string"},
                                        "minItems": 2,
                                        "maxItems": 2,
                                    },
                                    "minItems": 1,
                                },
                                "ok": _BOOLS,
                            },
                            ["cranes", "clearance_m", "parts", "ok"],
                        ),
                    },
                },
                ["t_s", "rules", "external", "internal"],
                "clearances over time, from the clearance engine",
            ),
        },
        ["format", "site", "method", "dt_s", "cranes", "metrics"],
    ),
}

_VALIDATOR = jsonschema.Draft202012Validator(PLAN_SCHEMA)


# TO AND FROM FILE DATA


def _floats(a: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(a, float).ravel()]


def plan_to_dict(plan: LiftPlan) -> dict:
    """A plan as file data (degrees, units in the field names)."""
    cranes = [
        {
            "id": c.crane,
            "module": c.module,
            "t_s": _floats(c.t),
            "q": {
                "slew_deg": _floats(np.degrees(c.q[:, 0])),
                "trolley_m": _floats(c.q[:, 1]),
                "hook_m": _floats(c.q[:, 2]),
            },
            "action": {
                "slew": _floats(c.action[:, 0]),
                "trolley": _floats(c.action[:, 1]),
                "hoist": _floats(c.action[:, 2]),
            },
            "loaded": [bool(x) for x in c.loaded],
            "events": [{"kind": e.kind, "t_s": float(e.t), "module": e.module} for e in c.events],
        }
        | ({} if c.shielded is None else {"shielded": [bool(x) for x in c.shielded]})
        for c in plan.cranes
    ]
    data: dict[str, Any] = {
        "format": FORMAT,
        "site": plan.site,
        "method": plan.method,
        "dt_s": float(plan.dt),
        "cranes": cranes,
        "metrics": plan.metrics,
    }
    if plan.clearance is not None:
        data["clearance"] = timeline_to_dict(plan.clearance)
    return data


def timeline_to_dict(tl: ClearanceTimeline) -> dict:
    """A clearance timeline as file data (the ``clearance`` section of a plan)."""
    return {
        "t_s": _floats(tl.t),
        "rules": {
            "min_clearance_m": tl.min_clearance_m,
            "min_crane_separation_m": tl.min_crane_separation_m,
        },
        "external": [
            {
                "crane": crane_id,
                "clearance_m": _floats(tl.external[k]),
                "nearest": list(tl.nearest[k]),
                "part": list(tl.external_part[k]),
                "ok": [bool(x) for x in tl.external_ok[k]],
            }
            for k, crane_id in enumerate(tl.crane_ids)
        ],
        "internal": [
            {
                "cranes": list(pair),
                "clearance_m": _floats(tl.internal[p]),
                "parts": [list(x) for x in tl.internal_parts[p]],
                "ok": [bool(x) for x in tl.internal_ok[p]],
            }
            for p, pair in enumerate(tl.pairs)
        ],
    }


def _check_track(c: dict, k: int) -> None:
    where = f"cranes[{k}]"
    n = len(c["t_s"])
    columns = [("q", name) for name in c["q"]] + [("action", name) for name in c["action"]]
    for group, name in columns:
        if len(c[group][name]) != n:
            raise LiftpathError(
                f"{where}.{group}.{name}: {len(c[group][name])} values for {n} time stamps"
            )
    for name in ("loaded", "shielded"):
        if name in c and len(c[name]) != n:
            raise LiftpathError(f"{where}.{name}: {len(c[name])} values for {n} time stamps")
    t = np.asarray(c["t_s"], float)
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0)) + 1
        raise LiftpathError(f"{where}.t_s[{i}]: time stamps must increase (got {t[i]:g})")
    carrying = None  # one module at a time: its pick, then its release; the first is `module`
    for i, e in enumerate(c["events"]):
        expected = c["module"] if i == 0 else carrying
        if e["kind"] == "release" or i == 0:
            if e["module"] != expected:
                raise LiftpathError(
                    f"{where}.events[{i}].module: {e['module']!r} is not the module it lifts "
                    f"now, {expected!r}"
                )
        elif carrying is not None and c["events"][i - 1]["kind"] == "pick":
            raise LiftpathError(
                f"{where}.events[{i}]: picks {e['module']!r} before setting {carrying!r} down"
            )
        carrying = e["module"]
        if not t[0] - 1e-9 <= e["t_s"] <= t[-1] + 1e-9:
            raise LiftpathError(
                f"{where}.events[{i}].t_s: {e['t_s']:g} s is outside the track "
                f"({t[0]:g}-{t[-1]:g} s)"
            )


def _check_timeline(data: dict, crane_ids: list[str]) -> None:
    n = len(data["t_s"])
    for group in ("external", "internal"):
        for k, item in enumerate(data[group]):
            for name in ("clearance_m", "nearest", "part", "parts", "ok"):
                if name in item and len(item[name]) != n:
                    raise LiftpathError(
                        f"clearance.{group}[{k}].{name}: {len(item[name])} values for "
                        f"{n} time stamps"
                    )
            ids = [item["crane"]] if group == "external" else item["cranes"]
            for crane_id in ids:
                if crane_id not in crane_ids:
                    raise LiftpathError(f"clearance.{group}[{k}]: unknown crane {crane_id!r}")


def plan_from_dict(data: Any) -> LiftPlan:
    """Validate file data and convert it to an SI ``LiftPlan``."""
    check_format(data, FORMAT, LiftpathError, "plan")
    check_schema(data, _VALIDATOR)
    ids = [c["id"] for c in data["cranes"]]
    if len(set(ids)) != len(ids):
        raise LiftpathError(f"cranes: crane ids must be unique (got {', '.join(ids)})")
    for k, c in enumerate(data["cranes"]):
        _check_track(c, k)
    tracks = tuple(
        CraneTrack(
            crane=c["id"],
            module=c["module"],
            t=np.asarray(c["t_s"], float),
            q=np.stack(
                [np.radians(c["q"]["slew_deg"]), c["q"]["trolley_m"], c["q"]["hook_m"]], -1
            ).astype(float),
            action=np.stack(
                [c["action"]["slew"], c["action"]["trolley"], c["action"]["hoist"]], -1
            ).astype(float),
            loaded=np.asarray(c["loaded"], bool),
            events=tuple(Event(e["kind"], float(e["t_s"]), e["module"]) for e in c["events"]),
            shielded=np.asarray(c["shielded"], bool) if "shielded" in c else None,
        )
        for c in data["cranes"]
    )
    timeline = None
    if "clearance" in data:
        _check_timeline(data["clearance"], ids)
        timeline = _timeline_from_dict(data["clearance"])
    return LiftPlan(
        site=data["site"],
        method=data["method"],
        dt=float(data["dt_s"]),
        cranes=tracks,
        metrics=data["metrics"],
        clearance=timeline,
    )


def _timeline_from_dict(d: dict) -> ClearanceTimeline:
    ext, inn = d["external"], d["internal"]
    n_t = len(d["t_s"])
    return ClearanceTimeline(
        t=np.asarray(d["t_s"], float),
        crane_ids=tuple(e["crane"] for e in ext),
        external=np.asarray([e["clearance_m"] for e in ext], float).reshape(len(ext), n_t),
        nearest=tuple(tuple(e["nearest"]) for e in ext),
        external_part=tuple(tuple(e["part"]) for e in ext),
        external_ok=np.asarray([e["ok"] for e in ext], bool).reshape(len(ext), n_t),
        pairs=tuple((p["cranes"][0], p["cranes"][1]) for p in inn),
        internal=np.asarray([p["clearance_m"] for p in inn], float).reshape(len(inn), n_t),
        internal_parts=tuple(tuple((a, b) for a, b in p["parts"]) for p in inn),
        internal_ok=np.asarray([p["ok"] for p in inn], bool).reshape(len(inn), n_t),
        min_clearance_m=float(d["rules"]["min_clearance_m"]),
        min_crane_separation_m=float(d["rules"]["min_crane_separation_m"]),
    )


def save_plan(plan: LiftPlan, path: str | Path) -> Path:
    """Write a plan as ``liftpath-plan/1`` JSON, atomically; non-finite numbers are refused."""
    try:
        text = json.dumps(plan_to_dict(plan), allow_nan=False, separators=(",", ":"))
    except ValueError:
        raise LiftpathError(f"{path}: the plan holds a number that is not finite") from None
    return atomic_write(path, text + "\n")


def load_plan(path: str | Path) -> LiftPlan:
    """Read and validate a plan file; ``LiftpathError`` names the file and the field."""
    path = Path(path)
    text = read_text(path)
    try:
        data = json.loads(text, parse_constant=_refuse_constant)
    except json.JSONDecodeError as e:
        raise LiftpathError(
            f"{path}: not valid JSON: {e.msg} at line {e.lineno} column {e.colno}"
        ) from None
    except ValueError as e:
        raise LiftpathError(f"{path}: {e}") from None
    try:
        return plan_from_dict(data)
    except LiftpathError as e:
        raise LiftpathError(f"{path}: {e}") from None


def _refuse_constant(name: str) -> float:
    raise ValueError(f"not a finite number: {name}")


# SAMPLING AND THE CLEARANCE TIMELINE


def plan_times(plan: LiftPlan) -> np.ndarray:
    """Every time stamp of every crane, sorted and without repeats (T,) [s]."""
    return np.unique(np.concatenate([c.t for c in plan.cranes]))


def sample_track(track: CraneTrack, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q (T, 3) and loaded (T,) of a track at times t: q linear in between (slew the short way
    round), loaded as of the last time stamp; before its first and after its last stamp a crane
    stands still."""
    q = np.asarray(track.q, float)
    slew = np.unwrap(q[:, 0])
    out = np.stack([np.interp(t, track.t, col) for col in (slew, q[:, 1], q[:, 2])], -1)
    out[:, 0] = (out[:, 0] + np.pi) % (2 * np.pi) - np.pi
    idx = np.clip(np.searchsorted(track.t, t, side="right") - 1, 0, len(track.t) - 1)
    return out, np.asarray(track.loaded, bool)[idx]


def scene_for_plan(site: Site, plan: LiftPlan) -> Scene:
    """The scene of ``site`` with each crane of the plan lifting the plan's module."""
    lifts = {site.module(m).crane: m for m in site.current_lifts}
    for track in plan.cranes:
        if track.module is not None:
            lifts[track.crane] = track.module
    check_plan_fits_site(site, plan)
    return Scene.from_site(dataclasses.replace(site, current_lifts=tuple(lifts.values())))


def check_plan_fits_site(site: Site, plan: LiftPlan) -> None:
    """LiftpathError unless the plan's site, cranes and modules are the site's."""
    if plan.site != site.name:
        raise LiftpathError(f"site: the plan is for {plan.site!r}, not for {site.name!r}")
    crane_ids = [c.id for c in site.cranes]
    for k, track in enumerate(plan.cranes):
        if track.crane not in crane_ids:
            raise LiftpathError(
                f"cranes[{k}].id: the site has no crane {track.crane!r} "
                f"(cranes: {', '.join(crane_ids)})"
            )
        modules = lifted_modules(track)
        if not modules:
            if track.loaded.any():
                raise LiftpathError(f"cranes[{k}].loaded: loaded but no module is named")
            continue
        for module_id in modules:
            try:
                module = site.module(module_id)
            except KeyError:
                raise LiftpathError(
                    f"cranes[{k}].module: the site has no module {module_id!r}"
                ) from None
            if module.crane != track.crane:
                raise LiftpathError(
                    f"cranes[{k}].module: module {module.id} is assigned to {module.crane}, "
                    f"not to {track.crane}"
                )


def lifted_modules(track: CraneTrack) -> tuple[str, ...]:
    """The modules a track lifts, in the order of its picks (a storey plan lifts several), or
    its ``module`` where it has no pick events."""
    picks = tuple(e.module for e in track.events if e.kind == "pick")
    if picks:
        return picks
    return () if track.module is None else (track.module,)


def _timeline_arrays(scene: Scene, plan: LiftPlan) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = plan_times(plan)
    n = len(scene.crane_ids)
    q = np.tile(np.asarray(scene.arrays.cranes.start, float), (len(t), 1, 1))  # (T, n, 3)
    loaded = np.zeros((len(t), n), bool)
    for k, track in enumerate(plan.cranes):
        if track.crane not in scene.crane_ids:
            raise LiftpathError(f"cranes[{k}].id: the scene has no crane {track.crane!r}")
        i = scene.crane_ids.index(track.crane)
        if track.loaded.any() and scene.lift_modules[i] != track.module:
            raise LiftpathError(
                f"cranes[{k}].module: the plan lifts {track.module!r} with {track.crane} but the "
                f"scene's lift is {scene.lift_modules[i]!r} (build it with scene_for_plan)"
            )
        q[:, i], loaded[:, i] = sample_track(track, t)
    return t, q, loaded


_clearance_over_time = jax.jit(jax.vmap(clearance, in_axes=(None, 0, 0)))


def clearance_timeline(scene: Scene, plan: LiftPlan) -> ClearanceTimeline:
    """Re-check a plan with the clearance engine: ``Scene.query`` at every time stamp of the plan
    (all cranes at once, vmapped over time). Cranes the plan leaves out stand at their start."""
    t, q, loaded = _timeline_arrays(scene, plan)
    size = 1 << max(int(len(t) - 1).bit_length(), 6)  # few shapes: few compilations
    pad = size - len(t)
    q = np.concatenate([q, np.repeat(q[-1:], pad, 0)])
    loaded = np.concatenate([loaded, np.repeat(loaded[-1:], pad, 0)])
    c = jax.device_get(
        _clearance_over_time(scene.arrays, jnp.asarray(q, jnp.float32), jnp.asarray(loaded))
    )
    c = jax.tree_util.tree_map(lambda x: x[: len(t)], c)
    ids = scene.crane_ids

    def obstacle_name(k: int, index: int) -> str:
        return f"{ids[k]}.mast" if index < 0 else scene.obstacle_ids[index]

    pairs = crane_pairs(len(ids))
    rules = scene.site.rules
    return ClearanceTimeline(
        t=t,
        crane_ids=ids,
        external=np.asarray(c.external, float).T,
        nearest=tuple(
            tuple(obstacle_name(k, int(i)) for i in c.external_obstacle[:, k])
            for k in range(len(ids))
        ),
        external_part=tuple(
            tuple(PART_NAMES[int(i)] for i in c.external_part[:, k]) for k in range(len(ids))
        ),
        external_ok=np.asarray(c.external_ok, bool).T,
        pairs=tuple((ids[i], ids[j]) for i, j in pairs),
        internal=np.asarray(c.internal, float).T,
        internal_parts=tuple(
            tuple((PART_NAMES[int(a)], PART_NAMES[int(b)]) for a, b in c.internal_parts[:, p])
            for p in range(len(pairs))
        ),
        internal_ok=np.asarray(c.internal_ok, bool).T,
        min_clearance_m=rules.min_clearance_m,
        min_crane_separation_m=rules.min_crane_separation_m,
    )


def plan_clearance(site: Site, plan: LiftPlan) -> ClearanceTimeline:
    """The clearance timeline of any plan on ``site``: of one scene (``scene_for_plan``) for a
    plan of at most one lift per crane, else joined from the spans of ``plan_spans``."""
    spans = plan_spans(site, plan)
    if len(spans) == 1:
        return clearance_timeline(*spans[0])
    return _joined([clearance_timeline(scene, window) for scene, window in spans])


def plan_spans(site: Site, plan: LiftPlan) -> list[tuple[Scene, LiftPlan]]:
    """The plan cut where its scene changes, as (scene, the plan over that span) in time order.
    A plan of at most one lift per crane is one span (``scene_for_plan``). A plan of several
    lifts per crane (a storey) has a span between every two events: each crane carrying the
    module it lifts in that span, every module set down before it standing at its place as an
    obstacle."""
    check_plan_fits_site(site, plan)
    if all(len(lifted_modules(track)) <= 1 for track in plan.cranes):
        return [(scene_for_plan(site, plan), plan)]
    t = plan_times(plan)
    events = [e for track in plan.cranes for e in track.events]
    bounds = np.unique([e.t for e in events])
    span = np.searchsorted(bounds, t, side="right")
    spans = []
    for s in np.unique(span):
        begins = bounds[s - 1] if s > 0 else -math.inf
        released = [e.module for e in events if e.kind == "release" and e.t <= begins]
        lifting = [
            next((m for m in lifted_modules(track) if m not in released), None)
            for track in plan.cranes
        ]
        extra = tuple(module_obstacle(site, m, "place") for m in released)
        spans.append(
            (lift_scene(site, tuple(lifting), extra), _window(plan, lifting, t[span == s]))
        )
    return spans


def _window(plan: LiftPlan, lifting: list[str | None], t: np.ndarray) -> LiftPlan:
    """The plan sampled at times t, each crane's track naming the module it lifts then."""
    tracks = []
    for track, module in zip(plan.cranes, lifting, strict=True):
        q, loaded = sample_track(track, t)
        tracks.append(
            CraneTrack(track.crane, module, t, q, np.zeros_like(q), loaded & (module is not None))
        )
    return dataclasses.replace(plan, cranes=tuple(tracks), clearance=None)


def _joined(parts: list[ClearanceTimeline]) -> ClearanceTimeline:
    """Timelines of consecutive spans as one."""
    first = parts[0]

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(p, name) for p in parts], -1)

    def names(name: str) -> tuple:
        rows = zip(*(getattr(p, name) for p in parts), strict=True)
        return tuple(tuple(x for part in row for x in part) for row in rows)

    return dataclasses.replace(
        first,
        t=cat("t"),
        external=cat("external"),
        nearest=names("nearest"),
        external_part=names("external_part"),
        external_ok=cat("external_ok"),
        internal=cat("internal"),
        internal_parts=names("internal_parts"),
        internal_ok=cat("internal_ok"),
    )


# A SCRIPTED DEMONSTRATION (NOT A PLANNER)


@dataclass(frozen=True)
class _Leg:
    targets: dict[int, float]
    """axis (0 slew, 1 trolley, 2 hoist) -> target value; the other axes hold still"""
    event: str | None = None
    """``pick`` or ``release`` once the leg ends"""
    after: tuple[int, int] | None = None
    """(crane, leg): this leg starts only once that leg of that crane has ended"""


def _legs(site: Site, k: int, module_id: str, stagger: bool) -> tuple[list[_Leg], np.ndarray]:
    crane = site.cranes[k]
    module = site.module(module_id)
    pick = inverse_kinematics(crane, hook_point_for(crane, module, module.pick))
    place = inverse_kinematics(crane, hook_point_for(crane, module, module.place))
    up = crane.hook_range[0]
    wait = (k - 1, 4) if stagger and k > 0 else None
    legs = [
        _Leg({2: up}),  # hoist up
        _Leg({0: pick[0], 1: pick[1]}),  # slew and trolley over the truck bay
        _Leg({2: pick[2]}, "pick", after=wait),  # lower onto the module
        _Leg({2: up}),  # hoist it up
        _Leg({0: place[0], 1: place[1]}),  # slew and trolley over the place point
        _Leg({2: place[2]}, "release"),  # lower it into place
        _Leg({2: up}),  # hoist the empty hook
    ]
    return legs, np.stack([pick, place])


def _command(err: float, v: float, v_max: float, a_max: float, dt: float) -> float:
    """Fraction of top speed toward a target ``err`` away: the fastest next velocity from which
    the drive, decelerating at ``a_max`` step by step, still stops before the target."""
    toward = math.copysign(1.0, err) * v
    room = abs(err) - 0.5 * toward * dt  # what is left after this step at the present speed
    speed = a_max * (-dt + math.sqrt(dt * dt + 2.0 * room / a_max)) if room > 0 else 0.0
    return math.copysign(min(v_max, speed) / v_max, err)


def scripted_plan(site: Site, dt: float = 0.5, stagger: bool = True) -> LiftPlan:
    """A scripted demonstration, not a planner: each crane of the site's current lifts hoists its
    empty hook up, slews and trolleys over its module's pick point, lowers, picks it up (within
    the crane's attach distance), hoists, slews and trolleys over the place point, lowers, releases
    (within its release distance) and hoists the empty hook. Drives follow ``step_motion`` under
    each crane's speed and acceleration limits; the slew goes the short way round. With
    ``stagger`` each later crane waits, hook up, over its pick point until the crane before it has
    reached its place point. Nothing here checks clearances: run ``clearance_timeline`` for that.
    """
    if not site.current_lifts:
        raise LiftpathError("site: no current lifts to script (current_lifts is empty)")
    params = crane_params(site.cranes)
    n = len(site.cranes)
    moving = {site.crane_index(site.module(m).crane): m for m in site.current_lifts}
    plans = {k: _legs(site, k, m, stagger) for k, m in moving.items()}
    step = jax.jit(step_motion, static_argnums=4)
    q = np.asarray(params.start, float).copy()
    v = np.zeros((n, 3))
    v_max, a_max = np.asarray(params.v_max, float), np.asarray(params.a_max, float)
    leg = dict.fromkeys(moving, 0)
    loaded = np.zeros(n, bool)
    events: dict[int, list[Event]] = {k: [] for k in moving}
    times, qs, actions, loads = [], [], [], []
    max_steps = int(3600 / dt)
    for i in range(max_steps + 1):
        t = i * dt
        action = np.zeros((n, 3))
        for k, m in moving.items():
            legs, _ = plans[k]
            while leg[k] < len(legs):
                current = legs[leg[k]]
                if current.after is not None and leg[current.after[0]] <= current.after[1]:
                    break  # waiting for the other crane
                errs = {
                    a: float(wrap_angle(x - q[k, 0])) if a == 0 else x - q[k, a]
                    for a, x in current.targets.items()
                }
                tol = {0: 0.02 / max(q[k, 1], 1.0), 1: 0.02, 2: 0.02}
                settled = all(abs(e) <= tol[a] for a, e in errs.items())
                if not (settled and np.all(np.abs(v[k]) <= a_max[k] * dt)):
                    for a, e in errs.items():
                        action[k, a] = _command(e, v[k, a], v_max[k, a], a_max[k, a], dt)
                    break
                if current.event is not None:  # the leg has ended on a pick or a release
                    _check_event(site, k, m, q[k], current.event)
                    loaded[k] = current.event == "pick"
                    events[k].append(Event(current.event, t, m))
                leg[k] += 1
        times.append(t)
        qs.append(q.copy())
        actions.append(action)
        loads.append(loaded.copy())
        if all(leg[k] == len(plans[k][0]) for k in moving):
            break
        q_new, v_new = step(params, jnp.asarray(q, jnp.float32), jnp.asarray(v), action, dt)
        q, v = np.asarray(q_new, float), np.asarray(v_new, float)
    else:
        raise RuntimeError("scripted_plan: the cranes did not reach their waypoints in an hour")
    t_all, q_all = np.asarray(times), np.asarray(qs)
    a_all, l_all = np.asarray(actions), np.asarray(loads)
    tracks = tuple(
        CraneTrack(
            crane=site.cranes[k].id,
            module=m,
            t=t_all,
            q=q_all[:, k],
            action=a_all[:, k],
            loaded=l_all[:, k],
            events=tuple(events[k]),
        )
        for k, m in sorted(moving.items())
    )
    metrics = {
        "duration_s": float(t_all[-1]),
        "lift_time_s": {
            tr.crane: float(tr.events[-1].t - tr.events[0].t) for tr in tracks if tr.events
        },
        "note": "scripted demonstration: fixed waypoints, no planning, no clearance checks",
    }
    return LiftPlan(site=site.name, method="scripted", dt=dt, cranes=tracks, metrics=metrics)


def _check_event(site: Site, k: int, module_id: str, q: np.ndarray, kind: str) -> None:
    crane = site.cranes[k]
    module = site.module(module_id)
    point = hook_point_for(crane, module, module.pick if kind == "pick" else module.place)
    limit = crane.attach_distance if kind == "pick" else crane.release_distance
    if np.linalg.norm(forward_kinematics(crane, tuple(q)) - point) > limit:
        raise RuntimeError(f"scripted_plan: {crane.id} missed its {kind} point")
