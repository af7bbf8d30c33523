"""Site files: round trips, the published schema, and every kind of bad file, by its message."""

import copy
import json

import jsonschema
import pytest
import yaml

from liftpath.errors import SiteError
from liftpath.site import SITE_SCHEMA, load_site, save_site, site_from_dict, site_to_dict


@pytest.fixture(scope="module")
def data(site):
    return site_to_dict(site)


def test_the_case_study_survives_a_round_trip_through_yaml_and_json(site, tmp_path):
    for name in ("site.yaml", "site.json"):
        save_site(site, tmp_path / name)
        again = load_site(tmp_path / name)
        assert site_to_dict(again) == site_to_dict(site)
        assert again.cranes[0].max_speed == pytest.approx(site.cranes[0].max_speed)


def test_files_state_file_units_and_the_site_holds_si(site, data):
    crane = data["cranes"][0]
    assert crane["speeds"] == pytest.approx(
        {"slew_rpm": 0.8, "trolley_m_min": 60, "hoist_m_min": 60}
    )
    assert site.cranes[0].max_speed[0] == pytest.approx(0.8 * 2 * 3.141592653589793 / 60)
    module = next(m for m in data["modules"] if m["id"] == "9578")
    assert 20 <= module["mass_t"] <= 25
    assert site.module("9578").mass == pytest.approx(module["mass_t"] * 1000)


def test_the_case_study_file_is_valid_under_the_published_schema(data):
    jsonschema.validate(json.loads(json.dumps(data)), SITE_SCHEMA)


def _bad(data, edit):
    d = copy.deepcopy(data)
    edit(d)
    return d


def _module_index(d, module_id):
    return next(i for i, m in enumerate(d["modules"]) if m["id"] == module_id)


def _set(path, value):
    def edit(d):
        node = d
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return edit


BAD_SITES = {
    "nan": (_set(["cranes", 0, "jib_length"], float("nan")), "cranes[0].jib_length: not a finite"),
    "inf in a list": (
        _set(["obstacles", 3, "center", 2], float("inf")),
        "obstacles[3].center[2]: not a finite",
    ),
    "zero size": (_set(["obstacles", 0, "size", 1], 0), "obstacles[0].size[1]: must be > 0"),
    "negative size": (_set(["modules", 0, "size", 0], -8), "modules[0].size[0]: must be > 0"),
    "negative jib": (_set(["cranes", 1, "jib_length"], -5), "cranes[1].jib_length: must be > 0"),
    "unknown crane": (
        _set(["modules", 2, "crane"], "TC9"),
        "modules[2].crane: unknown crane 'TC9'",
    ),
    "duplicate crane": (_set(["cranes", 1, "id"], "TC1"), "cranes[1].id: duplicate id 'TC1'"),
    "duplicate obstacle": (_set(["obstacles", 5, "id"], "CORE"), "duplicate id 'CORE'"),
    "unknown lift": (_set(["current_lifts", 0], "404"), "current_lifts[0]: unknown module '404'"),
    "unreachable place": (
        _set(["modules", 0, "place", "position"], [80.0, 0.0, 18.6]),
        "modules[0].place: crane TC1 cannot reach",
    ),
    "too heavy": (
        _set(["modules", 0, "mass_t"], 60),
        "modules[0].mass_t: 60 t exceeds crane TC1's load chart",
    ),
    "format version": (
        _set(["format"], "liftpath-site/2"),
        "format: unknown format version 'liftpath-site/2'",
    ),
    "no format": (lambda d: d.pop("format"), "format: missing"),
    "missing field": (lambda d: d["cranes"][0].pop("jib_height"), "cranes[0].jib_height: missing"),
    "unknown field": (_set(["cranes", 0, "jib_lenght"], 3), "cranes[0].jib_lenght: unknown field"),
    "wrong type": (_set(["cranes", 0, "base"], "north"), "cranes[0].base: must be array"),
    "not staggered": (
        _set(["cranes", 1, "geometry", "counterweight_drop"], 5.0),
        "cranes[1].jib_height: crane TC2's lowest slewing part is 1.00 m above",
    ),
    "jib hits mast": (_set(["cranes", 0, "jib_length"], 47.0), "crane TC1's jib passes"),
    "trolley beyond jib": (
        _set(["cranes", 0, "trolley_range"], [2.5, 45]),
        "cranes[0].trolley_range",
    ),
}


@pytest.mark.parametrize("case", BAD_SITES, ids=list(BAD_SITES))
def test_each_kind_of_bad_site_is_refused_with_a_message_naming_the_field(data, case):
    edit, message = BAD_SITES[case]
    with pytest.raises(SiteError) as error:
        site_from_dict(_bad(data, edit))
    assert message in str(error.value)
    assert "\n" not in str(error.value)


def test_a_file_that_is_not_json_is_refused_with_its_position(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"format": "liftpath-site/1", "name": }')
    with pytest.raises(SiteError, match=r"broken.json: not valid JSON: .* line 1 column"):
        load_site(path)


def test_a_file_that_is_not_yaml_is_refused_with_its_position(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("format: liftpath-site/1\nname: [unclosed\ncranes: {\n")
    with pytest.raises(SiteError, match=r"broken.yaml: not valid YAML: .* line \d+"):
        load_site(path)


def test_nan_written_in_yaml_is_refused(data, tmp_path):
    d = _bad(data, _set(["cranes", 0, "base", 0], float("nan")))
    path = tmp_path / "nan.yaml"
    path.write_text(yaml.safe_dump(d))
    assert ".nan" in path.read_text()
    with pytest.raises(SiteError, match=r"cranes\[0\].base\[0\]: not a finite number"):
        load_site(path)


def test_a_missing_file_is_refused_in_one_line(tmp_path):
    with pytest.raises(SiteError, match=r"nothing\.yaml: cannot read"):
        load_site(tmp_path / "nothing.yaml")


def test_saving_leaves_no_temporary_file_behind(site, tmp_path):
    save_site(site, tmp_path / "a.yaml")
    assert [p.name for p in tmp_path.iterdir()] == ["a.yaml"]


def test_written_files_get_the_usual_permissions(site, tmp_path):
    import os

    mask = os.umask(0o022)
    try:
        path = save_site(site, tmp_path / "b.yaml")
    finally:
        os.umask(mask)
    assert oct(path.stat().st_mode & 0o777) == oct(0o644)
