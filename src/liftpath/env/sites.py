"""Random sites: case-study-like towers with other footprints, storeys and crane layouts.

A policy trained on one site learns that site. ``random_site(seed)`` draws, within realistic
ranges, the storey in progress (3-15), which slots of it are already set (always the two beside
the core, which stands above the work front, as on a real job), how many module slots
each wing keeps (5-8 of 8: the footprint), where each crane stands (±4 m), how high its jib is
(TC1 up to 4 m higher, TC2 up to 3 m more above it) and how long (TC2 ±4 m, TC1 shorter when its
jib would pass the other mast), and finally turns and moves the whole site (any heading, ±20 m).
Every candidate is validated like a site file (reach, load chart, crane stagger) and redrawn if
it fails. Compile each with ``liftpath.env.make(site=random_site(k), ...)``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from liftpath.errors import SiteError
from liftpath.site import casestudy as cs
from liftpath.site.model import Crane, Obstacle, Pose, Site
from liftpath.site.validate import validate_site


def _slot_of(object_id: str) -> int | None:
    """The slot number of a module id like ``M07-N04`` (None for other ids)."""
    if object_id.startswith("M") and "-" in object_id:
        return int(object_id.split("-")[1][1:])
    return None


def _trim(site: Site, storey: int, keep: set[int]) -> Site:
    """Keep the module slots in ``keep``: modules, lifts and the merged storeys below."""
    length, width, height = cs.MODULE_SIZE
    obstacles = [o for o in site.obstacles if not o.id.startswith("B01-")]
    obstacles = [o for o in obstacles if o.kind != "module" or _slot_of(o.id) in keep]
    below = storey - 2
    for row, y in cs.ROW_Y.items():
        for wing, slots in (("W", range(0, 8)), ("E", range(11, cs.SLOTS))):
            kept = [s for s in slots if s in keep]
            if below < 1 or not kept:
                continue
            x0, x1 = cs.slot_x(kept[0]) - width / 2, cs.slot_x(kept[-1]) + width / 2
            top = (below - 1) * cs.STOREY_HEIGHT + height
            obstacles.append(
                Obstacle(
                    id=f"B01-{below:02d}-{row}{wing}",
                    kind="building",
                    center=((x0 + x1) / 2, y, top / 2),
                    size=(x1 - x0, length, top),
                )
            )
    slot_x = {round(cs.slot_x(s), 6): s for s in range(cs.SLOTS)}
    modules = [m for m in site.modules if slot_x[round(m.place.position[0], 6)] in keep]
    current = tuple(m for m in site.current_lifts if any(x.id == m for x in modules))
    return dataclasses.replace(
        site, obstacles=tuple(obstacles), modules=tuple(modules), current_lifts=current
    )


def _move_cranes(site: Site, rng: np.random.Generator) -> Site:
    tc1, tc2 = site.cranes
    lift1, lift2 = rng.uniform(0, 4), rng.uniform(0, 3)

    def moved(c: Crane, dz: float, d_jib: float) -> Crane:
        base = (c.base[0] + rng.uniform(-4, 4), c.base[1] + rng.uniform(-4, 4))
        jib = c.jib_length + d_jib
        return dataclasses.replace(
            c,
            base=base,
            jib_height=c.jib_height + dz,
            jib_length=jib,
            trolley_range=(c.trolley_range[0], jib - 1.0),
            hook_range=(c.hook_range[0], c.hook_range[1] + dz),
            start=(c.start[0], min(c.start[1], jib - 1.0), c.start[2]),
        )

    new2 = moved(tc2, lift1 + lift2, rng.uniform(-4, 4))
    new1 = moved(tc1, lift1, 0.0)
    room = math.dist(new1.base, new2.base) - new2.geometry.mast_width / math.sqrt(2) - 2.5
    if room < new1.jib_length:  # shorten TC1's jib to pass clear of TC2's mast
        new1 = dataclasses.replace(
            new1, jib_length=room, trolley_range=(new1.trolley_range[0], room - 1.0)
        )
    return dataclasses.replace(site, cranes=(new1, new2))


def _turn(site: Site, angle: float, shift: tuple[float, float]) -> Site:
    c, s = math.cos(angle), math.sin(angle)

    def xy(x: float, y: float) -> tuple[float, float]:
        return (c * x - s * y + shift[0], s * x + c * y + shift[1])

    def pose(p: Pose) -> Pose:
        return Pose(position=(*xy(*p.position[:2]), p.position[2]), yaw=p.yaw + angle)

    cranes = tuple(
        dataclasses.replace(k, base=xy(*k.base), start=(k.start[0] + angle, *k.start[1:]))
        for k in site.cranes
    )
    obstacles = tuple(
        dataclasses.replace(o, center=(*xy(*o.center[:2]), o.center[2]), yaw=o.yaw + angle)
        for o in site.obstacles
    )
    modules = tuple(
        dataclasses.replace(m, pick=pose(m.pick), place=pose(m.place)) for m in site.modules
    )
    return dataclasses.replace(site, cranes=cranes, obstacles=obstacles, modules=modules)


def random_site(seed: int) -> Site:
    """A random, valid case-study-like site (see the module docstring for the ranges)."""
    rng = np.random.default_rng(seed)
    for _ in range(100):
        storey = int(rng.integers(3, 16))
        # the slots beside the core, which rises above the work front, are always set first
        chosen = set(np.flatnonzero(rng.random(cs.SLOTS) < 0.3).tolist()) | {7, 11}
        installed = tuple(sorted(int(s) for s in chosen))
        site = cs.case_study(storey, installed_slots=installed)
        west, east = int(rng.integers(0, 4)), int(rng.integers(0, 4))
        keep = set(range(west, 8)) | set(range(11, cs.SLOTS - east))
        site = _move_cranes(_trim(site, storey, keep), rng)
        site = _turn(site, rng.uniform(-math.pi, math.pi), tuple(rng.uniform(-20, 20, 2)))
        by_crane = [[m for m in site.modules if m.crane == c.id] for c in site.cranes]
        if not all(by_crane):
            continue
        site = dataclasses.replace(
            site,
            name=f"random tower {seed}: storey {storey} in progress",
            current_lifts=tuple(mods[0].id for mods in by_crane),
        )
        try:
            return validate_site(site)
        except SiteError:
            continue
    raise SiteError(f"no valid random site found for seed {seed}")


def random_sites(n: int, seed: int = 0) -> list[Site]:
    """``n`` random sites, reproducible from ``seed``."""
    return [random_site(seed * 1000 + k) for k in range(n)]


__all__ = ["random_site", "random_sites"]
