"""Two tower cranes for a building: placed automatically, or read from a cranes file.

The placement rule (``place_cranes``), in the frame of the building's smallest enclosing
rectangle in plan (u along its long side, length L; v across, width W):

- TC1 stands at (-L/4, -(W/2 + s)) and TC2 at (+L/4, +(W/2 + s)): opposite long sides, at the
  quarter points, mast axes ``s`` (4 m, more if the building is too small for two cranes) off the
  footprint. Each crane's truck bay (module pick point) is behind its mast, away from the
  building: 7 m, or more where the longest module would otherwise hang within the clearance
  (0.6 m) plus 1 m of the mast.
- TC1's jib reaches the half u <= 0 and its truck bay, but never so far that it, or the largest
  module hanging at its end stop, passes within the crane separation (2 m) plus 0.5 m of TC2's
  mast. TC2's jib reaches its own half, everything TC1
  does not, and its truck bay. Jibs are whole metres, at least 15 m; the trolley runs 2.5 m out
  to 1 m short of the jib's end; counter-jibs are 0.3 of the jib. Together they reach every point
  of the footprint (checked on a 1 m grid).
- Heights, staggered by the clearance code: TC1's jib chord stands the clearance (0.6 m), the
  tallest module, the rigging (2 m), the raised hook (3 m) and 1 m of margin above the building's
  top, so a module on the raised hook clears the building. TC2's lowest slewing part (its raised
  hook, 3 m below its chord) is the crane separation (2 m) plus 1 m above TC1's top (its chord
  plus the 2 m jib truss): TC2 stands 8 m above TC1, as in the case study.
- Each crane starts slewed toward the building's centre, trolley at 10 m, hook raised (3 m).
- Drives and load charts are the case study's (0.8 rpm, 60 m/min trolley and hoist, 0.02 rad/s²,
  0.3 m/s²), the charts' radii scaled to each jib and, where the heaviest module outweighs the
  chart's tip load, every load scaled up so the tip carries it with 10 % to spare.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from liftpath.errors import LiftpathError, SiteError
from liftpath.site.model import Crane, CraneGeometry, Obstacle, Rules, Vec3

SETBACK_M = 4.0
TRUCK_OFFSET_M = 7.0
TRUCK_DECK_M = 1.5
JIB_MIN_M = 15.0
HOOK_MIN_M = 3.0
MARGIN_M = 1.0
COUNTER_JIB_RATIO = 0.3
CHART_TC1 = ((18, 40), (22, 32.7), (26, 27.7), (30, 24), (34, 21.2), (38, 18.9), (42, 17.1))
"""the case study's TC1 chart (radius m, t) for its 42 m jib"""
CHART_TC2 = ((20, 40), (25, 36), (30, 30), (35, 25.7), (40, 22.5), (45, 20), (50, 18))
"""the case study's TC2 chart (radius m, t) for its 50 m jib"""


@dataclass(frozen=True)
class Placement:
    """Cranes placed for a building, their truck bays and a sentence saying where."""

    cranes: list[Crane]
    truck_bays: dict[str, Vec3]
    description: str


def make_crane(
    cid: str,
    base: tuple[float, float],
    jib_height: float,
    jib_length: float,
    chart: tuple[tuple[float, float], ...],
    toward: tuple[float, float],
    heaviest_kg: float = 0.0,
) -> Crane:
    """A crane with the case study's drives, its load chart's radii scaled to ``jib_length``
    and its loads scaled up, if need be, so the tip carries ``heaviest_kg`` with 10 % to spare."""
    scale = jib_length / chart[-1][0]
    boost = max(1.0, 1.1 * heaviest_kg / (chart[-1][1] * 1000.0))
    r_max = jib_length - 1.0
    return Crane(
        id=cid,
        base=base,
        jib_height=jib_height,
        jib_length=jib_length,
        counter_jib_length=float(round(COUNTER_JIB_RATIO * jib_length)),
        trolley_range=(2.5, r_max),
        hook_range=(HOOK_MIN_M, jib_height - 1.0),
        max_speed=(0.8 * 2 * math.pi / 60, 1.0, 1.0),
        max_accel=(0.02, 0.3, 0.3),
        load_chart=tuple((round(r * scale, 3), round(t * boost, 3) * 1000.0) for r, t in chart),
        start=(
            math.atan2(toward[1] - base[1], toward[0] - base[0]),
            min(max(10.0, 2.5), r_max),
            HOOK_MIN_M,
        ),
    )


def _frame(footprint: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    from liftpath.site.footprint import min_area_rectangle

    (cx, cy), (su, sv), yaw = min_area_rectangle(footprint)
    if sv > su:
        su, sv, yaw = sv, su, yaw + math.pi / 2
    return np.array([cx, cy]), su, sv, yaw


def place_cranes(
    footprint: np.ndarray,
    top_z: float,
    load_height: float = 3.0,
    load_length: float = 8.0,
    load_width: float = 3.6,
    heaviest_kg: float = 0.0,
    rules: Rules | None = None,
) -> Placement:
    """Place two cranes for a building whose plan points are ``footprint`` (n, 2).

    Example::

        placement = place_cranes(np.array([[0, 0], [30, 0], [30, 12], [0, 12]]), top_z=20.0)
        print(placement.description)
    """
    rules = rules or Rules()
    geometry = CraneGeometry()
    center, length, width, yaw = _frame(np.asarray(footprint, float))
    axes = np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]])

    def world(u: float, v: float) -> np.ndarray:
        return center + u * axes[0] + v * axes[1]

    nu, nv = max(2, math.ceil(length) + 1), max(2, math.ceil(width) + 1)
    gu, gv = np.meshgrid(
        np.linspace(-length / 2, length / 2, nu), np.linspace(-width / 2, width / 2, nv)
    )
    grid_local = np.stack([gu.ravel(), gv.ravel()], -1)
    grid = center + grid_local @ axes
    z1 = (
        math.ceil(
            100
            * (
                top_z
                + rules.min_clearance_m
                + load_height
                + geometry.rigging_height
                + HOOK_MIN_M
                + MARGIN_M
            )
        )
        / 100
    )
    drop = max(geometry.trolley_height, geometry.counterweight_drop, HOOK_MIN_M)
    z2 = z1 + geometry.jib_depth + drop + rules.min_crane_separation_m + MARGIN_M
    offset = max(
        TRUCK_OFFSET_M, load_length / 2 + geometry.mast_width / 2 + rules.min_clearance_m + 1.0
    )
    # how far a load on TC1's trolley at its end stop reaches beyond TC1's jib
    overhang = max(0.0, math.hypot(load_length / 2 - 1.0, load_width / 2))
    for setback in np.arange(SETBACK_M, SETBACK_M + 40.0, 1.0):
        b1, b2 = world(-length / 4, -(width / 2 + setback)), world(length / 4, width / 2 + setback)
        bay1 = world(-length / 4, -(width / 2 + setback + offset))
        bay2 = world(length / 4, width / 2 + setback + offset)
        r1 = np.linalg.norm(grid - b1, axis=1)
        r2 = np.linalg.norm(grid - b2, axis=1)
        need1 = max(float(r1[grid_local[:, 0] <= 1e-9].max()), offset) + 1.0
        cap1 = (
            float(np.linalg.norm(b2 - b1))
            - geometry.mast_width / math.sqrt(2)
            - rules.min_crane_separation_m
            - 0.5
            - overhang
        )
        jib1 = float(min(math.ceil(need1), math.floor(cap1)))
        if jib1 < JIB_MIN_M:
            continue
        uncovered = r1 > jib1 - 1.0
        own = grid_local[:, 0] >= -1e-9
        need2 = max(float(r2[uncovered | own].max()), offset) + 1.0
        jib2 = float(max(math.ceil(need2), JIB_MIN_M))
        break
    else:  # pragma: no cover - the setback grows until the cranes fit
        raise LiftpathError("cannot place two cranes for this building")
    mid = (float(center[0]), float(center[1]))
    cranes = [
        make_crane("TC1", _xy(b1), z1, jib1, CHART_TC1, mid, heaviest_kg),
        make_crane("TC2", _xy(b2), z2, jib2, CHART_TC2, mid, heaviest_kg),
    ]
    bays = {"TC1": (*_xy(bay1), TRUCK_DECK_M), "TC2": (*_xy(bay2), TRUCK_DECK_M)}
    description = "; ".join(
        f"{c.id} at ({c.base[0]:.1f}, {c.base[1]:.1f}), jib {c.jib_length:g} m at "
        f"{c.jib_height:.2f} m, truck bay ({bays[c.id][0]:.1f}, {bays[c.id][1]:.1f})"
        for c in cranes
    )
    description += (
        f" (opposite long sides of the {length:.1f} x {width:.1f} m footprint, {setback:g} m off "
        f"it; TC2 {z2 - z1:g} m above TC1)"
    )
    boost = cranes[0].load_chart[-1][1] / (CHART_TC1[-1][1] * 1000.0)
    if boost > 1.0 + 1e-9:
        heaviest_t = heaviest_kg / 1000
        description += (
            f"; load charts scaled x{boost:.2f} for the heaviest module ({heaviest_t:.1f} t)"
        )
    return Placement(cranes, bays, description)


def _xy(p: np.ndarray) -> tuple[float, float]:
    return (round(float(p[0]), 3), round(float(p[1]), 3))


def load_cranes_file(
    path: str | os.PathLike[str], footprint: np.ndarray
) -> tuple[list[Crane], dict[str, Vec3]]:
    """Cranes (``cranes``: site-file crane entries) and optional ``truck_bays`` from a file.

    ``truck_bays`` maps a crane id to [x, y] or [x, y, deck z]; a crane without one gets a bay
    7 m behind its mast, away from the building's centre, with a 1.5 m deck. A whole site file
    works too: its cranes, and as each crane's truck bay the pick point of its first module.
    """
    from liftpath.site.io import parse_text, site_from_dict
    from liftpath.site.schema import FORMAT

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise SiteError(f"{path}: cannot read: {getattr(e, 'strerror', None) or e}") from None
    try:
        data = parse_text(text, path.suffix.lower())
        if not isinstance(data, dict) or "cranes" not in data:
            raise SiteError("cranes: missing (expected a mapping with a cranes list)")
        if "format" in data:  # a whole site file: its cranes, and its modules' pick points
            site = site_from_dict(data)
            given = {}
            for m in site.modules:
                given.setdefault(m.crane, list(m.pick.position))
        else:
            unknown = sorted(set(data) - {"cranes", "truck_bays"})
            if unknown:
                raise SiteError(f"{unknown[0]}: unknown field")
            site = site_from_dict({"format": FORMAT, "name": str(path), "cranes": data["cranes"]})
            given = data.get("truck_bays") or {}
        if not isinstance(given, dict):
            raise SiteError("truck_bays: must be a mapping of crane id to [x, y] or [x, y, z]")
        center = np.asarray(footprint, float).mean(0)
        bays: dict[str, Vec3] = {}
        for crane in site.cranes:
            bay = given.get(crane.id)
            if bay is None:
                base = np.asarray(crane.base, float)
                away = base - center
                away = away / (np.linalg.norm(away) or 1.0)
                x, y = base + TRUCK_OFFSET_M * away
                bays[crane.id] = (float(x), float(y), TRUCK_DECK_M)
            elif (
                isinstance(bay, list)
                and len(bay) in (2, 3)
                and all(isinstance(v, int | float) and math.isfinite(v) for v in bay)
            ):
                bays[crane.id] = (
                    float(bay[0]),
                    float(bay[1]),
                    float(bay[2] if len(bay) == 3 else TRUCK_DECK_M),
                )
            else:
                raise SiteError(f"truck_bays.{crane.id}: expected [x, y] or [x, y, z] in metres")
        extra = sorted(set(given) - set(bays))
        if extra:
            raise SiteError(f"truck_bays.{extra[0]}: unknown crane")
    except SiteError as e:
        raise SiteError(f"{path}: {e}") from None
    return list(site.cranes), bays


def truck_obstacles(bays: dict[str, Vec3]) -> list[Obstacle]:
    """A module trailer under each truck bay (13.6 m x 2.5 m, deck at the bay's height)."""
    return [
        Obstacle(
            id=f"TRUCK-{cid}",
            kind="truck",
            center=(x, y, z / 2),
            size=(13.6, 2.5, z),
            name=f"module trailer, {cid} truck bay",
        )
        for cid, (x, y, z) in bays.items()
        if z > 0
    ]
