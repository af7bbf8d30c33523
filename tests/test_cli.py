"""The command line: outputs, exit statuses and one-line errors."""

import json

import pytest
import yaml

from conftest import run_cli as run


def test_site_casestudy_writes_a_file_that_validates(monkeypatch, capsys, tmp_path):
    path = tmp_path / "site.yaml"
    assert run(monkeypatch, capsys, "site", "casestudy", "-o", str(path))[0] == 0
    code, out, _ = run(monkeypatch, capsys, "site", "validate", str(path))
    assert code == 0 and "ok" in out and "58 obstacles" in out


def test_site_casestudy_can_write_another_storey(monkeypatch, capsys, tmp_path):
    path = tmp_path / "s12.json"
    assert run(monkeypatch, capsys, "site", "casestudy", "--storey", "12", "-o", str(path))[0] == 0
    assert "storey 12 in progress" in json.loads(path.read_text())["name"]


def test_site_validate_exits_2_with_one_line_on_a_bad_file(monkeypatch, capsys, tmp_path):
    path = tmp_path / "site.yaml"
    run(monkeypatch, capsys, "site", "casestudy", "-o", str(path))
    data = yaml.safe_load(path.read_text())
    data["modules"][0]["crane"] = "TC7"
    path.write_text(yaml.safe_dump(data))
    code, out, err = run(monkeypatch, capsys, "site", "validate", str(path))
    assert code == 2 and out == ""
    assert err.strip().count("\n") == 0
    assert "site.yaml: modules[0].crane: unknown crane 'TC7'" in err


def test_site_schema_prints_the_json_schema(monkeypatch, capsys):
    code, out, _ = run(monkeypatch, capsys, "site", "schema")
    assert code == 0 and json.loads(out)["title"] == "liftpath-site/1"


def test_clearance_json_names_obstacles_parts_and_verdicts(monkeypatch, capsys):
    code, out, _ = run(
        monkeypatch, capsys, "clearance", "--q", "TC1=30,20,10", "--q", "TC2=225,30,20", "--json"
    )
    report = json.loads(out)
    assert code == 0
    assert [c["id"] for c in report["cranes"]] == ["TC1", "TC2"]
    assert report["cranes"][0]["q"]["slew_deg"] == pytest.approx(30)
    assert {"external_clearance_m", "nearest_obstacle", "closest_part", "external_ok"} <= set(
        report["cranes"][0]
    )
    assert report["internal"][0]["cranes"] == ["TC1", "TC2"]
    assert report["verdict"] in ("pass", "fail")


def test_clearance_text_shows_the_tables(monkeypatch, capsys):
    code, out, _ = run(monkeypatch, capsys, "clearance", "--loaded", "TC1")
    assert code == 0 and "External clearance" in out and "Internal clearance" in out
    assert "9578" in out and "verdict: pass" in out


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("TC1=30,20", "expected CRANE=SLEW_DEG,TROLLEY_M,HOOK_M"),
        ("TC3=30,20,10", "unknown crane 'TC3'"),
        ("TC1=30,nan,10", "values must be finite"),
        ("TC1=30,60,10", "trolley 60 m is outside 2.5-41 m"),
        ("TC1=a,b,c", "values must be numbers"),
    ],
)
def test_clearance_refuses_bad_configurations_in_one_line(monkeypatch, capsys, value, message):
    code, _, err = run(monkeypatch, capsys, "clearance", "--q", value)
    assert code == 2 and message in err and err.strip().count("\n") == 0


def test_demo_writes_the_site_and_reports_the_start_clearances(monkeypatch, capsys, tmp_path):
    code, out, _ = run(monkeypatch, capsys, "demo", "-o", str(tmp_path))
    assert code == 0
    assert (tmp_path / "casestudy.site.yaml").exists()
    assert "verdict: pass" in out
