"""A site as an IFC4 model, written with IfcOpenShell's API (the case study as BIM).

Project, site, building and storeys from 1 up to the highest the site uses (each at the lowest
bottom of what stands on it, or spaced like the others where nothing does). Every obstacle
becomes an element (the core an ``IfcWall``, everything else an ``IfcBuildingElementProxy`` with
the obstacle's kind as ``ObjectType``) with an extruded-rectangle body, its id as ``Name`` and a
``Liftpath`` property set (``Id``, ``Kind``).
Obstacles on a storey are contained in it; the others in the building where their plan box meets
that of the storeys' contents (the case study's merged storey blocks and core), else in the site
(trucks, site objects, the neighbouring building). The modules still to lift are elements too,
at their place pose, with ``Lift`` true, ``MassT`` and ``Crane`` in the property set; import them
back with ``--module-property Liftpath.Lift``.

Example::

    write_site_ifc(case_study(), "casestudy.ifc")
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from liftpath.files import atomic_write
from liftpath.site.casestudy import STOREY_HEIGHT
from liftpath.site.ifc import LIFTPATH_PSET, plan_corners
from liftpath.site.model import Obstacle, Site


def _plan_extent(obstacles: list[Obstacle]) -> np.ndarray | None:
    """Plan bounding box (2, 2) of the obstacles, None if there are none."""
    if not obstacles:
        return None
    pts = np.concatenate([plan_corners(o) for o in obstacles])
    return np.stack([pts.min(0), pts.max(0)])


def _overlaps(o: Obstacle, extent: np.ndarray | None) -> bool:
    """Whether an obstacle's plan box meets the extent of what stands on the storeys."""
    if extent is None:
        return o.kind in ("building", "core", "module")
    pts = plan_corners(o)
    return bool(np.all(pts.max(0) >= extent[0]) and np.all(pts.min(0) <= extent[1]))


def _ifc_class(o: Obstacle) -> str:
    return "IfcWall" if o.kind == "core" else "IfcBuildingElementProxy"


def add_box(model: Any, body: Any, product: Any, o: Obstacle) -> None:
    """An extruded rectangle (o's footprint, o's height) placed at o's bottom centre and yaw."""
    import ifcopenshell.api.geometry

    sx, sy, sz = (float(v) for v in o.size)
    profile = model.createIfcRectangleProfileDef("AREA", None, None, sx, sy)
    solid = model.createIfcExtrudedAreaSolid(
        profile, None, model.createIfcDirection((0.0, 0.0, 1.0)), sz
    )
    rep = model.createIfcShapeRepresentation(body, "Body", "SweptSolid", [solid])
    ifcopenshell.api.geometry.assign_representation(model, product=product, representation=rep)
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    matrix = np.eye(4)
    matrix[:3, 0], matrix[:3, 1] = (c, s, 0.0), (-s, c, 0.0)
    matrix[:3, 3] = (o.center[0], o.center[1], o.center[2] - sz / 2)
    ifcopenshell.api.geometry.edit_object_placement(
        model, product=product, matrix=matrix, is_si=True
    )


def _storey_elevations(bottoms: dict[int, float]) -> dict[int, float]:
    """Elevations of storeys 1 (or the lowest used) up to the highest used: the lowest bottom of
    what stands on a storey, and for storeys with nothing on them the mean spacing of the others
    (3.1 m, the case study's, if only one is known)."""
    if not bottoms:
        return {}
    known = sorted(bottoms)
    spacing = (
        (bottoms[known[-1]] - bottoms[known[0]]) / (known[-1] - known[0])
        if len(known) > 1
        else STOREY_HEIGHT
    )
    return {
        n: bottoms.get(n, bottoms[known[0]] + (n - known[0]) * spacing)
        for n in range(min(1, known[0]), known[-1] + 1)
    }


def _elements_of(site: Site) -> list[tuple[Obstacle, dict]]:
    """Every obstacle, and every module to lift as a box at its place pose, with its properties."""
    items: list[tuple[Obstacle, dict]] = [(o, {"Id": o.id, "Kind": o.kind}) for o in site.obstacles]
    for m in site.modules:
        (x, y, z), yaw = m.place.position, m.place.yaw
        box = Obstacle(
            id=m.id,
            kind="module",
            center=(x, y, z + m.size[2] / 2),
            size=m.size,
            yaw=yaw,
            storey=m.storey,
            name=f"module {m.id} to lift, storey {m.storey}",
        )
        props = {
            "Id": m.id,
            "Kind": "module",
            "Lift": True,
            "MassT": m.mass / 1000,
            "Crane": m.crane,
        }
        items.append((box, props))
    return items


def site_to_ifc(site: Site) -> Any:
    """The site as an ``ifcopenshell.file`` (IFC4, metres)."""
    import ifcopenshell.api.aggregate
    import ifcopenshell.api.context
    import ifcopenshell.api.geometry
    import ifcopenshell.api.project
    import ifcopenshell.api.pset
    import ifcopenshell.api.root
    import ifcopenshell.api.spatial
    import ifcopenshell.api.unit

    api = ifcopenshell.api
    model = api.project.create_file(version="IFC4")
    project = api.root.create_entity(model, ifc_class="IfcProject", name=site.name)
    metre = api.unit.add_si_unit(model, unit_type="LENGTHUNIT")
    radian = api.unit.add_si_unit(model, unit_type="PLANEANGLEUNIT")
    api.unit.assign_unit(model, units=[metre, radian])
    context = api.context.add_context(model, context_type="Model")
    body = api.context.add_context(
        model,
        context_type="Model",
        context_identifier="Body",
        target_view="MODEL_VIEW",
        parent=context,
    )
    ifc_site = api.root.create_entity(model, ifc_class="IfcSite", name="Site")
    building = api.root.create_entity(model, ifc_class="IfcBuilding", name=site.name)
    api.aggregate.assign_object(model, products=[ifc_site], relating_object=project)
    api.aggregate.assign_object(model, products=[building], relating_object=ifc_site)
    for spatial in (ifc_site, building):
        api.geometry.edit_object_placement(model, product=spatial)

    items = _elements_of(site)
    bottoms: dict[int, float] = {}
    for o, _ in items:
        if o.storey is not None:
            bottom = o.center[2] - o.size[2] / 2
            bottoms[o.storey] = min(bottoms.get(o.storey, bottom), bottom)
    storeys = {}
    for number, elevation in _storey_elevations(bottoms).items():
        storey = api.root.create_entity(
            model, ifc_class="IfcBuildingStorey", name=f"Storey {number:02d}"
        )
        storey.Elevation = round(elevation, 6)
        api.aggregate.assign_object(model, products=[storey], relating_object=building)
        matrix = np.eye(4)
        matrix[2, 3] = storey.Elevation
        api.geometry.edit_object_placement(model, product=storey, matrix=matrix, is_si=True)
        storeys[number] = storey

    extent = _plan_extent([o for o, _ in items if o.storey is not None])
    contents: dict[Any, list] = {}
    for o, props in items:
        product = api.root.create_entity(model, ifc_class=_ifc_class(o), name=o.id)
        product.Description = o.name
        if o.kind != "core":
            product.ObjectType = o.kind
        if o.storey is not None:
            container = storeys[o.storey]
        else:
            container = building if _overlaps(o, extent) else ifc_site
        contents.setdefault(container, []).append(product)
        add_box(model, body, product, o)
        pset = api.pset.add_pset(model, product=product, name=LIFTPATH_PSET)
        api.pset.edit_pset(model, pset=pset, properties=props)
    for container, products in contents.items():
        api.spatial.assign_container(model, products=products, relating_structure=container)
    return model


def write_site_ifc(site: Site, path: str | os.PathLike[str]) -> Path:
    """Write the site as an IFC4 file, atomically."""
    return atomic_write(path, site_to_ifc(site).to_string())
