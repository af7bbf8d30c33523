"""The scripted operator inside the residual policy: its rules about the other crane, the C2
tasks it is given, and the stage that hands on its best policy."""

import json

import jax
import numpy as np
import pytest

import liftpath.env as lenv
from liftpath.env.core import slew_reachable
from liftpath.env.observe import OBS_SIZE
from liftpath.env.tasks import _pool, _task
from liftpath.learn.config import config_from_dict
from liftpath.learn.evaluate import network_policy, run_episodes, scripted_policy, summarise
from liftpath.learn.runner import Curriculum
from liftpath.operator import rules as operator
from liftpath.policy import checkpoint
from liftpath.policy import networks as nn
from liftpath.site.casestudy import case_study

# One pytest worker runs this file: its module fixture builds a C2 task pool (about 18 s).
pytestmark = pytest.mark.xdist_group("prior")

EPISODES = 128


@pytest.fixture(scope="module")
def c2():
    return lenv.make(stage="c2", n_tasks=EPISODES, seed=1000005, max_steps=500)


def prior_only(params):
    """An untrained residual policy with its correction switched off: the operator alone."""
    nets = nn.init_networks(
        jax.random.PRNGKey(0), 2, OBS_SIZE, (8, 8), -1.6, operator.prior_constants(params.cranes)
    )
    nets["actor"] = [(w * 0, b * 0) for w, b in nets["actor"]]
    return nets, nn.init_stats(2, OBS_SIZE)


def test_the_prior_lifts_beside_a_parked_crane_where_the_plain_operator_collides(c2):
    env, params = c2
    plain = summarise(params, run_episodes(env, params, scripted_policy, params, EPISODES))
    prior = summarise(
        params, run_episodes(env, params, network_policy, prior_only(params), EPISODES)
    )
    print(
        f"C2 success: plain operator {plain['success_rate']:.3f}, prior {prior['success_rate']:.3f}"
    )
    assert plain["collision_rate"] > 0.3
    assert prior["success_rate"] >= 0.95 and prior["collision_rate"] <= 0.05


def _tc1_lift_beside_tc2(tc2_hook_depth: float) -> np.ndarray:
    """One C2 task: TC1 lifts its module while TC2 is parked with its rope 8 m from TC1's mast,
    on the line between the masts, with its hook ``tc2_hook_depth`` under its jib."""
    site = case_study()
    module = next(m for m in site.modules if m.crane == "TC1")
    (ax, ay), (bx, by) = site.cranes[0].base, site.cranes[1].base
    towards_tc1 = np.arctan2(ay - by, ax - bx)
    trolley = np.hypot(ax - bx, ay - by) - 8.0
    start = np.array([site.cranes[0].start, [towards_tc1, trolley, tc2_hook_depth]])
    return slew_reachable(
        site, _pool([_task(site, [module, None], start, [True, False], [True] * 2)])
    )


def test_a_rope_inside_the_counter_jibs_reach_leaves_no_way_round():
    assert not _tc1_lift_beside_tc2(15.0)[0]  # hanging through TC1's jib level: both ways shut
    assert _tc1_lift_beside_tc2(3.0)[0]  # raised above TC1's jib: nothing in the way


def test_the_prior_travels_under_the_other_jib_only_where_it_is_near(c2):
    _, params = c2
    constants = operator.prior_constants(params.cranes)
    c = jax.tree_util.tree_map(lambda x: x[1], constants)  # TC2, the upper crane
    dx, dy = np.asarray(params.cranes.base[0] - params.cranes.base[1])
    to_tc1 = np.arctan2(dy, dx)
    obs = np.zeros(OBS_SIZE, np.float32)
    obs[0], obs[1] = np.sin(to_tc1), np.cos(to_tc1)  # TC2's jib points at TC1's mast,
    obs[2] = 20.0 / float(c["r_max"])  # its hook 20 m out: over TC1's jib if TC1 points back
    obs[3], obs[9] = 0.1, 0.5  # 4.3 m deep, its target 21.5 m deeper
    obs[10], obs[12], obs[16] = 1.0, 1.0, 1.0  # loaded, nothing underneath, TC1 on site
    obs[26] = np.hypot(dx, dy) / 100.0  # TC1's mast, straight ahead along TC2's jib
    for tc1_slew, expected in ((to_tc1 + np.pi, "under_depth"), (to_tc1, "h_min")):
        obs[17], obs[18] = np.sin(tc1_slew), np.cos(tc1_slew)
        assert float(operator.travel_depth(c, obs)) == pytest.approx(float(c[expected]), abs=1e-4)


def test_a_stage_hands_on_the_best_policy_its_checks_saw(tmp_path):
    config = config_from_dict(
        {
            "n_tasks": 8,
            "eval_episodes": 8,
            "max_steps": 120,
            "updates_per_chunk": 2,
            "eval_every_steps": 1,
            "ppo": {"num_envs": 8, "num_steps": 8, "num_minibatches": 2, "hidden": [8, 8]},
            "stages": {"c1": {"success": 1.01, "max_env_steps": 640}},
        }
    )
    Curriculum(config, tmp_path, ["c1"]).run()
    summary = json.loads((tmp_path / "c1" / "summary.json").read_text())
    checkpoint_meta = json.loads((tmp_path / "c1" / "policy" / "policy.json").read_text())
    _, arrays = checkpoint.read(tmp_path / "checkpoint.npz")
    success = checkpoint.extras(arrays)["evals/success"]
    assert len(success) == 1 + 5  # the start and each of the 5 chunks
    assert summary["held_out"]["success_rate"] == pytest.approx(float(np.max(success)))
    assert checkpoint_meta["held_out"] == summary["held_out"]
