"""Physical checks of a Site: what a schema cannot see.

Each check raises ``SiteError`` with the field (in file terms) and what is wrong: duplicate ids,
unknown crane or module references, ranges that contradict the crane, pick or place points the jib
cannot reach, loads heavier than the load chart allows at the radius they must reach, and two
cranes whose overlapping workspaces are not staggered as the code requires.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter

from liftpath.errors import SiteError, UnreachableError
from liftpath.site.model import Crane, Site
from liftpath.site.reach import hook_point_for, inverse_kinematics


def validate_site(site: Site) -> Site:
    """Return ``site`` unchanged if it is physically consistent; raise ``SiteError`` if not."""
    _check_unique("cranes", [c.id for c in site.cranes])
    _check_unique("obstacles", [o.id for o in site.obstacles])
    _check_unique("modules", [m.id for m in site.modules])
    for i, crane in enumerate(site.cranes):
        _check_crane(f"cranes[{i}]", crane)
    _check_modules(site)
    _check_current_lifts(site)
    _check_crane_pairs(site)
    return site


def _check_unique(field: str, ids: list[str]) -> None:
    for value, count in Counter(ids).items():
        if count > 1:
            index = [i for i, v in enumerate(ids) if v == value][1]
            raise SiteError(f"{field}[{index}].id: duplicate id {value!r}")


def _finite_positive(where: str, value: float) -> None:
    if not math.isfinite(value):
        raise SiteError(f"{where}: not a finite number ({value})")
    if value <= 0:
        raise SiteError(f"{where}: must be > 0 (got {value})")


def _check_crane(where: str, c: Crane) -> None:
    for name in ("jib_height", "jib_length", "counter_jib_length"):
        _finite_positive(f"{where}.{name}", getattr(c, name))
    for name, value in vars(c.geometry).items():
        if not math.isfinite(value) or value < 0:
            raise SiteError(f"{where}.geometry.{name}: must be a finite number >= 0 (got {value})")
    r_min, r_max = c.trolley_range
    if not 0 <= r_min < r_max <= c.jib_length:
        raise SiteError(
            f"{where}.trolley_range: must satisfy 0 <= min < max <= jib_length "
            f"({c.jib_length:g} m), got [{r_min:g}, {r_max:g}]"
        )
    h_min, h_max = c.hook_range
    least = c.geometry.trolley_height + c.geometry.hook_block_height
    if not least <= h_min < h_max <= c.jib_height:
        raise SiteError(
            f"{where}.hook_range: must satisfy trolley + hook block height ({least:g} m) <= min "
            f"< max <= jib_height ({c.jib_height:g} m), got [{h_min:g}, {h_max:g}]"
        )
    radii = [r for r, _ in c.load_chart]
    if any(b <= a for a, b in itertools.pairwise(radii)):
        raise SiteError(f"{where}.load_chart: radii must increase, got {radii}")
    _, r, h = c.start
    if not (r_min <= r <= r_max and h_min <= h <= h_max):
        raise SiteError(f"{where}.start: trolley {r:g} m or hook {h:g} m is outside the ranges")


def _check_modules(site: Site) -> None:
    cranes = {c.id: c for c in site.cranes}
    for i, m in enumerate(site.modules):
        if m.crane not in cranes:
            raise SiteError(f"modules[{i}].crane: unknown crane {m.crane!r}")
        crane = cranes[m.crane]
        for pose_name in ("pick", "place"):
            pose = getattr(m, pose_name)
            try:
                _, radius, _ = inverse_kinematics(crane, hook_point_for(crane, m, pose))
            except UnreachableError as e:
                raise SiteError(f"modules[{i}].{pose_name}: {e}") from None
            rated = crane.capacity_kg(radius)
            if m.mass > rated:
                raise SiteError(
                    f"modules[{i}].mass_t: {m.mass / 1000:g} t exceeds crane {crane.id}'s load "
                    f"chart at the {pose_name} radius {radius:.1f} m ({rated / 1000:.1f} t)"
                )


def _check_current_lifts(site: Site) -> None:
    modules = {m.id: m for m in site.modules}
    busy: dict[str, str] = {}
    for i, module_id in enumerate(site.current_lifts):
        if module_id not in modules:
            raise SiteError(f"current_lifts[{i}]: unknown module {module_id!r}")
        crane = modules[module_id].crane
        if crane in busy:
            raise SiteError(
                f"current_lifts[{i}]: crane {crane} already lifts module {busy[crane]!r}"
            )
        busy[crane] = module_id


def _check_crane_pairs(site: Site) -> None:
    """Overlapping cranes must be staggered, and the lower jib must pass clear of the other mast."""
    separation = site.rules.min_crane_separation_m
    for i, a in enumerate(site.cranes):
        for j, b in enumerate(site.cranes[i + 1 :], start=i + 1):
            distance = math.dist(a.base, b.base)
            if distance >= max(a.jib_length, a.counter_jib_length) + max(
                b.jib_length, b.counter_jib_length
            ):
                continue  # workspaces do not overlap
            (lo, lo_i), (hi, hi_i) = sorted(((a, i), (b, j)), key=lambda t: t[0].jib_height)
            stagger = hi.bottom_of_slewing_part_z - lo.top_z
            if stagger < separation:
                raise SiteError(
                    f"cranes[{hi_i}].jib_height: crane {hi.id}'s lowest slewing part is "
                    f"{stagger:.2f} m above crane {lo.id}'s top; the rule needs {separation:g} m"
                )
            reach = max(lo.jib_length, lo.counter_jib_length)
            mast_gap = distance - hi.geometry.mast_width / math.sqrt(2) - reach
            if mast_gap < separation:
                raise SiteError(
                    f"cranes[{lo_i}].jib_length: crane {lo.id}'s jib passes {mast_gap:.2f} m from "
                    f"crane {hi.id}'s mast; the rule needs {separation:g} m"
                )
