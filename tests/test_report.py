"""The case-study report: the files it writes, its numbers, its lower bound and its errors."""

from __future__ import annotations

import base64
import dataclasses
import json
import math
import re
import sys

import numpy as np
import pytest

from conftest import with_shield_flags
from liftpath.cli import main
from liftpath.crane.motion import corridor_bound_time, lower_bound_time
from liftpath.liftplan import (
    ClearanceTimeline,
    CraneTrack,
    Event,
    LiftPlan,
    clearance_timeline,
    save_plan,
    scene_for_plan,
    scripted_plan,
)
from liftpath.report import build_report
from liftpath.report.html import summary_table
from liftpath.report.metrics import (
    G,
    compare_timelines,
    lift_configurations,
    summarize,
)
from liftpath.report.plots import SHIELD_COLOUR, SHIELD_LABEL, actions_figure, configuration_figure

PNGS = ("paths.png", "configuration.png", "actions.png", "clearance.png")


def run_main(monkeypatch, capsys, *args):
    """The installed entry point: exit code, stdout, stderr."""
    monkeypatch.setattr(sys, "argv", ["liftpath", *map(str, args)])
    try:
        main()
        code = 0
    except SystemExit as e:
        code = e.code or 0
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def plan(site):
    return scripted_plan(site)


@pytest.fixture(scope="module")
def plan_file(plan, tmp_path_factory):
    return save_plan(plan, tmp_path_factory.mktemp("plan") / "plan.json")


@pytest.fixture(scope="module")
def report_dir(plan_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "casestudy"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "argv", ["liftpath", "report", str(plan_file), "-o", str(out)])
        with pytest.raises(SystemExit) as info:
            main()
    assert info.value.code in (0, None)
    return out


# THE CASE-STUDY REPORT


def test_a_report_of_the_scripted_case_study_writes_every_png(report_dir):
    for name in PNGS:
        data = (report_dir / name).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n"), name
        assert len(data) > 20_000, name  # a drawn figure, not an empty canvas


def test_the_report_page_embeds_every_png_and_references_nothing_external(report_dir):
    page = (report_dir / "index.html").read_text()
    embedded = [
        base64.b64decode(m) for m in re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    ]
    assert embedded == [(report_dir / name).read_bytes() for name in PNGS]
    references = re.findall(r'(?:src|href)\s*=\s*["\']?([^"\' >]+)', page)
    assert references and all(r.startswith("data:") for r in references)
    assert not re.search(r"<script|<link|@import|url\(|https?:", page)


def test_the_report_page_shows_the_summary_table_before_the_figures(report_dir):
    page = (report_dir / "index.html").read_text()
    assert page.index('<table id="summary">') < page.index("<img")
    assert "both clearance rules hold at every time stamp" in page
    for text in ("9578", "30330", "ratio to the lower bound", "holds at all 540 stamps"):
        assert text in page


def test_the_case_study_summary_keeps_both_rules_with_its_corridor_contacts(report_dir, site):
    summary = json.loads((report_dir / "summary.json").read_text())
    assert summary["pass"] is True and summary["n_stamps"] == 540
    tc1, tc2 = summary["cranes"]
    assert (tc1["crane"], tc1["module"], tc2["crane"], tc2["module"]) == (
        "TC1",
        "9578",
        "TC2",
        "30330",
    )
    assert tc1["duration_s"] == 136.5 and tc2["duration_s"] == 248.0
    for c in (tc1, tc2):
        assert c["ratio"] > 1.0  # the scripted lift cannot beat the time-optimal bound
        assert c["min_external_m"] < site.rules.min_clearance_m  # the load meets its truck
        assert c["min_external_outside_m"] >= site.rules.min_clearance_m
        assert c["min_internal_m"] >= site.rules.min_crane_separation_m
        assert c["external_violations"] == c["internal_violations"] == 0


def test_a_second_report_into_the_same_folder_replaces_the_first(
    monkeypatch, capsys, plan_file, report_dir
):
    (report_dir / "index.html").write_text("stale")
    code, out, _ = run_main(monkeypatch, capsys, "report", plan_file, "-o", report_dir)
    assert code == 0 and "index.html" in out
    assert (report_dir / "index.html").read_text().startswith("<!DOCTYPE html>")


def test_a_failure_while_rendering_leaves_no_report_folder(monkeypatch, plan_file, tmp_path):
    from liftpath.report import plots

    def broken(*args):
        raise RuntimeError("drawing failed")

    monkeypatch.setattr(plots, "clearance_figure", broken)
    out = tmp_path / "report"
    monkeypatch.setattr(sys, "argv", ["liftpath", "report", str(plan_file), "-o", str(out)])
    with pytest.raises(RuntimeError, match="drawing failed"):
        main()
    assert not out.exists()


def test_a_plan_without_a_shield_gets_no_shield_rows_or_bands(report_dir, site, plan):
    page = (report_dir / "index.html").read_text()
    assert "shield" not in page.lower()
    summary = json.loads((report_dir / "summary.json").read_text())
    assert "shield_interventions" not in summary
    assert all("shielded_steps" not in c and "steps" not in c for c in summary["cranes"])
    fig = configuration_figure(site, plan)
    assert not [p for ax in fig.axes for p in ax.patches if p.get_label() == SHIELD_LABEL]


# A PLAN MADE WITH THE SHIELD

SHIELDED_STAMPS = (slice(40, 60), slice(100, 104))
"""TC1's flagged stamps: 24 steps, the first ending at 20 s (stamp 40) and starting at 19.5 s"""


@pytest.fixture(scope="module")
def shielded_plan(plan):
    flags = np.zeros(len(plan.cranes[0].t), bool)
    for span in SHIELDED_STAMPS:
        flags[span] = True
    return with_shield_flags(plan, flags)


@pytest.fixture(scope="module")
def shielded_report(site, shielded_plan):
    return build_report(site, shielded_plan)


def test_the_report_of_a_shielded_plan_counts_the_steps_the_shield_changed(shielded_report):
    page = shielded_report.files["index.html"].decode()
    row = re.search(r"<tr><td>steps the shield changed the command</td>(.*?)</tr>", page)
    assert row is not None
    assert re.findall(r"<td>(.*?)</td>", row.group(1)) == ["24 of 539 steps", "0 of 539 steps"]
    assert "the anti-collision shield changed a command at 24 steps" in page
    assert page.count("Cyan bands: the steps at which the anti-collision shield") == 2
    summary = json.loads(shielded_report.files["summary.json"])
    assert summary["shield_interventions"] == 24
    assert [(c["shielded_steps"], c["steps"]) for c in summary["cranes"]] == [(24, 539), (0, 539)]


def _shield_bands(fig, col):
    """The (start, end) times of the shield's bands in every panel of a crane's column."""
    from matplotlib.colors import to_rgba

    axes = np.array(fig.axes).reshape(3, -1)[:, col]
    spans = []
    for ax in axes:
        bands = [p for p in ax.patches if p.get_facecolor() == to_rgba(SHIELD_COLOUR)]
        spans.append(sorted((b.get_bbox().x0, b.get_bbox().x1) for b in bands))
    return spans


@pytest.mark.parametrize("figure", [configuration_figure, actions_figure])
def test_the_time_figures_shade_the_steps_the_shield_changed(site, shielded_plan, figure):
    fig = figure(site, shielded_plan)
    t = shielded_plan.cranes[0].t
    # each flag ends its step: stamps 40-59 flag the steps from t[39] to t[59]
    expected = [t[s.start - 1] for s in SHIELDED_STAMPS], [t[s.stop - 1] for s in SHIELDED_STAMPS]
    for spans in _shield_bands(fig, 0):
        assert len(spans) == len(SHIELDED_STAMPS)
        starts, ends = zip(*spans, strict=True)
        assert starts == pytest.approx(expected[0]) and ends == pytest.approx(expected[1])
    assert _shield_bands(fig, 1) == [[], [], []]  # TC2: the shield never changed its command
    legend = [text.get_text() for text in fig.axes[0].get_legend().get_texts()]
    assert SHIELD_LABEL in legend
    assert SHIELD_LABEL not in [x.get_text() for x in fig.axes[1].get_legend().get_texts()]


def test_the_summary_counts_a_cranes_shielded_steps_and_the_plans_interventions(site, small):
    plan, timeline, _ = small
    track = dataclasses.replace(plan.cranes[0], shielded=np.array([False, True, False, True, True]))
    for metrics, expected in (({"shield_interventions": 3}, 3), ({}, None), ({"x": 1}, None)):
        shielded = dataclasses.replace(plan, cranes=(track,), metrics=metrics)
        summary = summarize(site, shielded, timeline)
        assert summary.cranes[0].shielded_steps == 3 and summary.cranes[0].steps == 4
        assert summary.shield_interventions == expected and summary.shielded
        assert "<td>3 of 4 steps</td>" in summary_table(summary)
    odd = dataclasses.replace(plan, metrics={"shield_interventions": float("nan")})
    assert summarize(site, odd, timeline).shield_interventions is None
    plain = summarize(site, plan, timeline)
    assert plain.cranes[0].shielded_steps is None and not plain.shielded
    assert "shield" not in summary_table(plain)
    only_metric = summarize(
        site, dataclasses.replace(plan, metrics={"shield_interventions": 0}), timeline
    )
    assert only_metric.shielded and "<td>–</td></tr>" in summary_table(only_metric)


# BAD INPUT


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, r"missing\.json: cannot read: No such file"),
        ("{", r"plan\.json: not valid JSON"),
        ('{"format": "liftpath-plan/1"}', r"plan\.json: site: missing"),
        ('{"format": "liftpath-plan/9"}', r"plan\.json: format: unknown format version"),
    ],
)
def test_a_missing_or_malformed_plan_exits_2_with_one_line(
    monkeypatch, capsys, tmp_path, content, message
):
    path = tmp_path / ("missing.json" if content is None else "plan.json")
    if content is not None:
        path.write_text(content)
    out = tmp_path / "report"
    code, stdout, err = run_main(monkeypatch, capsys, "report", path, "-o", out)
    assert code == 2 and stdout == ""
    assert err.startswith("liftpath: error: ") and err.count("\n") == 1, err
    assert re.search(message, err), err
    assert not out.exists()


def test_a_plan_for_another_site_exits_2_with_one_line(monkeypatch, capsys, plan, tmp_path):
    path = save_plan(dataclasses.replace(plan, site="another site"), tmp_path / "plan.json")
    out = tmp_path / "report"
    code, _, err = run_main(monkeypatch, capsys, "report", path, "-o", out)
    assert code == 2 and err.count("\n") == 1
    assert "plan.json: site: the plan is for 'another site'" in err and "--site" in err
    assert not out.exists()


def test_a_report_into_a_file_exits_2_with_one_line(monkeypatch, capsys, plan_file, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    code, _, err = run_main(monkeypatch, capsys, "report", plan_file, "-o", blocker)
    assert code == 2 and err.count("\n") == 1 and "not a folder" in err
    assert blocker.read_text() == "not a folder"


# NUMBERS ON A SMALL CONSTRUCTED PLAN


@pytest.fixture(scope="module")
def small(site):
    """TC1 trolleys out 4 m empty-then-loaded, picks at 1 s, hoists 3 m, sets down at 3 s."""
    phi = site.crane("TC1").start[0]
    track = CraneTrack(
        crane="TC1",
        module="9578",
        t=np.array([0.0, 1.0, 2.0, 3.0, 4.0]),
        q=np.array([[phi, 10, 8], [phi, 12, 8], [phi, 14, 8], [phi, 14, 5], [phi, 14, 5]]),
        action=np.array([[0, 1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 0], [0.5, 0, 0]], float),
        loaded=np.array([False, True, True, False, False]),
        events=(Event("pick", 1.0, "9578"), Event("release", 3.0, "9578")),
    )
    plan = LiftPlan(site=site.name, method="hand", dt=1.0, cranes=(track,))
    timeline = ClearanceTimeline(
        t=track.t,
        crane_ids=("TC1", "TC2"),
        external=np.array([[5.0, 0.9, 0.4, 0.7, 2.0], [9.0] * 5]),
        nearest=(("A", "B", "C", "D", "E"), ("F",) * 5),
        external_part=(("jib", "load", "load", "hook", "rope"), ("jib",) * 5),
        external_ok=np.array([[True, True, False, True, True], [True] * 5]),
        pairs=(("TC1", "TC2"),),
        internal=np.array([[10.0, 3.0, 1.5, 2.5, 0.5]]),
        internal_parts=((("jib", "jib"),) * 5,),
        internal_ok=np.array([[True, True, False, True, False]]),
        min_clearance_m=0.6,
        min_crane_separation_m=2.0,
    )
    corridor = np.array([[False, False, True, False, False], [False] * 5])
    return plan, timeline, summarize(site, plan, timeline, corridor)


def test_the_summary_of_a_small_plan_equals_a_hand_computation(site, small):
    plan, _, summary = small
    c = summary.cranes[0]
    assert c.duration_s == 3.0  # first stamp to set-down
    assert c.path_m == pytest.approx(2 + 2 + 3)  # trolley 2 m, 2 m, then the hook rises 3 m
    assert c.loaded_path_m == pytest.approx(2 + 3)  # from the pick (1 s) to the set-down (3 s)
    assert c.control_effort_s == pytest.approx(1 + 1 + 1)  # the last stamp drives nothing
    assert c.hoist_work_mj == pytest.approx(24_500 * G * 3 / 1e6)  # 24.5 t raised 3 m
    q_pick, q_place = lift_configurations(site, plan.cranes[0])
    crane, rules = site.crane("TC1"), site.rules
    bound = lower_bound_time(crane, plan.cranes[0].q[0], q_pick, q_place)
    assert c.lower_bound_s == pytest.approx(bound) and c.ratio == pytest.approx(3.0 / bound)
    corridor = corridor_bound_time(
        crane,
        plan.cranes[0].q[0],
        q_pick,
        q_place,
        rules.corridor_height_m,
        rules.corridor_radius_m,
    )
    assert c.corridor_bound_s == pytest.approx(corridor) and corridor > bound
    assert c.corridor_ratio == pytest.approx(3.0 / corridor)


def test_the_summary_takes_the_least_clearances_between_pick_and_set_down(small):
    _, _, summary = small
    c = summary.cranes[0]
    assert c.min_external_m == 0.4 and c.min_external_where == "load / C, 2.0 s"
    assert c.min_external_outside_m == 0.7  # the 0.4 m stamp is inside the corridor
    assert c.min_internal_m == 1.5  # the 0.5 m at 4 s is after the set-down


def test_the_summary_counts_the_stamps_at_which_a_rule_breaks(small):
    _, _, summary = small
    c = summary.cranes[0]
    assert (c.external_violations, c.internal_violations) == (1, 2)
    assert summary.passes is False
    assert summary.stored_timeline.startswith("absent")


def test_a_stored_timeline_that_disagrees_with_the_engine_is_flagged(site, plan):
    engine = clearance_timeline(scene_for_plan(site, plan), plan)
    assert compare_timelines(engine, engine) == "agrees with the clearance engine"
    flipped = engine.external_ok.copy()
    flipped[0, :3] = ~flipped[0, :3]
    stored = dataclasses.replace(engine, external_ok=flipped)
    assert compare_timelines(stored, engine) == "disagrees: other rule verdicts at 3 time stamps"


# THE TIME-OPTIMAL LOWER BOUND


@pytest.fixture
def slow_crane(site):
    return dataclasses.replace(
        site.crane("TC1"), max_speed=(0.1, 1.0, 0.5), max_accel=(0.05, 0.5, 0.25)
    )


def test_the_lower_bound_of_a_lift_equals_a_hand_computation(slow_crane):
    q_start, q_pick, q_place = (2.0, 10.0, 10.0), (3.0, 12.0, 10.25), (-3.0, 2.0, 10.25)
    # start -> pick: slew 1 rad, trapezoid: 1/0.1 + 0.1/0.05 = 12 s; trolley 2 m, just reaches
    # top speed: 2*sqrt(2/0.5) = 4 s; hoist 0.25 m, triangle: 2*sqrt(0.25/0.25) = 2 s -> 12 s.
    # pick -> place: slew 2π - 6 rad the short way: 4.83 s (62 s the long way); trolley 10 m:
    # 10/1 + 1/0.5 = 12 s; hoist 0 -> 12 s.
    assert lower_bound_time(slow_crane, q_start, q_pick, q_place) == pytest.approx(24.0)


def test_the_lower_bound_of_a_short_slew_is_a_triangle_profile(slow_crane):
    q = np.array([0.0, 10.0, 10.0])
    assert lower_bound_time(slow_crane, q, q, q) == 0.0
    short = np.array([0.05, 10.0, 10.0])  # slew 0.05 rad, below v²/a = 0.2 rad: never at top speed
    assert lower_bound_time(slow_crane, q, short, short) == pytest.approx(2 * math.sqrt(1.0))
