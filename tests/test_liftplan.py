"""Lift plans: the liftpath-plan/1 file, its schema errors, the clearance timeline, the script."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from liftpath.errors import LiftpathError
from liftpath.liftplan import (
    FORMAT,
    PLAN_SCHEMA,
    clearance_timeline,
    load_plan,
    plan_to_dict,
    sample_track,
    save_plan,
    scene_for_plan,
    scripted_plan,
)
from liftpath.site.casestudy import case_study
from liftpath.site.reach import forward_kinematics, hook_point_for


@pytest.fixture(scope="module")
def site():
    return case_study()


@pytest.fixture(scope="module")
def plan(site):
    plan = scripted_plan(site)
    return dataclasses.replace(plan, clearance=clearance_timeline(scene_for_plan(site, plan), plan))


def write(tmp_path, data, name="plan.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


def test_a_saved_plan_loads_back_equal(plan, tmp_path):
    back = load_plan(save_plan(plan, tmp_path / "plan.json"))
    assert (back.site, back.method, back.dt, back.metrics) == (
        plan.site,
        plan.method,
        plan.dt,
        plan.metrics,
    )
    for a, b in zip(plan.cranes, back.cranes, strict=True):
        assert (a.crane, a.module, a.events) == (b.crane, b.module, b.events)
        np.testing.assert_allclose(b.t, a.t)
        np.testing.assert_allclose(b.q, a.q, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(b.action, a.action)
        np.testing.assert_array_equal(b.loaded, a.loaded)
    ca, cb = plan.clearance, back.clearance
    np.testing.assert_array_equal(cb.external, ca.external)
    np.testing.assert_array_equal(cb.internal_ok, ca.internal_ok)
    assert (cb.nearest, cb.internal_parts, cb.pairs) == (ca.nearest, ca.internal_parts, ca.pairs)


def test_the_file_states_slew_in_degrees_with_units_in_the_field_names(plan, tmp_path):
    data = json.loads(save_plan(plan, tmp_path / "plan.json").read_text())
    crane = data["cranes"][0]
    assert data["format"] == FORMAT == PLAN_SCHEMA["properties"]["format"]["const"]
    assert set(crane["q"]) == {"slew_deg", "trolley_m", "hook_m"}
    assert crane["q"]["slew_deg"][0] == pytest.approx(math.degrees(plan.cranes[0].q[0, 0]))
    assert "t_s" in crane and "dt_s" in data and "clearance_m" in data["clearance"]["internal"][0]


def test_saving_a_plan_with_a_nan_is_refused_and_writes_nothing(plan, tmp_path):
    track = plan.cranes[0]
    q = track.q.copy()
    q[3, 1] = np.nan
    bad = dataclasses.replace(plan, cranes=(dataclasses.replace(track, q=q), *plan.cranes[1:]))
    with pytest.raises(LiftpathError, match="not finite"):
        save_plan(bad, tmp_path / "plan.json")
    assert list(tmp_path.iterdir()) == []


def _mutate(plan, change):
    data = plan_to_dict(plan)
    change(data)
    return data


BAD_FILES = [
    (lambda d: d.pop("dt_s"), r"dt_s: missing"),
    (lambda d: d.update(format="liftpath-plan/9"), r"format: unknown format version"),
    (lambda d: d["cranes"][0]["q"].update(slew_deg="fast"), r"cranes\[0\]\.q\.slew_deg: must be"),
    (
        lambda d: d["cranes"][1]["action"]["hoist"].__setitem__(5, 1.5),
        r"hoist\[5\]: must be <= 1 \(got 1.5\)",
    ),
    (lambda d: d["cranes"][0]["q"]["hook_m"].pop(), r"cranes\[0\]\.q\.hook_m: \d+ values for"),
    (lambda d: d["cranes"][0]["t_s"].__setitem__(2, 0.0), r"cranes\[0\]\.t_s\[2\]: time stamps"),
    (lambda d: d["cranes"][0]["events"][0].update(kind="drop"), r"kind: must be one of pick"),
    (lambda d: d["cranes"][0].update(colour="red"), r"cranes\[0\]\.colour: unknown field"),
    (lambda d: d["cranes"][1].update(id="TC1"), r"crane ids must be unique"),
    (
        lambda d: d["cranes"][1]["events"][0].update(module="9578"),
        r"events\[0\]\.module: '9578' is not the module it lifts now",
    ),
    (lambda d: d["cranes"][0]["events"][1].update(t_s=1e4), r"events\[1\]\.t_s: .* outside"),
    (lambda d: d["clearance"]["external"][0]["ok"].pop(), r"clearance\.external\[0\]\.ok: "),
]


@pytest.mark.parametrize(("change", "message"), BAD_FILES)
def test_a_bad_plan_file_gives_one_line_naming_the_file_and_the_field(
    plan, tmp_path, change, message
):
    path = write(tmp_path, _mutate(plan, change))
    with pytest.raises(LiftpathError, match=message) as info:
        load_plan(path)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and "\n" not in text


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{not json", r"not valid JSON: .* line 1 column 2"),
        ('{"format": NaN}', r"not a finite number: NaN"),
        ("[1, 2]", r"not a liftpath plan: the top level must be a mapping"),
    ],
)
def test_a_file_that_is_not_a_plan_gives_one_line(tmp_path, text, message):
    with pytest.raises(LiftpathError, match=message):
        load_plan(write(tmp_path, text))


def test_a_missing_plan_file_gives_one_line(tmp_path):
    with pytest.raises(LiftpathError, match=r"nothing\.json: cannot read: No such file"):
        load_plan(tmp_path / "nothing.json")


def test_the_timeline_equals_the_scene_query_at_every_sampled_step(site, plan):
    scene = scene_for_plan(site, plan)
    tl = plan.clearance
    steps = [0, 100, 200, 290, len(tl.t) - 1]
    steps += [int(np.argmin(tl.external[0])), int(np.argmin(tl.internal[0]))]
    for i in steps:
        q = np.stack([c.q[i] for c in plan.cranes])
        loaded = np.array([c.loaded[i] for c in plan.cranes])
        direct = scene.query(q, loaded)
        np.testing.assert_allclose(tl.external[:, i], np.asarray(direct.external), atol=1e-5)
        np.testing.assert_allclose(tl.internal[:, i], np.asarray(direct.internal), atol=1e-5)
        np.testing.assert_array_equal(tl.external_ok[:, i], np.asarray(direct.external_ok))
        names = [
            scene.obstacle_ids[int(j)] if j >= 0 else f"{scene.crane_ids[k]}.mast"
            for k, j in enumerate(direct.external_obstacle)
        ]
        assert [tl.nearest[k][i] for k in range(len(names))] == names


def test_the_timeline_refuses_a_scene_lifting_other_modules(site, plan):
    from liftpath.scene import Scene

    other = dataclasses.replace(site, current_lifts=())
    with pytest.raises(LiftpathError, match="build it with scene_for_plan"):
        clearance_timeline(Scene.from_site(other), plan)


def test_a_plan_for_another_site_is_refused(site, plan):
    with pytest.raises(LiftpathError, match=r"site: the plan is for"):
        scene_for_plan(dataclasses.replace(site, name="elsewhere"), plan)


def test_sampling_between_time_stamps_slews_the_short_way_round():
    from liftpath.liftplan import CraneTrack

    track = CraneTrack(
        crane="TC1",
        module=None,
        t=np.array([0.0, 1.0]),
        q=np.array([[math.radians(170), 10, 5], [math.radians(-170), 12, 5]]),
        action=np.zeros((2, 3)),
        loaded=np.array([False, True]),
    )
    q, loaded = sample_track(track, np.array([0.5, 0.99, 2.0]))
    assert abs(abs(math.degrees(q[0, 0])) - 180) < 1e-9 and q[0, 1] == pytest.approx(11)
    assert list(loaded) == [False, False, True]


def test_the_scripted_plan_picks_and_releases_each_module_at_its_points(site, plan):
    for track in plan.cranes:
        crane, module = site.crane(track.crane), site.module(track.module)
        assert [e.kind for e in track.events] == ["pick", "release"]
        for event, pose, limit in zip(
            track.events,
            (module.pick, module.place),
            (crane.attach_distance, crane.release_distance),
            strict=True,
        ):
            i = int(np.searchsorted(track.t, event.t))
            hook = forward_kinematics(crane, tuple(track.q[i]))
            assert np.linalg.norm(hook - hook_point_for(crane, module, pose)) <= limit
        pick, release = (int(np.searchsorted(track.t, e.t)) for e in track.events)
        assert not track.loaded[:pick].any() and track.loaded[pick:release].all()
        assert not track.loaded[release:].any()


def test_the_scripted_plan_keeps_every_drive_within_its_speed_limit(site, plan):
    for track in plan.cranes:
        crane = site.crane(track.crane)
        dq = np.diff(track.q, axis=0)
        dq[:, 0] = (dq[:, 0] + np.pi) % (2 * np.pi) - np.pi
        speed = np.abs(dq) / np.diff(track.t)[:, None]
        assert np.all(speed <= np.asarray(crane.max_speed) * (1 + 1e-5))
        assert np.all(np.abs(track.action) <= 1.0)


def test_the_case_study_script_keeps_the_rules_by_the_clearance_timeline(plan):
    tl = plan.clearance
    assert tl.external_ok.all() and tl.internal_ok.all()
    assert tl.internal.min() >= tl.min_crane_separation_m
