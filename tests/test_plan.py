import json

import numpy as np
import pytest
from typer.testing import CliRunner

from liftpath.cli import app
from liftpath.env.observe import OBS_SIZE
from liftpath.evaluate.run import run_method
from liftpath.liftplan import load_plan
from liftpath.plan.lift import PlanConfig
from liftpath.plan.methods import METHODS, MethodResult, register, standing_plan
from liftpath.site.reach import forward_kinematics, hook_point_for


@pytest.fixture(scope="module")
def astar_single(site):
    return run_method(site, ("9578",), "astar", PlanConfig(budget_s=8), {})


def _check_events(site, plan):
    for track in plan.cranes:
        if track.module is None:
            assert not track.loaded.any() and not track.events
            continue
        crane, module = site.crane(track.crane), site.module(track.module)
        for event in track.events:
            pose = module.pick if event.kind == "pick" else module.place
            i = int(np.argmin(np.abs(track.t - event.t)))
            hook = forward_kinematics(crane, tuple(track.q[i]))
            limit = crane.attach_distance if event.kind == "pick" else crane.release_distance
            assert np.linalg.norm(hook - hook_point_for(crane, module, pose)) <= limit


def test_astar_plans_the_case_study_lift_and_every_rule_holds(site, astar_single):
    result = astar_single
    assert result.ok, result.reason
    m = result.plan.metrics
    assert m["status"] == "planned" and m["rules_ok"]
    assert [e.kind for e in result.plan.cranes[0].events] == ["pick", "release"]
    _check_events(site, result.plan)
    c = m["cranes"]["TC1"]
    assert c["time_ratio"] >= 1.0  # never faster than the time-optimal lower bound
    assert c["corridor_ratio"] >= 1.0  # nor than the bound that counts its corridors
    assert c["corridor_bound_s"] > c["lower_bound_s"]
    assert m["lifts"]["9578"]["min_travel_clearance_m"] >= site.rules.min_clearance_m


def test_the_plan_file_round_trips(tmp_path, astar_single):
    from liftpath.liftplan import save_plan

    path = save_plan(astar_single.plan, tmp_path / "p.json")
    back = load_plan(path)
    assert back.method == "astar" and back.metrics["status"] == "planned"
    assert np.allclose(back.cranes[0].q, astar_single.plan.cranes[0].q)


def test_a_sampling_plan_repeats_with_its_seed(site):
    def plan(seed: int) -> np.ndarray:
        result = run_method(site, ("30330",), "rrtconnect", PlanConfig(budget_s=5, seed=seed), {})
        assert result.ok, result.reason
        return result.plan.cranes[1].q

    first = plan(0)
    assert np.array_equal(plan(0), first)  # OMPL draws the same samples
    assert not np.array_equal(plan(1), first)


@pytest.mark.parametrize("method", ["rrtconnect", "ga"])
def test_sampling_planners_plan_safely_or_say_they_failed(site, method):
    result = run_method(site, ("30330",), method, PlanConfig(budget_s=5), {})
    if result.ok:
        assert result.plan.metrics["rules_ok"]
        _check_events(site, result.plan)
    else:
        assert result.plan.metrics["status"] == "failed" and result.reason


@pytest.mark.slow
def test_the_current_lifts_are_planned_together_and_the_cranes_keep_apart(site):
    result = run_method(site, tuple(site.current_lifts), "astar", PlanConfig(budget_s=10), {})
    assert result.ok, result.reason
    m = result.plan.metrics
    assert m["min_internal_clearance_m"] >= site.rules.min_crane_separation_m
    assert {t.crane for t in result.plan.cranes} == {"TC1", "TC2"}


def test_a_lift_that_cannot_be_planned_is_a_failure_not_a_path(site):
    result = run_method(site, ("9578",), "astar", PlanConfig(budget_s=0.05), {})
    assert not result.ok
    assert result.plan.metrics["status"] == "failed"
    assert len(result.plan.cranes[0].t) == 1  # the crane stands at its start


def test_the_ga_scores_a_population_as_it_scores_each_of_its_individuals(site):
    import time

    from liftpath.plan import ga
    from liftpath.plan.coordinate import _checkers
    from liftpath.plan.lift import LegProblem, lift_points

    module = site.current_lifts[0]
    k = site.crane_index(site.module(module).crane)
    rest = np.array([c.start for c in site.cranes], float)
    _, loaded = _checkers(site, tuple(site.current_lifts), k, rest, ())
    pts = lift_points(site, site.cranes[k], module)
    deadline = time.perf_counter() + 60.0
    problem = LegProblem(loaded, k, pts.pre_pick, pts.pre_place, deadline, PlanConfig())
    rng = np.random.default_rng(0)
    seeds = ga._seeds(problem, 4)  # the straight line and the three-phase lift
    span = problem.bounds()[:, 1] - problem.bounds()[:, 0]
    genes = ga._clip(problem, seeds[rng.integers(0, 2, 24)] + rng.normal(0, 0.1, (24, 4, 3)) * span)
    fitness, safe = ga.evaluate(problem, genes)
    assert 0 < safe.sum() < len(genes)  # both kinds, or the comparison below proves little
    for i in range(len(genes)):
        alone, alone_safe = ga.evaluate(problem, genes[i : i + 1])
        assert alone_safe[0] == safe[i]
        assert alone[0] == pytest.approx(fitness[i], rel=1e-9)


def test_methods_are_pluggable(site):
    @register("standstill")
    def standstill(site, modules, config, options):
        return MethodResult(standing_plan(site, modules, "standstill"), False, "by design", 0.0)

    try:
        result = run_method(site, ("9578",), "standstill", PlanConfig(), {})
        assert not result.ok and result.plan.method == "standstill"
    finally:
        METHODS.pop("standstill")


def test_rl_rolls_out_a_policy_callable_through_the_environment(site):
    calls = []

    def still(obs):
        calls.append(obs.shape)
        return np.zeros((obs.shape[0], 3))

    result = run_method(site, ("9578",), "rl", PlanConfig(), {"policy": still})
    assert calls[0] == (2, OBS_SIZE) and not result.ok and "time limit" in result.reason
    assert [t.crane for t in result.plan.cranes] == ["TC1", "TC2"]
    assert result.plan.metrics["status"] == "failed"


def test_the_jitted_rollout_plans_what_the_step_by_step_one_plans(site):
    from liftpath.plan.rl import load_policy, rollout_plan

    bundled = load_policy("bundled", 2)
    assert bundled.jax_policy is not None  # ONNX models beside the networks they came from

    def onnx_only(obs):  # the same ONNX models, stepped through onnxruntime
        return bundled(obs)

    lifts = tuple(site.current_lifts)
    fast, ok, _, _ = rollout_plan(site, lifts, bundled)
    slow, ok_slow, _, _ = rollout_plan(site, lifts, onnx_only)
    assert ok and ok_slow
    for a, b in zip(fast.cranes, slow.cranes, strict=True):
        assert [(e.kind, e.t) for e in a.events] == [(e.kind, e.t) for e in b.events]
        np.testing.assert_allclose(a.q, b.q, atol=1e-3)


runner = CliRunner()


def test_plan_with_a_folder_that_holds_no_policy_is_a_one_line_error(tmp_path, capsys):
    import sys

    from liftpath.cli import main

    argv = sys.argv
    empty = tmp_path / "no-policy"
    empty.mkdir()
    sys.argv = [
        "liftpath",
        "plan",
        "--method",
        "rl",
        "--policy",
        str(empty),
        "-o",
        str(tmp_path / "p.json"),
    ]
    try:
        with pytest.raises(SystemExit) as e:
            main()
    finally:
        sys.argv = argv
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "no trained policy" in err and "\n" not in err
    assert not (tmp_path / "p.json").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--module", "nope"], "no module 'nope'"),
        (["--module", "9578", "--module", "M07-N00"], "one lift per crane"),
        (["--method", "dijkstra"], "unknown method"),
        (["--budget", "0"], "--budget"),
    ],
)
def test_bad_plan_options_are_one_line_errors(tmp_path, args, message):
    result = runner.invoke(app, ["plan", *args, "-o", str(tmp_path / "p.json")])
    assert result.exit_code != 0 and message in str(result.exception)


def test_the_benchmark_writes_a_table_for_every_method(tmp_path):
    result = runner.invoke(
        app,
        [
            "benchmark",
            "--methods",
            "rl,astar",
            "--lifts",
            "1",
            "--budget",
            "1",
            "-o",
            str(tmp_path),
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads((tmp_path / "benchmark.json").read_text())
    labels = [r["label"] for r in data["rows"]]
    assert labels == ["rl", "astar"]  # the rl row runs the bundled trained policies
    md = (tmp_path / "benchmark.md").read_text()
    assert "| method |" in md and "ratio to lower bound" in md and "ratio to best known" in md
    # the best known time of each lift is one of the methods' own: nobody beats it
    assert set(data["best_known"]) == set(data["tasks"][0])
    assert {b["method"] for b in data["best_known"].values()} <= {"rl", "astar"}
    ratios = [r["best_known_ratio"] for r in data["rows"] if r["success_rate"] > 0]
    assert ratios and min(ratios) >= 1.0 - 1e-9


def test_the_joint_planner_moves_both_cranes_at_once_and_keeps_them_apart(site):
    result = run_method(site, tuple(site.current_lifts), "joint", PlanConfig(budget_s=5), {})
    if not result.ok:  # a sampling planner may miss on a loaded machine; it must say so
        assert result.plan.metrics["status"] == "failed" and result.reason
        return
    m = result.plan.metrics
    assert m["rules_ok"] and m["min_internal_clearance_m"] >= site.rules.min_crane_separation_m
    _check_events(site, result.plan)
    from liftpath.liftplan import plan_times, sample_track

    t = plan_times(result.plan)
    moving = [
        np.any(np.abs(np.diff(sample_track(tr, t)[0], axis=0)) > 1e-6, 1)
        for tr in result.plan.cranes
    ]
    assert (moving[0] & moving[1]).any()  # they travel at the same time


def test_a_failed_lift_exits_1_and_its_plan_file_says_so(tmp_path):
    out = tmp_path / "p.json"
    result = runner.invoke(app, ["plan", "--module", "9578", "--budget", "0.01", "-o", str(out)])
    assert result.exit_code == 1 and "could not plan" in result.output
    plan = load_plan(out)
    assert plan.metrics["status"] == "failed" and plan.metrics["reason"]
