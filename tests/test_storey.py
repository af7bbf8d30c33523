"""The whole storey: every module lifted by both cranes, sequenced, in one plan."""

import dataclasses
import json

import numpy as np
import pytest

from conftest import SMALL_STOREY, run_cli, storey_of
from liftpath.errors import LiftpathError
from liftpath.liftplan import lifted_modules, load_plan, plan_clearance, plan_to_dict
from liftpath.plan.storey import far_side_first, storey_modules
from liftpath.report.build import build_report
from liftpath.report.metrics import storey_summary
from liftpath.site.io import save_site
from liftpath.site.model import Pose

# One pytest worker runs this file and test_viewer: their session fixture plans the storey once.
pytestmark = pytest.mark.xdist_group("storey")


def test_each_crane_sets_its_far_side_first(site):
    _, modules = storey_modules(site, None)
    order = far_side_first(site, modules)
    assert order["TC1"][0] == "M07-N00" and order["TC2"][0] == "M07-S18"
    for crane, sequence in order.items():
        assert sorted(sequence) == sorted(m.id for m in modules if m.crane == crane)
        reach = [
            np.hypot(*np.subtract(site.module(m).place.position, site.module(m).pick.position)[:2])
            for m in sequence
        ]
        assert np.all(np.diff(reach) <= 0.5), (crane, sequence)


def test_the_storey_sets_every_module_in_its_order_and_keeps_both_rules(storey):
    site, plan, printed = storey
    assert "4 modules" in printed and "0 violations" in printed
    order = far_side_first(site, storey_modules(site, 7)[1])
    for track in plan.cranes:
        assert lifted_modules(track) == order[track.crane]
        kinds = [e.kind for e in track.events]
        assert kinds == ["pick", "release"] * len(order[track.crane])
        times = [e.t for e in track.events]
        assert np.all(np.diff(times) > 0)
    m = plan.metrics
    assert m["modules"] == 4 and m["violations"] == 0
    assert m["makespan_s"] >= m["makespan_corridor_bound_s"] > m["makespan_lower_bound_s"] > 0
    for lift in m["sequence"]:  # never faster than its vertical approaches allow
        assert lift["release_s"] - lift["start_s"] >= lift["corridor_bound_s"] > 0
    timeline = plan_clearance(site, plan)
    assert timeline.external_ok.all() and timeline.internal_ok.all()
    assert timeline.internal.min() >= site.rules.min_crane_separation_m


def test_a_set_module_is_an_obstacle_to_the_lifts_after_it(storey):
    site, plan, _ = storey
    timeline = plan_clearance(site, plan)
    first = plan.track("TC1").events[1]  # TC1 sets M07-N00 down, then sets M07-N01 beside it
    k = timeline.crane_ids.index("TC1")
    nearest = np.array(timeline.nearest[k])
    assert f"{first.module}@place" not in nearest[timeline.t < first.t]
    assert f"{first.module}@place" in nearest[timeline.t > first.t]


def test_the_report_recomputes_the_storeys_figures_from_the_tracks(storey):
    site, plan, _ = storey
    recomputed = storey_summary(site, plan)
    for key in ("makespan_s", "makespan_lower_bound_s", "makespan_corridor_bound_s"):
        assert recomputed[key] == pytest.approx(plan.metrics[key], abs=0.01)
    for crane, c in plan.metrics["cranes"].items():
        for key in ("busy_s", "waiting_s", "lower_bound_s", "corridor_bound_s"):
            assert recomputed["cranes"][crane][key] == pytest.approx(c[key], abs=0.6)
    report = build_report(site, plan)
    assert "gantt.png" in report.files and report.summary.passes
    assert json.loads(report.files["summary.json"])["storey"]["modules"] == 4


def test_a_plan_file_must_set_a_module_down_before_the_next_pick(storey, tmp_path):
    _, plan, _ = storey
    data = plan_to_dict(plan)
    events = data["cranes"][0]["events"]
    events[1], events[2] = events[2], events[1]  # pick, pick, release, release
    events[1]["t_s"], events[2]["t_s"] = events[2]["t_s"], events[1]["t_s"]
    path = tmp_path / "bad.plan.json"
    path.write_text(json.dumps(data))
    with pytest.raises(LiftpathError, match=r"events\[\d\]"):
        load_plan(path)


def _moved(site, module_id, **poses):
    return dataclasses.replace(
        site,
        modules=tuple(
            dataclasses.replace(m, **poses) if m.id == module_id else m for m in site.modules
        ),
    )


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda s: s, "--storey 99: the site has no module to lift there"),
        (
            lambda s: _moved(s, "M07-N01", place=s.module("M07-N00").place),
            "module M07-N01: its place overlaps module M07-N00's",
        ),
        (
            lambda s: _moved(s, "M07-N01", place=Pose((-14.6, -5.0, 18.6))),
            "module M07-N01: its place is occupied by M07-S05",
        ),
        (
            lambda s: _moved(s, "M07-S18", place=Pose((200.0, 0.0, 18.6))),
            "modules[0].place: crane TC2 cannot reach",
        ),
    ],
)
def test_bad_storeys_get_one_line_naming_what_is_wrong(
    site, tmp_path, monkeypatch, capsys, change, message
):
    path = save_site(change(storey_of(site, SMALL_STOREY)), tmp_path / "site.json")
    storey = "99" if "99" in message else "7"
    code, _, err = run_cli(
        monkeypatch, capsys, "plan-storey", str(path), "--storey", storey, "-o", str(tmp_path / "p")
    )
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "p").exists()


def test_plan_storey_names_the_methods_it_plans_with(monkeypatch, capsys, tmp_path):
    code, _, err = run_cli(monkeypatch, capsys, "plan-storey", "--method", "joint")
    assert code == 2 and "astar, rrtstar, ga, rl" in err


def test_plan_storey_rl_rolls_every_lift_out_by_the_policy(site, tmp_path, monkeypatch, capsys):
    from liftpath.site.reach import forward_kinematics, hook_point_for

    small = storey_of(site, ("M07-N00", "M07-S18"))  # each crane's first set-down
    path, plan_file = save_site(small, tmp_path / "site.json"), tmp_path / "rl.plan.json"
    code, out, err = run_cli(
        monkeypatch,
        capsys,
        "plan-storey",
        str(path),
        "--storey",
        "7",
        "--method",
        "rl",
        "-o",
        str(plan_file),
    )
    assert code == 0, out + err
    assert "2 modules" in out and "0 violations" in out
    plan = load_plan(plan_file)
    assert plan.method == "rl" and plan.metrics["violations"] == 0
    for track in plan.cranes:
        crane, (release,) = small.crane(track.crane), track.events[1::2]
        module = small.module(release.module)
        i = int(np.searchsorted(track.t, release.t))
        hook = forward_kinematics(crane, track.q[i])
        place = hook_point_for(crane, module, module.place)
        assert np.linalg.norm(hook - place) <= crane.release_distance + 1e-6
        assert track.loaded[i - 1] and not track.loaded[i]
