"""IFC import (real models, bad files, units) and the case study as IFC, round trip included."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import ifcopenshell
import ifcopenshell.geom
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from liftpath.cli import app
from liftpath.errors import LiftpathError, SiteError
from liftpath.scene import Scene
from liftpath.site import load_site, save_site, validate_site
from liftpath.site.casestudy import TRUCK_BAYS, TRUCK_DECK, case_study
from liftpath.site.cranes_auto import load_cranes_file
from liftpath.site.footprint import min_area_rectangle
from liftpath.site.ifc import ImportOptions, merge_obstacles, read_ifc, run_worker, site_from_ifc
from liftpath.site.ifc_export import site_to_ifc, write_site_ifc
from liftpath.site.io import site_to_dict
from liftpath.site.model import Obstacle, Site
from liftpath.site.reach import hook_point_for, inverse_kinematics


def _find_models() -> Path:
    """The sample models: $LIFTPATH_IFC_DATA if set, else tests/data/ifc (see its README)."""
    return Path(os.environ.get("LIFTPATH_IFC_DATA") or Path(__file__).parent / "data" / "ifc")


DATA = _find_models()
MODELS = ("duplex.ifc", "AC20-FZK-Haus.ifc", "IfcOpenHouse_IFC4.ifc")
ROOF_SLAB = "3ThA22djr8AQQ9eQMA5s7I"
"""duplex.ifc's roof slab (storey 'Roof'): the module the duplex lift test sets"""


@pytest.fixture(scope="module")
def imported() -> dict:
    """Each real model imported once with the default options."""
    return {name: site_from_ifc(DATA / name) for name in MODELS}


def _corners(o: Obstacle) -> np.ndarray:
    """The eight corners (8, 3) of an obstacle's box."""
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    out = []
    for du in (-0.5, 0.5):
        for dv in (-0.5, 0.5):
            u, v = du * o.size[0], dv * o.size[1]
            x, y = o.center[0] + u * c - v * s, o.center[1] + u * s + v * c
            out += [(x, y, o.center[2] - o.size[2] / 2), (x, y, o.center[2] + o.size[2] / 2)]
    return np.array(out)


def _same_box(a: Obstacle, b: Obstacle, tol: float) -> bool:
    """Same box within ``tol``, whatever the yaw's symmetry (compares the sets of corners)."""
    ca, cb = _corners(a), _corners(b)
    d = np.linalg.norm(ca[:, None] - cb[None], axis=-1)
    return bool(d.min(1).max() <= tol and d.min(0).max() <= tol)


def _ifcopenshell_bounds(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The model's bounding box over every shape the geometry iterator yields (world, metres)."""
    model = ifcopenshell.open(str(path))
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    iterator = ifcopenshell.geom.iterator(settings, model, 2)
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    assert iterator.initialize()
    while True:
        verts = np.asarray(iterator.get().geometry.verts).reshape(-1, 3)
        if len(verts):
            lo, hi = np.minimum(lo, verts.min(0)), np.maximum(hi, verts.max(0))
        if not iterator.next():
            break
    return lo, hi


# REAL MODELS


@pytest.mark.parametrize("name", MODELS)
def test_each_real_model_imports_every_building_element_and_storey_ifcopenshell_reports(
    imported, name
):
    model = ifcopenshell.open(str(DATA / name))
    elements = [e for e in model.by_type("IfcBuildingElement") if e.Representation is not None]
    result = imported[name]
    assert result.model.schema == model.schema
    assert result.model.without_geometry == 0
    assert len(result.model.elements) == len(elements)
    assert {e.global_id for e in result.model.elements} == {e.GlobalId for e in elements}
    storeys = model.by_type("IfcBuildingStorey")
    assert sorted(s.name for s in result.model.storeys) == sorted(
        s.Name or s.LongName or s.GlobalId for s in storeys
    )
    numbered = sorted(result.model.storeys, key=lambda s: s.number)
    assert [s.elevation for s in numbered] == sorted(s.elevation for s in numbered)


@pytest.mark.parametrize("name", MODELS)
def test_every_imported_box_lies_inside_the_models_bounding_box(imported, name):
    lo, hi = _ifcopenshell_bounds(DATA / name)
    building = [o for o in imported[name].site.obstacles if o.ifc_class]
    assert building
    corners = np.concatenate([_corners(o) for o in building])
    assert np.all(corners >= lo - 1e-6) and np.all(corners <= hi + 1e-6)


@pytest.mark.parametrize(
    ("name", "storeys"),
    [
        ("duplex.ifc", {0: "T/FDN", 1: "Level 1", 2: "Level 2", 3: "Roof"}),
        ("AC20-FZK-Haus.ifc", {1: "Erdgeschoss", 2: "Dachgeschoss"}),
    ],
)
def test_storeys_are_numbered_by_elevation_with_the_ground_storey_as_1(imported, name, storeys):
    assert {s.number: s.name for s in imported[name].model.storeys} == storeys


def test_a_millimetre_model_imports_in_metres(imported):
    result = imported["IfcOpenHouse_IFC4.ifc"]
    assert result.model.length_unit == "millimetre"
    assert result.model.unit_scale == pytest.approx(0.001)
    extent = np.ptp(np.concatenate([_corners(o) for o in result.site.obstacles]), axis=0)
    assert 5.0 < extent.max() < 50.0


@pytest.mark.parametrize("name", MODELS)
def test_automatic_cranes_stand_outside_the_building_and_together_reach_all_of_it(
    imported, name, tmp_path
):
    site = imported[name].site
    assert validate_site(site) is site
    assert len(load_site(save_site(site, tmp_path / "site.json")).obstacles) == len(site.obstacles)
    lower, upper = sorted(site.cranes, key=lambda c: c.jib_height)
    assert upper.bottom_of_slewing_part_z - lower.top_z >= site.rules.min_crane_separation_m
    building = [o for o in site.obstacles if o.ifc_class]
    points = np.concatenate([_corners(o)[:, :2] for o in building])
    reach = [np.linalg.norm(points - c.base, axis=1) <= c.trolley_range[1] for c in site.cranes]
    assert np.all(np.logical_or(*reach))
    top = max(o.center[2] + o.size[2] / 2 for o in building)
    assert lower.jib_height - lower.hook_range[0] > top + site.rules.min_clearance_m
    for crane in site.cranes:
        mast = Obstacle("mast", "mast", (*crane.base, 1.0), (crane.geometry.mast_width,) * 3)
        plan = [o for o in building if o.center[2] - o.size[2] / 2 < 1.0]
        assert not any(_plan_overlap(mast, o) for o in plan)
    assert "TC1 at (" in imported[name].cranes_placed


def _plan_overlap(a: Obstacle, b: Obstacle) -> bool:
    (alo, ahi), (blo, bhi) = ((c.min(0), c.max(0)) for c in (_corners(a), _corners(b)))
    return bool(np.all(alo[:2] < bhi[:2]) and np.all(blo[:2] < ahi[:2]))


def test_merging_keeps_every_globalid_and_never_shrinks_what_it_covers(imported):
    result = imported["AC20-FZK-Haus.ifc"]
    merged = [o for o in result.site.obstacles if o.global_id and " " in o.global_id]
    assert merged, "the FZK-Haus has aligned members that merge within 5 cm"
    gids = [g for o in result.site.obstacles if o.global_id for g in o.global_id.split()]
    assert sorted(gids) == sorted(e.global_id for e in result.model.elements)
    assert len(result.site.obstacles) < result.boxes


def test_a_lift_on_the_imported_duplex_site_is_checked_by_the_clearance_engine(tmp_path):
    """The duplex's roof slab set as a module on the standing lower storeys.

    The planners do not exist yet, so this checks what exists: the imported site validates (as a
    file too), a Scene compiles with the lift attached, and a densely sampled move is checked by
    the clearance engine: the hoist straight up at the truck bay to the raised hook, then a
    straight move in configuration space (slew, trolley, hook) to above the place point, the
    other crane parked at its start. The full planner test comes with the planners.
    """
    out = tmp_path / "duplex.site.yaml"
    runner = CliRunner()
    run = runner.invoke(
        app,
        ["site", "from-ifc", str(DATA / "duplex.ifc"), "--module-id", ROOF_SLAB, "-o", str(out)],
    )
    assert run.exit_code == 0, run.output
    assert "placed cranes: TC1 at (" in run.output
    site = load_site(out)
    (module,) = site.modules
    assert module.storey == 3 and ROOF_SLAB not in {o.global_id for o in site.obstacles}
    site = replace(site, current_lifts=(module.id,))
    scene = Scene.from_site(site)
    k = site.crane_index(module.crane)
    crane = site.cranes[k]
    pick = inverse_kinematics(crane, hook_point_for(crane, module, module.pick))
    pick[2] -= 0.01  # lifted 1 cm off the deck: resting on it reads -2e-7 m in float32
    place = inverse_kinematics(crane, hook_point_for(crane, module, module.place))
    raised = np.array([pick[0], pick[1], crane.hook_range[0]])
    above = np.array([place[0], place[1], crane.hook_range[0]])
    dphi = (above[0] - raised[0] + math.pi) % (2 * math.pi) - math.pi
    above[0] = raised[0] + dphi
    t = np.linspace(0.0, 1.0, 200)[:, None]
    path = np.concatenate([pick + t * (raised - pick), raised + t * (above - raised)])
    q = np.array([c.start for c in site.cranes], float)
    loaded = np.zeros(len(site.cranes), bool)
    loaded[k] = True
    for sample in path:
        q[k] = sample
        result = scene.query(q, loaded)
        assert bool(result.external_ok[k]), (sample, float(result.external[k]))
        assert bool(np.all(result.internal_ok))


def test_built_up_to_leaves_out_the_storeys_above_the_work_front(imported):
    level2_slab = "1hOSvn6df7F8_7GcBWlRrM"
    options = ImportOptions(built_up_to="Level 1", module_ids=(level2_slab,))
    result = site_from_ifc(DATA / "duplex.ifc", options)
    storeys = {o.storey for o in result.site.obstacles}
    assert 3 not in storeys and 2 in storeys  # the work front's other elements stand
    assert [m.id for m in result.site.modules] == [level2_slab]
    everything = len(imported["duplex.ifc"].model.elements)
    roof = sum(e.storey == 3 for e in imported["duplex.ifc"].model.elements)
    assert result.left_out == roof and result.boxes == everything - roof - 1


def test_unknown_storeys_and_classes_are_refused_naming_what_exists():
    with pytest.raises(LiftpathError, match=r"--built-up-to 'Level 9'.*1 'Level 1'"):
        site_from_ifc(DATA / "duplex.ifc", ImportOptions(built_up_to="Level 9"))
    with pytest.raises(LiftpathError, match="--classes IfcNoSuchThing: not an IFC class"):
        read_ifc(DATA / "IfcOpenHouse_IFC4.ifc", ImportOptions(classes=("IfcNoSuchThing",)))


# GEOMETRY


def test_the_footprint_rectangle_of_a_rotated_box_recovers_its_size_and_yaw():
    rng = np.random.default_rng(0)
    for yaw in (0.0, 0.3, -0.7, 1.2, math.pi / 2):
        c, s = math.cos(yaw), math.sin(yaw)
        local = rng.uniform(-1, 1, (200, 2)) * [4.0, 1.5]
        local = np.concatenate([local, [[4, 1.5], [-4, 1.5], [-4, -1.5], [4, -1.5]]])
        pts = local @ np.array([[c, s], [-s, c]]) + [10.0, -3.0]
        (cx, cy), size, got = min_area_rectangle(pts)
        box = Obstacle("a", "x", (cx, cy, 0.5), (*size, 1.0), got)
        want = Obstacle("b", "x", (10.0, -3.0, 0.5), (8.0, 3.0, 1.0), yaw)
        assert -math.pi / 4 <= got < math.pi / 4
        assert _same_box(box, want, 1e-6)


def test_merging_joins_aligned_neighbours_within_the_tolerance_and_nothing_else():
    def box(oid: str, x: float, y: float = 0.0, sy: float = 3.0, yaw: float = 0.0) -> Obstacle:
        return Obstacle(oid, "building", (x, y, 1.5), (4.0, sy, 3.0), yaw, 1, None, "IfcWall", oid)

    row = [box("a", 0.0), box("b", 4.04), box("c", 8.08)]  # 4 cm joints
    (merged,) = merge_obstacles(row, 0.05)
    assert merged.size == pytest.approx((12.08, 3.0, 3.0)) and merged.global_id == "a b c"
    assert merged.id == "a+2"
    (backwards,) = merge_obstacles(row[::-1], 0.05)
    assert backwards.center == pytest.approx(merged.center)
    assert backwards.size == pytest.approx(merged.size)
    assert len(merge_obstacles(row, 0.03)) == 3  # joints wider than the tolerance
    assert len(merge_obstacles([box("a", 0.0), box("b", 4.0, sy=3.2)], 0.05)) == 2  # widths differ
    assert len(merge_obstacles([box("a", 0.0), box("b", 4.0, yaw=0.2)], 0.05)) == 2
    assert len(merge_obstacles([box("a", 0.0), replace(box("b", 4.0), storey=2)], 0.05)) == 2
    assert len(merge_obstacles(row, 0.0)) == 3


# THE CASE STUDY AS IFC


@pytest.fixture(scope="module")
def casestudy_ifc(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("ifc") / "casestudy.ifc"
    run = CliRunner().invoke(app, ["site", "casestudy", "--ifc", str(path)])
    assert run.exit_code == 0, run.output
    return path


def test_the_case_study_ifc_is_an_ifc4_model_with_its_spatial_structure(casestudy_ifc):
    site = case_study()
    model = ifcopenshell.open(str(casestudy_ifc))
    assert model.schema == "IFC4"
    assert [len(model.by_type(c)) for c in ("IfcProject", "IfcSite", "IfcBuilding")] == [1, 1, 1]
    assert len(model.by_type("IfcBuildingStorey")) == 7
    names = {e.Name for e in model.by_type("IfcBuildingElement")}
    assert names == {o.id for o in site.obstacles} | {m.id for m in site.modules}
    wall = model.by_type("IfcWall")[0]
    assert wall.Name == "CORE" and wall.ContainedInStructure[0].RelatingStructure.is_a(
        "IfcBuilding"
    )
    module = next(e for e in model.by_type("IfcBuildingElementProxy") if e.Name == "M07-N05")
    assert module.ContainedInStructure[0].RelatingStructure.Name == "Storey 07"


def test_the_case_study_ifc_imports_back_to_the_same_obstacles_within_1_mm(casestudy_ifc, tmp_path):
    site = case_study()
    cranes = save_site(site, tmp_path / "casestudy.site.yaml")  # its cranes and truck bays
    options = ImportOptions(module_properties=("Liftpath.Lift",), merge_tolerance=0.0)
    back = site_from_ifc(casestudy_ifc, options, cranes).site
    assert len(back.obstacles) == len(site.obstacles)
    by_id = {o.id: o for o in back.obstacles}
    for o in site.obstacles:
        got = by_id[o.id]
        assert _same_box(got, o, 1e-3), o.id
        assert (got.kind, got.storey) == (o.kind, o.storey), o.id
    want = {m.id: m for m in site.modules}
    assert {m.id for m in back.modules} == set(want)
    for m in back.modules:
        w = want[m.id]
        assert np.allclose(m.place.position, w.place.position, atol=1e-3)
        assert math.isclose(math.cos(2 * (m.place.yaw - w.place.yaw)), 1.0, abs_tol=1e-9)
        assert (m.crane, m.storey, m.pick) == (w.crane, w.storey, w.pick)
        assert m.mass == pytest.approx(w.mass)
    assert [(c.id, c.base, c.jib_height) for c in back.cranes] == [
        (c.id, c.base, c.jib_height) for c in site.cranes
    ]


# BAD MODELS


def _write_bad(tmp_path: Path, kind: str) -> Path:
    write_site_ifc(_tiny_site(10.0), tmp_path / "good.ifc")
    good = (tmp_path / "good.ifc").read_bytes()
    path = tmp_path / f"{kind}.ifc"
    data = {
        "empty": b"",
        "not-ifc": b"PK\x03\x04 this is a zip file, not IFC\n",
        "truncated": good[: len(good) // 2],
        "malformed": good.replace(b"=IFCBUILDINGELEMENTPROXY(", b"=IFCBUILDINGELEMENTPROXY((", 1),
    }[kind]
    path.write_bytes(data)
    return path


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("empty", "not an IFC file"),
        ("not-ifc", "not an IFC file"),
        ("truncated", "truncated IFC file"),
        ("malformed", "malformed IFC"),
    ],
)
def test_a_bad_file_is_refused_with_one_line_naming_it(tmp_path, kind, message):
    path = _write_bad(tmp_path, kind)
    with pytest.raises(LiftpathError) as err:
        read_ifc(path)
    assert str(path) in str(err.value) and message in str(err.value)
    assert "\n" not in str(err.value)


def test_the_command_turns_a_bad_model_into_one_line_and_exit_status_2(tmp_path):
    path = _write_bad(tmp_path, "malformed")
    proc = subprocess.run(
        [sys.executable, "-m", "liftpath", "site", "from-ifc", str(path), "-o", "x.yaml"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"liftpath: error: {path}: malformed IFC")
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.yaml").exists()


def test_a_crashing_parser_is_reported_not_shared(tmp_path):
    crash = [sys.executable, "-c", "import os; os.abort()"]
    with pytest.raises(LiftpathError, match=r"m\.ifc: IfcOpenShell crashed .*SIGABRT"):
        run_worker(crash, tmp_path / "out.json", Path("m.ifc"), 30)


def test_a_hanging_parser_is_stopped_at_the_time_limit(tmp_path):
    hang = [sys.executable, "-c", "import time; time.sleep(60)"]
    with pytest.raises(LiftpathError, match=r"m\.ifc: .*did not finish .* within 1 s"):
        run_worker(hang, tmp_path / "out.json", Path("m.ifc"), 1)


def _tiny_site(size: float) -> Site:
    box = Obstacle("BOX", "building", (0.0, 0.0, size / 2), (size, size, size), storey=1)
    return replace(case_study(), obstacles=(box,), modules=(), current_lifts=())


def test_a_model_without_a_unit_assignment_is_refused(tmp_path):
    model = site_to_ifc(_tiny_site(10.0))
    for assignment in model.by_type("IfcUnitAssignment"):
        model.remove(assignment)
    path = tmp_path / "nounits.ifc"
    model.write(str(path))
    with pytest.raises(LiftpathError, match=r"nounits\.ifc: the model has no length unit"):
        read_ifc(path)


def test_a_model_kilometres_across_is_refused_not_scaled(tmp_path):
    path = tmp_path / "huge.ifc"
    write_site_ifc(_tiny_site(3000.0), path)
    with pytest.raises(LiftpathError, match=r"huge\.ifc: the model is 3\.0 km across"):
        read_ifc(path)
    write_site_ifc(_tiny_site(10.0), tmp_path / "fine.ifc")
    assert len(read_ifc(tmp_path / "fine.ifc").elements) == 1


def test_a_module_modelled_as_an_assembly_of_parts_is_one_box_to_lift(tmp_path):
    import ifcopenshell.api.aggregate
    import ifcopenshell.api.root
    import ifcopenshell.api.spatial

    from liftpath.site.ifc_export import add_box

    model = site_to_ifc(_tiny_site(10.0))
    storey = model.by_type("IfcBuildingStorey")[0]
    body = next(
        c
        for c in model.by_type("IfcGeometricRepresentationSubContext")
        if c.ContextIdentifier == "Body"
    )
    api = ifcopenshell.api
    assembly = api.root.create_entity(model, ifc_class="IfcElementAssembly", name="MOD-1")
    api.spatial.assign_container(model, products=[assembly], relating_structure=storey)
    parts = []
    for i, x in enumerate((20.0, 24.0)):
        part = api.root.create_entity(model, ifc_class="IfcBuildingElementProxy", name=f"part {i}")
        add_box(model, body, part, Obstacle("p", "x", (x, 0.0, 14.0), (4.0, 3.0, 2.0)))
        parts.append(part)
    api.aggregate.assign_object(model, products=parts, relating_object=assembly)
    path = tmp_path / "assembly.ifc"
    model.write(str(path))
    result = site_from_ifc(path, ImportOptions(module_classes=("IfcElementAssembly",)))
    (module,) = result.site.modules
    assert module.id == assembly.GlobalId and module.storey == 1
    assert module.size == pytest.approx((8.0, 3.0, 2.0))
    assert module.place.position == pytest.approx((22.0, 0.0, 13.0))
    assert [o.id for o in result.site.obstacles if o.ifc_class] == ["BOX"]


def test_a_cranes_file_is_checked_like_a_site_files_cranes(tmp_path):
    cranes = site_to_dict(case_study())["cranes"]
    path = tmp_path / "cranes.yaml"
    path.write_text(yaml.safe_dump({"cranes": cranes, "truck_bays": {"TC9": [0.0, 0.0]}}))
    with pytest.raises(SiteError, match=r"cranes\.yaml: truck_bays\.TC9: unknown crane"):
        load_cranes_file(path, np.zeros((1, 2)))
    path.write_text(yaml.safe_dump({"cranes": [{**cranes[0], "jib_height": -1.0}]}))
    with pytest.raises(SiteError, match=r"cranes\.yaml: cranes\[0\]\.jib_height: must be > 0"):
        load_cranes_file(path, np.zeros((1, 2)))
    path.write_text(yaml.safe_dump({"cranes": cranes}))
    got, bays = load_cranes_file(path, np.zeros((1, 2)))
    assert [c.id for c in got] == ["TC1", "TC2"]
    assert math.dist(bays["TC1"][:2], got[0].base) == pytest.approx(7.0)
    assert math.dist(bays["TC1"][:2], (0, 0)) > math.dist(got[0].base, (0, 0))
    path.write_text(
        yaml.safe_dump(
            {"cranes": cranes, "truck_bays": {k: [*v, TRUCK_DECK] for k, v in TRUCK_BAYS.items()}}
        )
    )
    assert load_cranes_file(path, np.zeros((1, 2)))[1] == {
        k: (*v, TRUCK_DECK) for k, v in TRUCK_BAYS.items()
    }


def test_the_casestudy_command_needs_a_site_file_or_an_ifc_model_to_write():
    run = CliRunner().invoke(app, ["site", "casestudy"])
    assert isinstance(run.exception, LiftpathError)
    assert "give -o SITE, --ifc MODEL.ifc or both" in str(run.exception)
