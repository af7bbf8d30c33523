"""IFC models -> liftpath sites, with IfcOpenShell.

``read_ifc`` runs IfcOpenShell in a separate worker process with a time limit (IfcOpenShell can
crash or hang on some malformed files), so a bad model costs one clear ``LiftpathError`` line,
never the process. The worker opens the model, checks its units, numbers its storeys, runs the
geometry iterator on several cores and turns each selected element into a VA-OBB: its plan
footprint's smallest enclosing rectangle (the yaw) and its vertical extent. ``site_from_ifc``
then applies the construction state, merges boxes that lose at most a stated tolerance, places
or reads the cranes and returns a validated ``Site``.

Example::

    roof = ImportOptions(module_ids=("3ThA22djr8AQQ9eQMA5s7I",))  # duplex.ifc's roof slab
    result = site_from_ifc("duplex.ifc", roof)
    save_site(result.site, "duplex.site.yaml")

Run as ``python -m liftpath.site.ifc REQUEST.json RESULT.json`` it is the worker itself.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from liftpath.errors import LiftpathError, SiteError
from liftpath.site.footprint import min_area_rectangle
from liftpath.site.model import Crane, Module, Obstacle, Pose, Site, Vec3

SCHEMAS = ("IFC2X3", "IFC4", "IFC4X3")
MAX_EXTENT_M = 1000.0
"""a model wider or taller than this is refused: no building site is kilometres across"""
MIN_EXTENT_M = 0.5
"""a model smaller than this is refused: its length unit is almost certainly wrong"""
MAX_OFFSET_M = 10_000.0
"""a model farther than this from its origin is refused (float32 scenes lose millimetres there)"""
MIN_SIZE_M = 0.001
"""least extent of a box along any axis [m]"""
DEFAULT_TIMEOUT_S = 300.0
DEFAULT_MERGE_TOLERANCE_M = 0.05
MODULE_DENSITY_KG_M3 = 250.0
"""mass per m³ of a module's box when the model states no ``Liftpath.MassT`` (a 20-25 t module
of 8.0 x 3.6 x 3.0 m is 230-290 kg/m³)"""
LIFTPATH_PSET = "Liftpath"
"""property set liftpath writes (``Id``, ``Kind``, ``Crane``, ``MassT``) and reads back"""
_SAME_YAW_RAD = 1e-4


@dataclass(frozen=True)
class Storey:
    """An IfcBuildingStorey: liftpath's number for it, its name and elevation."""

    number: int
    """by elevation: the storey nearest elevation 0 is 1, the ones below 0, -1, ..."""
    name: str
    elevation: float
    """[m]"""
    global_id: str


@dataclass(frozen=True)
class ElementBox:
    """One IFC element as a VA-OBB, with what the model says about it."""

    global_id: str
    ifc_class: str
    name: str | None
    storey: int | None
    in_building: bool
    """contained (directly or through an aggregate) in a building or storey, not only the site"""
    center: Vec3
    size: Vec3
    yaw: float
    module: bool
    """selected as a module to lift"""
    props: dict = field(default_factory=dict)
    """the element's ``Liftpath`` property set (empty for models liftpath did not write)"""


@dataclass(frozen=True)
class IfcModel:
    """What the worker read from an IFC model (lengths in metres)."""

    path: Path
    schema: str
    length_unit: str
    unit_scale: float
    """metres per model length unit"""
    project: str | None
    storeys: tuple[Storey, ...]
    elements: tuple[ElementBox, ...]
    selected: int
    """selected elements with a representation (a module assembly counts once, for its parts)"""
    without_geometry: int
    """of those, the ones IfcOpenShell produced no shape for (they are left out)"""


@dataclass(frozen=True)
class ImportOptions:
    """How an IFC model becomes a site; each field is an option of ``liftpath site from-ifc``."""

    classes: tuple[str, ...] = ()
    """IFC classes (with subclasses) that become obstacles; empty: every building element"""
    exclude_classes: tuple[str, ...] = ()
    """IFC classes (with subclasses) left out even when ``classes`` selects them"""
    module_classes: tuple[str, ...] = ()
    """elements of these classes are modules to lift"""
    module_properties: tuple[str, ...] = ()
    """``PSET.PROP=VALUE`` (or ``PSET.PROP``, any value but false): elements are modules to lift"""
    module_ids: tuple[str, ...] = ()
    """GlobalIds of modules to lift"""
    built_up_to: str | None = None
    """storey number or name: storeys up to it stand; None: up to the one below the lowest module"""
    merge_tolerance: float = DEFAULT_MERGE_TOLERANCE_M
    """[m] boxes merge only if the merged box reaches at most this beyond them; 0: never merge"""
    module_density: float = MODULE_DENSITY_KG_M3
    """[kg/m³] module mass from its box where the model states none"""
    jobs: int | None = None
    """geometry iterator threads; None: every core this process may use"""
    timeout_s: float = DEFAULT_TIMEOUT_S
    """the worker is stopped after this long"""


# READING (parent side)


def read_ifc(
    path: str | os.PathLike[str],
    options: ImportOptions | None = None,
) -> IfcModel:
    """Read an IFC model in an isolated worker; ``LiftpathError`` names the file on bad input.

    Example::

        model = read_ifc("AC20-FZK-Haus.ifc")
        print(model.schema, len(model.elements), [s.name for s in model.storeys])
    """
    options = options or ImportOptions()
    path = Path(path)
    check_spf_file(path)
    request = {
        "path": str(path.resolve()),
        "classes": list(options.classes),
        "exclude_classes": list(options.exclude_classes),
        "module_classes": list(options.module_classes),
        "module_properties": list(options.module_properties),
        "module_ids": list(options.module_ids),
        "jobs": options.jobs or _cores(),
    }
    with tempfile.TemporaryDirectory(prefix="liftpath-ifc-") as tmp:
        request_file, result_file = Path(tmp, "request.json"), Path(tmp, "result.json")
        request_file.write_text(json.dumps(request))
        argv = [sys.executable, "-m", "liftpath.site.ifc", str(request_file), str(result_file)]
        data = run_worker(argv, result_file, path, options.timeout_s)
    return _model_from_result(path, data)


def _cores() -> int:
    """Cores this process may use."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def check_spf_file(path: Path) -> None:
    """Refuse, in one line, a file that is missing, not IFC-SPF, or cut short."""
    try:
        with path.open("rb") as f:
            head = f.read(64)
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 256))
            tail = f.read()
    except OSError as e:
        raise LiftpathError(f"{path}: cannot read: {e.strerror or e}") from None
    if not head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"ISO-10303-21;"):
        what = "it is empty" if not head else "it does not begin with ISO-10303-21;"
        raise LiftpathError(f"{path}: not an IFC file (IFC-SPF): {what}")
    if not tail.rstrip().endswith(b"END-ISO-10303-21;"):
        raise LiftpathError(f"{path}: truncated IFC file: it does not end with END-ISO-10303-21;")


def run_worker(argv: list[str], result_file: Path, path: Path, timeout_s: float) -> dict:
    """Run the worker command ``argv`` and return the JSON it wrote to ``result_file``.

    A crash (signal), a hang (``timeout_s``), an error exit or a missing result becomes one
    ``LiftpathError`` line that names ``path``.
    """
    try:
        proc = subprocess.run(
            argv, capture_output=True, text=True, errors="replace", timeout=timeout_s
        )
    except subprocess.TimeoutExpired:
        raise LiftpathError(
            f"{path}: IfcOpenShell did not finish reading the model within {timeout_s:g} s and "
            "was stopped (a larger model may need --timeout)"
        ) from None
    if proc.returncode < 0:
        name = signal.Signals(-proc.returncode).name
        raise LiftpathError(
            f"{path}: IfcOpenShell crashed reading the model ({name}); the file is probably "
            "malformed"
        )
    data = None
    if result_file.exists():
        try:
            data = json.loads(result_file.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            data = None
    if proc.returncode != 0 or not isinstance(data, dict):
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        last = lines[-1].strip() if lines else f"exit status {proc.returncode}"
        raise LiftpathError(f"{path}: IfcOpenShell failed reading the model: {last[:300]}")
    if "error" in data:
        message = data["error"]
        if data.get("parser_errors"):
            first = re.search(r"\[error\] \[[^\]]*\] ([^\n]*)", proc.stdout + proc.stderr)
            message += f" (first: {first.group(1).strip()[:200]})" if first else ""
        raise LiftpathError(f"{path}: {message}")
    return data


def _model_from_result(path: Path, data: dict) -> IfcModel:
    return IfcModel(
        path=path,
        schema=data["schema"],
        length_unit=data["length_unit"],
        unit_scale=data["unit_scale"],
        project=data["project"],
        storeys=tuple(Storey(**s) for s in data["storeys"]),
        elements=tuple(
            ElementBox(**{**e, "center": tuple(e["center"]), "size": tuple(e["size"])})
            for e in data["elements"]
        ),
        selected=data["selected"],
        without_geometry=data["without_geometry"],
    )


# GEOMETRY


def box_from_vertices(verts: np.ndarray) -> tuple[Vec3, Vec3, float]:
    """The VA-OBB of a mesh (n, 3): plan rectangle from ``min_area_rectangle``, z from min/max.

    A flat element (a surface, a line) gets ``MIN_SIZE_M`` of thickness: site files need boxes
    with extent, and growing a box never overstates clearance.
    """
    (cx, cy), (sx, sy), yaw = min_area_rectangle(verts[:, :2])
    z0, z1 = float(verts[:, 2].min()), float(verts[:, 2].max())
    size = (max(sx, MIN_SIZE_M), max(sy, MIN_SIZE_M), max(z1 - z0, MIN_SIZE_M))
    return (cx, cy, (z0 + z1) / 2), size, yaw


# MERGING


def _local_intervals(o: Obstacle, yaw: float) -> np.ndarray:
    """(3, 2) lo/hi of the box along the axes of a frame rotated by ``yaw`` (a multiple of π/2
    away from the box's own)."""
    c, s = math.cos(yaw), math.sin(yaw)
    u = o.center[0] * c + o.center[1] * s
    v = -o.center[0] * s + o.center[1] * c
    turns = round((o.yaw - yaw) / (math.pi / 2)) % 2
    su, sv = (o.size[0], o.size[1]) if turns == 0 else (o.size[1], o.size[0])
    half = np.array([su, sv, o.size[2]]) / 2
    mid = np.array([u, v, o.center[2]])
    return np.stack([mid - half, mid + half], -1)


def _same_yaw(a: float, b: float) -> bool:
    d = (a - b) % (math.pi / 2)
    return min(d, math.pi / 2 - d) < _SAME_YAW_RAD


@dataclass
class _Group:
    members: list[Obstacle]
    yaw: float
    iv: np.ndarray  # (m, 3, 2) members' intervals in the group frame
    bounds: np.ndarray  # (2, 3) world axis-aligned bounds of the members, to skip far pairs


def _bounds(o: Obstacle) -> np.ndarray:
    xy = plan_corners(o)
    z0, z1 = o.center[2] - o.size[2] / 2, o.center[2] + o.size[2] / 2
    return np.array([[*xy.min(0), z0], [*xy.max(0), z1]])


def _mergeable(g: _Group, h: _Group, tol: float) -> bool:
    tol += 1e-9  # lengths read from a model carry rounding noise
    iv = np.concatenate([g.iv, h.iv])
    lo_spread = iv[:, :, 0].max(0) - iv[:, :, 0].min(0)
    hi_spread = iv[:, :, 1].max(0) - iv[:, :, 1].min(0)
    for axis in range(3):
        others = [b for b in range(3) if b != axis]
        if np.any(lo_spread[others] > tol) or np.any(hi_spread[others] > tol):
            continue
        spans = iv[np.argsort(iv[:, axis, 0]), axis]
        reach = spans[0, 1]
        for lo, hi in spans[1:]:
            if lo > reach + tol:
                break
            reach = max(reach, hi)
        else:
            return True
    return False


def merge_obstacles(obstacles: list[Obstacle], tolerance: float) -> list[Obstacle]:
    """Merge boxes of one kind, class and storey where nothing is lost beyond ``tolerance``.

    Boxes (or merged groups) merge when they share a yaw, on two axes every member's ends agree
    within ``tolerance``, and along the third their extents chain with gaps of at most
    ``tolerance``. The merged box is the group's enclosing box: it covers every member (clearance
    is never overstated), and each of its points lies within ``tolerance``, along every axis, of
    some member. ``tolerance <= 0`` merges nothing. A merged obstacle keeps the first member's
    id, name and GlobalId with ``+N``, and every member's GlobalId in ``global_id``.
    """
    if tolerance <= 0:
        return list(obstacles)
    buckets: dict[tuple, list[_Group]] = {}
    for o in obstacles:
        key = (o.kind, o.ifc_class, o.storey)
        group = _Group([o], o.yaw, _local_intervals(o, o.yaw)[None], _bounds(o))
        buckets.setdefault(key, []).append(group)
    out: list[Obstacle] = []
    for groups in buckets.values():
        merged = True
        while merged:
            merged = False
            i = 0
            while i < len(groups):
                g = groups[i]
                bounds = np.stack([h.bounds for h in groups])  # (n, 2, 3)
                near = np.all(bounds[:, 0] <= g.bounds[1] + tolerance + 1e-9, axis=1)
                near &= np.all(bounds[:, 1] >= g.bounds[0] - tolerance - 1e-9, axis=1)
                near[: i + 1] = False
                grown = False
                for j in np.flatnonzero(near)[::-1]:
                    g, h = groups[i], groups[j]
                    if not _same_yaw(g.yaw, h.yaw):
                        continue
                    h_iv = np.stack([_local_intervals(o, g.yaw) for o in h.members])
                    if _mergeable(g, _Group(h.members, g.yaw, h_iv, h.bounds), tolerance):
                        groups[i] = _Group(
                            g.members + h.members,
                            g.yaw,
                            np.concatenate([g.iv, h_iv]),
                            np.stack(
                                [
                                    np.minimum(g.bounds[0], h.bounds[0]),
                                    np.maximum(g.bounds[1], h.bounds[1]),
                                ]
                            ),
                        )
                        del groups[j]
                        grown = merged = True
                if not grown:
                    i += 1
        out += [_group_obstacle(g) for g in groups]
    return out


def _group_obstacle(g: _Group) -> Obstacle:
    first = g.members[0]
    if len(g.members) == 1:
        return first
    lo, hi = g.iv[:, :, 0].min(0), g.iv[:, :, 1].max(0)
    mid, size = (lo + hi) / 2, hi - lo
    c, s = math.cos(g.yaw), math.sin(g.yaw)
    more = f"+{len(g.members) - 1}"
    gids = [m.global_id for m in g.members if m.global_id]
    return replace(
        first,
        id=f"{first.id}{more}",
        center=(float(mid[0] * c - mid[1] * s), float(mid[0] * s + mid[1] * c), float(mid[2])),
        size=tuple(float(x) for x in size),
        yaw=g.yaw,
        name=f"{first.name or first.id} ({more} merged)",
        global_id=" ".join(gids) if gids else None,
    )


# SITE


@dataclass(frozen=True)
class ImportResult:
    """A site built from an IFC model, with what the import did (for the command's report)."""

    site: Site
    model: IfcModel
    boxes: int
    """obstacle boxes before merging"""
    left_out: int
    """elements left out by the construction state"""
    cranes_placed: str | None
    """how the cranes were placed automatically (None if they came from a file)"""


def _resolve_storey(model: IfcModel, text: str) -> int:
    for s in model.storeys:
        if s.name == text:
            return s.number
    try:
        number = int(text)
    except ValueError:
        number = None
    if number is not None and any(s.number == number for s in model.storeys):
        return number
    known = ", ".join(f"{s.number} {s.name!r}" for s in model.storeys) or "none"
    raise LiftpathError(f"{model.path}: --built-up-to {text!r}: no such storey (storeys: {known})")


def _construction_state(
    model: IfcModel, built_up_to: str | None
) -> tuple[list[ElementBox], list[ElementBox], int]:
    """Obstacle elements, module elements to lift, and the count left out.

    Storeys up to ``built_up_to`` stand, modules on them included; the next storey is the work
    front: its selected modules are the lifts and its other elements stand; storeys above it are
    not built yet. Elements on no storey always stand (modules among them are lifts).
    """
    modules = [e for e in model.elements if e.module]
    if built_up_to is not None:
        built = _resolve_storey(model, built_up_to)
    else:
        storeys = [e.storey for e in modules if e.storey is not None]
        built = min(storeys) - 1 if storeys else math.inf
    front = built + 1
    standing, lifts, left_out = [], [], 0
    for e in model.elements:
        if e.storey is None or e.storey == front:
            (lifts if e.module else standing).append(e)
        elif e.storey <= built:
            standing.append(e)
        else:
            left_out += 1
    return standing, lifts, left_out


def _obstacle(e: ElementBox, used: set[str]) -> Obstacle:
    oid = str(e.props.get("Id") or e.global_id)
    if oid in used:
        oid = e.global_id
    used.add(oid)
    return Obstacle(
        id=oid,
        kind=str(e.props.get("Kind") or ("module" if e.module else "building")),
        center=e.center,
        size=e.size,
        yaw=e.yaw,
        storey=e.storey,
        name=e.name,
        ifc_class=e.ifc_class,
        global_id=e.global_id,
    )


def module_pose(e: ElementBox) -> tuple[Vec3, Pose]:
    """A module element's (length, width, height) and place pose (bottom centre, long axis)."""
    sx, sy, sz = e.size
    yaw = e.yaw if sx >= sy else e.yaw + math.pi / 2
    size = (max(sx, sy), min(sx, sy), sz)
    x, y, z = e.center
    return size, Pose(position=(x, y, z - sz / 2), yaw=yaw)


def site_from_ifc(
    path: str | os.PathLike[str],
    options: ImportOptions | None = None,
    cranes_file: str | os.PathLike[str] | None = None,
) -> ImportResult:
    """Import an IFC model as a validated site; cranes from ``cranes_file`` or placed here.

    Example::

        result = site_from_ifc("AC20-FZK-Haus.ifc")
        print(result.cranes_placed)
    """
    from liftpath.site import cranes_auto
    from liftpath.site.validate import validate_site

    options = options or ImportOptions()
    model = read_ifc(path, options)
    standing, lift_elements, left_out = _construction_state(model, options.built_up_to)
    used: set[str] = set()
    boxes = [_obstacle(e, used) for e in standing]
    obstacles = merge_obstacles(boxes, options.merge_tolerance)
    lifts = [(e, *module_pose(e)) for e in lift_elements]
    masses = [_module_mass(e, size, options.module_density) for e, size, _ in lifts]
    building = [e for e in standing + lift_elements if e.in_building] or standing + lift_elements
    if not building:
        raise LiftpathError(f"{model.path}: no elements stand in the chosen construction state")
    if cranes_file is None:
        placement = cranes_auto.place_cranes(
            footprint=_footprint_points(building),
            top_z=max(o.center[2] + o.size[2] / 2 for o in obstacles) if obstacles else 0.0,
            load_height=max((size[2] for _, size, _ in lifts), default=3.0),
            load_length=max((size[0] for _, size, _ in lifts), default=8.0),
            load_width=max((size[1] for _, size, _ in lifts), default=3.6),
            heaviest_kg=max(masses, default=0.0),
        )
        cranes, bays, placed = placement.cranes, placement.truck_bays, placement.description
    else:
        cranes, bays = cranes_auto.load_cranes_file(cranes_file, _footprint_points(building))
        placed = None
    modules = []
    for (e, size, place), mass_kg in zip(lifts, masses, strict=True):
        crane = _assign_crane(model.path, e, cranes, bays, size, place, mass_kg)
        modules.append(
            Module(
                id=str(e.props.get("Id") or e.global_id),
                size=size,
                mass=mass_kg,
                pick=Pose(position=bays[crane.id], yaw=0.0),
                place=place,
                crane=crane.id,
                storey=e.storey if e.storey is not None else 0,
            )
        )
    ids = {o.id for o in obstacles}
    trucks = [t for t in cranes_auto.truck_obstacles(bays) if t.id not in ids] if modules else []
    site = Site(
        name=f"{model.project or model.path.stem} (from {model.path.name})",
        cranes=tuple(cranes),
        obstacles=tuple(obstacles + trucks),
        modules=tuple(modules),
    )
    try:
        validate_site(site)
    except SiteError as e:
        raise SiteError(f"{model.path}: the imported site is not consistent: {e}") from None
    return ImportResult(site, model, len(boxes), left_out, placed)


def _module_mass(e: ElementBox, size: Vec3, density: float) -> float:
    """[kg] from ``Liftpath.MassT`` [t] if the model states it, else box volume x density."""
    mass = e.props.get("MassT")
    return float(mass) * 1000.0 if mass else density * math.prod(size)


def plan_corners(box: ElementBox | Obstacle) -> np.ndarray:
    """The four plan corners (4, 2) of a box with a centre, full sizes and a yaw."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    half = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * np.array(box.size[:2]) / 2
    return np.array(box.center[:2]) + half @ np.array([[c, s], [-s, c]])


def _footprint_points(elements: list[ElementBox]) -> np.ndarray:
    """Plan corners (4n, 2) of the elements' boxes."""
    return np.concatenate([plan_corners(e) for e in elements])


def _assign_crane(
    path: Path,
    e: ElementBox,
    cranes: list[Crane],
    bays: dict[str, Vec3],
    size: Vec3,
    place: Pose,
    mass_kg: float,
) -> Crane:
    """The crane named by ``Liftpath.Crane`` if it can make the lift, else the nearest that can."""
    from liftpath.errors import UnreachableError
    from liftpath.site.reach import hook_point_for, inverse_kinematics

    named = e.props.get("Crane")
    order = sorted(cranes, key=lambda c: (c.id != named, math.dist(c.base, place.position[:2])))
    best, why = None, []
    for crane in order:
        probe = Module("probe", size, mass_kg, Pose(bays[crane.id]), place, crane.id, 0)
        try:
            for pose in (probe.pick, probe.place):
                _, radius, _ = inverse_kinematics(crane, hook_point_for(crane, probe, pose))
                if crane.capacity_kg(radius) < mass_kg:
                    raise UnreachableError(
                        f"{crane.id} rates {crane.capacity_kg(radius) / 1000:.1f} t at "
                        f"{radius:.1f} m"
                    )
        except UnreachableError as err:
            why.append(str(err))
            continue
        best = crane
        break
    if best is None:
        raise LiftpathError(
            f"{path}: module {e.props.get('Id') or e.global_id} ({mass_kg / 1000:.1f} t): no crane "
            "can lift it: " + "; ".join(why)
        )
    return best


# WORKER (runs in the child process; imports IfcOpenShell)


def _root_class(schema: str) -> str:
    return "IfcBuiltElement" if schema.startswith("IFC4X3") else "IfcBuildingElement"


def _by_classes(model: Any, classes: list[str], option: str) -> set:
    out: set = set()
    for name in classes:
        try:
            out.update(model.by_type(name))
        except RuntimeError:
            raise LiftpathError(f"{option} {name}: not an IFC class of {model.schema}") from None
    return out


def _length_unit(model: Any) -> tuple[str, float]:
    import ifcopenshell.util.unit as unit_util

    units = [
        u
        for a in model.by_type("IfcUnitAssignment")
        for u in a.Units
        if u.is_a("IfcNamedUnit") and u.UnitType == "LENGTHUNIT"
    ]
    if not units:
        raise LiftpathError(
            "the model has no length unit (no IfcUnitAssignment with a LENGTHUNIT): liftpath "
            "does not guess units"
        )
    u = units[0]
    name = (u.Prefix or "") + u.Name if u.is_a("IfcSIUnit") else str(u.Name)
    return name.lower(), float(unit_util.calculate_unit_scale(model))


def _storeys(model: Any, scale: float) -> tuple[list[dict], dict[int, int]]:
    import ifcopenshell.util.placement as placement

    rows = []
    for s in model.by_type("IfcBuildingStorey"):
        if s.Elevation is not None:
            z = float(s.Elevation) * scale
        elif s.ObjectPlacement is not None:
            z = float(placement.get_local_placement(s.ObjectPlacement)[2, 3]) * scale
        else:
            z = 0.0
        rows.append((z, s.Name or s.LongName or s.GlobalId, s))
    rows.sort(key=lambda r: (r[0], r[1]))
    if not rows:
        return [], {}
    ground = min(range(len(rows)), key=lambda i: (round(abs(rows[i][0]), 6), -rows[i][0]))
    out, numbers = [], {}
    for i, (z, name, s) in enumerate(rows):
        number = i - ground + 1
        out.append({"number": number, "name": name, "elevation": z, "global_id": s.GlobalId})
        numbers[s.id()] = number
    return out, numbers


def _is_module(element: Any, request: dict) -> bool:
    import ifcopenshell.util.element as element_util

    if element.GlobalId in request["module_ids"]:
        return True
    if any(element.is_a(c) for c in request["module_classes"]):
        return True
    for selector in request["module_properties"]:
        key, has_value, wanted = selector.partition("=")
        pset, _, prop = key.partition(".")
        value = element_util.get_pset(element, pset, prop)
        if has_value and str(value).lower() == wanted.lower():
            return True
        if not has_value and value not in (None, False, "", 0):
            return True
    return False


def _parts(element: Any) -> list:
    """Every part of an aggregate, parts of parts included."""
    import ifcopenshell.util.element as element_util

    out, stack = [], list(element_util.get_parts(element))
    while stack:
        part = stack.pop()
        out.append(part)
        stack += element_util.get_parts(part)
    return out


def _record(element: Any, verts: np.ndarray, numbers: dict[int, int], request: dict) -> dict:
    """An element and its mesh (n, 3) as the worker's plain data."""
    import ifcopenshell.util.element as element_util

    center, size, yaw = box_from_vertices(verts)
    storey = element_util.get_container(element, ifc_class="IfcBuildingStorey")
    building = element_util.get_container(element, ifc_class="IfcBuilding")
    props = dict(element_util.get_pset(element, LIFTPATH_PSET) or {})
    props.pop("id", None)
    return {
        "global_id": element.GlobalId,
        "ifc_class": element.is_a(),
        "name": element.Name,
        "storey": numbers.get(storey.id()) if storey is not None else None,
        "in_building": building is not None,
        "center": center,
        "size": size,
        "yaw": yaw,
        "module": _is_module(element, request),
        "props": props,
    }


def extract(request: dict) -> dict:
    """The worker's job: read the model, return its storeys and element boxes as plain data."""
    import ifcopenshell
    import ifcopenshell.geom

    for selector in request["module_properties"]:
        if "." not in selector.partition("=")[0]:
            raise LiftpathError(f"--module-property {selector!r}: expected PSET.PROP[=VALUE]")
    ifcopenshell.ifcopenshell_wrapper.turn_on_detailed_logging()
    root = ifcopenshell.logger_or_root(None)
    try:
        model = ifcopenshell.open(request["path"])
    except (ifcopenshell.Error, OSError, RuntimeError) as e:
        raise LiftpathError(f"not a readable IFC model: {e}") from None
    if (
        root is not None
        and root.max_severity() >= ifcopenshell.ifcopenshell_wrapper.logger.LOG_ERROR
    ):
        return {"error": "malformed IFC: the parser reported errors", "parser_errors": True}
    if model.schema not in SCHEMAS:
        raise LiftpathError(f"schema {model.schema}: liftpath reads {', '.join(SCHEMAS)}")
    unit_name, scale = _length_unit(model)
    storeys, numbers = _storeys(model, scale)
    chosen = _by_classes(model, request["classes"] or [_root_class(model.schema)], "--classes")
    chosen -= _by_classes(model, request["exclude_classes"], "--exclude-classes")
    chosen |= _by_classes(model, request["module_classes"], "--module-class")
    for gid in request["module_ids"]:
        try:
            chosen.add(model.by_guid(gid))
        except RuntimeError:
            raise LiftpathError(f"--module-id {gid}: no element with this GlobalId") from None
    # a module modelled as an assembly without a body of its own is the box of its parts
    owner: dict[int, Any] = {}
    for assembly in (e for e in chosen if e.Representation is None and _is_module(e, request)):
        for part in _parts(assembly):
            if part.Representation is not None:
                owner[part.id()] = assembly
    shaped = {e for e in chosen if e.Representation is not None and e.id() not in owner}
    selected = len(shaped) + len({a.id() for a in owner.values()})
    products = sorted(shaped | {model.by_id(i) for i in owner}, key=lambda e: e.id())
    if not products:
        raise LiftpathError("no elements of the selected classes have geometry")
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    settings.set("disable-opening-subtractions", True)  # openings never widen a box
    iterator = ifcopenshell.geom.iterator(settings, model, request["jobs"], include=products)
    elements, lo, hi = [], np.full(3, np.inf), np.full(3, -np.inf)
    assembled: dict[int, list[np.ndarray]] = {}
    if iterator.initialize():
        while True:
            shape = iterator.get()
            verts = np.asarray(shape.geometry.verts, float).reshape(-1, 3)
            if len(verts) and np.all(np.isfinite(verts)):
                lo, hi = np.minimum(lo, verts.min(0)), np.maximum(hi, verts.max(0))
                if shape.id in owner:
                    assembled.setdefault(owner[shape.id].id(), []).append(verts)
                else:
                    elements.append(_record(model.by_id(shape.id), verts, numbers, request))
            if not iterator.next():
                break
    for assembly_id, parts in sorted(assembled.items()):
        elements.append(_record(model.by_id(assembly_id), np.concatenate(parts), numbers, request))
    if elements:
        _check_extent(lo, hi, unit_name)
    return {
        "schema": model.schema,
        "length_unit": unit_name,
        "unit_scale": scale,
        "project": next((p.Name for p in model.by_type("IfcProject")), None),
        "storeys": storeys,
        "elements": elements,
        "selected": selected,
        "without_geometry": selected - len(elements),
    }


def _check_extent(lo: np.ndarray, hi: np.ndarray, unit: str) -> None:
    extent = float((hi - lo).max())
    offset = float(np.abs(np.concatenate([lo, hi])).max())
    if extent > MAX_EXTENT_M:
        raise LiftpathError(
            f"the model is {extent / 1000:.1f} km across (length unit {unit}): absurd for a "
            "building site; check the model's units"
        )
    if extent < MIN_EXTENT_M:
        raise LiftpathError(
            f"the model is only {extent * 1000:.1f} mm across (length unit {unit}): absurd for "
            "a building site; check the model's units"
        )
    if offset > MAX_OFFSET_M:
        raise LiftpathError(
            f"the model lies {offset / 1000:.1f} km from its origin (length unit {unit}); move "
            "it near the origin (liftpath works in site coordinates)"
        )


def _worker_main(argv: list[str]) -> int:
    request_file, result_file = (Path(a) for a in argv)
    request = json.loads(request_file.read_text())
    try:
        result = extract(request)
    except LiftpathError as e:
        result = {"error": str(e)}
    result_file.write_text(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(_worker_main(sys.argv[1:]))
