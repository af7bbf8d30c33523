"""Training lanes: each crane's own environment in C1 and C2, the same MDP as the dual-crane one."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import run_cli
from liftpath.env.core import initial_state, make_env
from liftpath.env.observe import OBS_SIZE
from liftpath.env.tasks import random_lift_tasks
from liftpath.errors import LiftpathError
from liftpath.learn.config import CurriculumConfig, config_from_dict, with_step_budget
from liftpath.learn.lanes import alone, stage_lanes
from liftpath.learn.ppo import PPO, PPOConfig

SMALL = PPOConfig(num_envs=16, num_steps=8, num_minibatches=2, update_epochs=1, hidden=(8, 8))


@pytest.fixture(scope="module")
def c1_lanes():
    return stage_lanes(None, "c1", 12, 3, max_steps=60)


def test_c1_gives_each_crane_a_lane_of_its_own_crane_alone(c1_lanes):
    lanes, params = c1_lanes
    assert [lane.env.n_cranes for lane in lanes.lanes] == [1, 1]
    assert [lane.slots for lane in lanes.lanes] == [(0,), (1,)]
    assert lanes.counts_episodes() == (True, True)
    assert sum(p.task_table.shape[0] for p in params.lanes) == 12
    assert params.cranes.base.shape == (2, 2)  # the site's cranes, for the residual's prior


def test_c2_lanes_share_the_dual_crane_environment_and_c3_has_one_lane():
    lanes, params = stage_lanes(None, "c2", 8, 1)
    assert [lane.slots for lane in lanes.lanes] == [(0,), (1,)]
    assert all(lane.env.n_cranes == 2 for lane in lanes.lanes)
    for k, p in enumerate(params.lanes):
        assert (
            np.asarray(p.tasks.active)[:, k].all()
            and not np.asarray(p.tasks.active)[:, 1 - k].any()
        )
    lanes, params = stage_lanes(None, "c3", 8, 1)
    assert len(lanes.lanes) == 1 and lanes.lanes[0].slots == (0, 1)


def test_rehearsal_mixes_the_earlier_stages_lifts_into_a_stages_lanes():
    _, params = stage_lanes(None, "c3", 12, 1, rehearse=0.5)
    (pool,) = params.lanes
    active, present = np.asarray(pool.tasks.active), np.asarray(pool.tasks.present)
    assert active.shape[0] == 12
    assert active.all(1).sum() == 6  # C3: both cranes lift
    c2 = ~active.all(1) & present.all(1)  # one crane lifts beside the other, parked
    c1 = ~present.all(1)  # one crane alone on site
    assert c2.sum() == 3 and c1.sum() == 3 and active.any(1).all()
    assert config_from_dict({"stages": {"c3": {"rehearse": 0.5}}}).stages["c3"].rehearse == 0.5
    with pytest.raises(LiftpathError, match="rehearse"):
        config_from_dict({"stages": {"c3": {"rehearse": 1.0}}})


def test_a_crane_alone_steps_as_in_the_dual_crane_environment_with_the_other_absent(site):
    tasks = random_lift_tasks(site, "c1", 6, seed=11)
    dual_env, dual = make_env(site, tasks, max_steps=40)
    k = int(np.flatnonzero(np.asarray(tasks.active[0]))[0])
    rows = np.flatnonzero(np.asarray(tasks.active)[:, k])
    own = jax.tree_util.tree_map(lambda x: x[rows][:, k : k + 1], tasks)
    one_env, one = make_env(alone(site, k), own, max_steps=40)
    np.testing.assert_allclose(one.tasks.start_obs[:, 0], dual.tasks.start_obs[rows, k], atol=1e-6)
    step_dual = jax.jit(dual_env.step_no_reset)
    step_one = jax.jit(one_env.step_no_reset)
    s_dual, s_one = initial_state(dual, rows[0]), initial_state(one, 0)
    actions = jax.random.uniform(jax.random.PRNGKey(5), (40, 3), minval=-1, maxval=1)
    for a in actions:
        o_d, s_dual, r_d, term_d, _, info_d = step_dual(
            s_dual, jnp.zeros((2, 3)).at[k].set(a), dual
        )
        o_o, s_one, r_o, term_o, _, info_o = step_one(s_one, a[None], one)
        np.testing.assert_allclose(o_o[0], o_d[k], atol=1e-5)
        np.testing.assert_allclose(float(r_o[0]), float(r_d[k]), rtol=1e-5, atol=1e-4)
        assert bool(term_o) == bool(term_d) and bool(info_o["collision"]) == bool(
            info_d["collision"]
        )
        if bool(term_d):
            break


def test_a_ppo_update_on_lanes_trains_each_network_on_its_own_crane(c1_lanes):
    lanes, params = c1_lanes
    ppo = PPO(SMALL, lanes)
    ts = ppo.init(jax.random.PRNGKey(0), params)
    assert ppo.rows == 8 * 8 and ts.obs.shape == (8, 2, OBS_SIZE)
    assert bool(jnp.all(ppo._mask(ts.env_state)))  # every row of either lane is its crane's
    after, metrics = jax.jit(ppo.update)(ts, params)
    for k in range(2):  # both cranes' networks learned from their own lane's rows
        before_w = ts.nets["actor"][0][0][k]
        assert not np.allclose(before_w, after.nets["actor"][0][0][k])
    assert all(np.isfinite(np.asarray(v)).all() for v in metrics.values())


def test_a_step_budget_sets_every_stage_budget_and_minimum():
    config = with_step_budget(CurriculumConfig(), 12345)
    assert all(s.max_env_steps == s.min_env_steps == 12345 for s in config.stages.values())


def test_train_with_max_env_steps_reports_where_the_time_went(monkeypatch, capsys, tmp_path):
    out = tmp_path / "run"
    code, _, err = run_cli(
        monkeypatch, capsys, "train", "--stage", "c1", "--config", "configs/tiny.yaml",
        "--max-env-steps", "500", "-o", str(out),
    )  # fmt: skip
    assert code == 0, err
    summary = json.loads((out / "c1" / "summary.json").read_text())
    assert summary["env_steps"] == 512  # one chunk: 2 updates of 16 environments x 16 steps
    for key in ("wall_s", "train_s", "eval_s", "compile_s"):
        assert summary[key] >= 0.0
    assert summary["train_s"] + summary["eval_s"] + summary["compile_s"] <= summary["wall_s"]
    assert summary["train_steps_per_second"] > summary["steps_per_second"]
    assert "training" in err and "compiling" in err
