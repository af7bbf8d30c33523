"""Lifts that start part-way along their way (the start-state curriculum)."""

import jax
import jax.numpy as jnp
import numpy as np

from liftpath.env import core
from liftpath.env.core import initial_state, task_fields
from liftpath.env.factory import make
from liftpath.learn.starts import CLOSE_EXTERNAL_M, CLOSE_INTERNAL_M, along_the_way
from liftpath.operator.scripted import scripted_action


def _starts(env, params):
    """Every task's first state, its task's fields, its clearance and first observation (one
    jitted program: run op by op, the clearance engine costs tens of seconds)."""

    @jax.jit
    def looks(params):
        def one(i):
            s = initial_state(params, i)
            clr = env.clearance(params, s)
            return s, task_fields(s), clr, env.observe(params, s, clr)[0]

        return jax.vmap(one)(jnp.arange(params.task_table.shape[0]))

    return looks(params)


def test_moved_starts_keep_the_rules_and_carry_the_module_after_the_pick_up():
    env, params = make(stage="c1", n_tasks=48, seed=5)
    moved = along_the_way(env, params, 1.0, jax.random.PRNGKey(0))
    states, fields, clr, first = _starts(env, moved)
    active = np.asarray(fields.active)
    loaded = np.asarray(states.loaded)
    assert loaded[active].mean() > 0.3  # three legs of five carry the module
    assert not loaded[~active].any()
    present = np.asarray(fields.present)
    assert np.all(np.asarray(clr.external_ok) | ~present)
    # the stored first observations are the moved states' own
    np.testing.assert_allclose(moved.tasks.start_obs, first, atol=1e-4)  # 1 cm differences
    assert np.asarray(moved.tasks.start_obs[..., 10])[active].mean() > 0.3  # "carries" entry


def test_moved_starts_take_their_first_observations_through_make_envs_program(monkeypatch):
    # one trace of the first observations serves a pool and its moved starts: the pool make_env
    # builds and the moved one have one tree and one abstract value per leaf
    env, params = make(stage="c1", n_tasks=12, seed=7)
    traces = []

    def counted(params, task):
        traces.append(task)
        return initial_state(params, task)

    monkeypatch.setattr(core, "initial_state", counted)
    moved = along_the_way(env, params, 0.5, jax.random.PRNGKey(2), close=0.5)
    assert traces == []
    assert jax.tree_util.tree_structure(moved) == jax.tree_util.tree_structure(params)


def test_no_moved_starts_leaves_the_pool_as_it_was():
    env, params = make(stage="c1", n_tasks=8, seed=5)
    assert along_the_way(env, params, 0.0, jax.random.PRNGKey(0)) is params
    half = along_the_way(env, params, 0.5, jax.random.PRNGKey(0))
    same = np.all(np.asarray(half.tasks.start_q) == np.asarray(params.tasks.start_q), (1, 2))
    assert 0 < same.sum() < 8


def test_close_starts_keep_the_rules_with_little_to_spare():
    env, params = make(stage="c2", n_tasks=48, seed=5)
    close = along_the_way(env, params, 0.0, jax.random.PRNGKey(0), close=1.0)
    states, fields, clr, first = _starts(env, close)
    active = np.asarray(fields.active)
    moved = np.any(np.asarray(close.tasks.start_q) != np.asarray(params.tasks.start_q), (1, 2))
    assert moved.mean() > 0.5  # most tasks find a close start in CLOSE_TRIES
    rules = np.asarray(close.rules)
    external = np.where(active, np.asarray(clr.external), np.inf).min(1)
    internal = np.asarray(clr.internal).min(1)
    near = (external < rules[0] + CLOSE_EXTERNAL_M) | (internal < rules[1] + CLOSE_INTERNAL_M)
    assert near[moved].all()
    assert np.asarray(clr.external_ok)[active].all() and np.asarray(clr.internal_ok).all()
    assert not np.asarray(states.loaded).any()
    parked = ~active & np.asarray(params.tasks.present)
    np.testing.assert_array_equal(  # only the lifting crane moves
        np.asarray(close.tasks.start_q)[parked], np.asarray(params.tasks.start_q)[parked]
    )
    np.testing.assert_allclose(close.tasks.start_obs, first, atol=1e-4)


def test_the_scripted_operator_finishes_lifts_from_moved_starts():
    env, params = make(stage="c1", n_tasks=16, seed=9)
    moved = along_the_way(env, params, 1.0, jax.random.PRNGKey(1))
    states = _starts(env, moved)[0]
    step = jax.jit(jax.vmap(env.step_no_reset, in_axes=(0, 0, None)))
    act = jax.jit(jax.vmap(scripted_action, in_axes=(None, 0)))
    over = success = np.zeros(16, bool)
    for _ in range(moved.max_steps):
        _, states, _, term, trunc, info = step(states, act(moved, states), moved)
        success = success | (~over & np.asarray(info["success"]))
        over = over | np.asarray(term | trunc)
        if over.all():
            break
    assert success.all()


def test_every_chunk_draws_its_own_starts_from_the_stage_pool(tmp_path):
    from liftpath.learn.config import CurriculumConfig
    from liftpath.learn.runner import Curriculum

    curriculum = Curriculum(CurriculumConfig(n_tasks=16, mid_lift_starts=0.5), tmp_path, ["c1"])
    lanes, pools = curriculum._lanes("c1", 0, 16)
    first, second, again = (curriculum._starts("c1", lanes, pools, 0, c) for c in (0, 1, 0))
    for pool, a, b, c in zip(pools.lanes, first.lanes, second.lanes, again.lanes, strict=True):
        original = np.asarray(pool.tasks.start_q)
        qa, qb = np.asarray(a.tasks.start_q), np.asarray(b.tasks.start_q)
        assert not np.array_equal(qa, qb)  # fresh starts for the next chunk ...
        assert np.array_equal(qa, np.asarray(c.tasks.start_q))  # ... the same on a rerun
        kept = np.all(qb == original, (1, 2))
        assert 0 < kept.sum() < len(kept)  # drawn from the pool's own starts, not the last ones


def test_gated_close_starts_wait_for_the_weakest_crane(tmp_path):
    from liftpath.learn.config import CurriculumConfig
    from liftpath.learn.runner import Curriculum, _StageRun, _weakest_crane

    config = CurriculumConfig(n_tasks=16, mid_lift_starts=0.0, close_starts=1.0)
    curriculum = Curriculum(config, tmp_path, ["c1"])
    lanes, pools = curriculum._lanes("c1", 0, 16)

    def moved(gate: float) -> float:
        drawn = curriculum._starts("c1", lanes, pools, 0, 0, close_gate=gate)
        pool, lane = pools.lanes[0], drawn.lanes[0]
        changed = np.asarray(lane.tasks.start_q) != np.asarray(pool.tasks.start_q)
        return np.any(changed, (1, 2)).mean()

    assert moved(0.0) == 0.0 and moved(1.0) > 0.5
    run = _StageRun(stage="c1", results={}, gated=True)
    assert run.gate() == 0.0  # no check yet: no close starts
    summary = {"success_rate": 0.5, "success_by_crane": [0.9, None]}
    run.evals["weakest_crane"] += [_weakest_crane(summary), 0.2]
    assert run.gate() == 0.2 and _weakest_crane(summary) == 0.9
    assert _weakest_crane(summary | {"success_by_crane": [0.85, 0.0]}) == 0.0
    assert _StageRun(stage="c2", results={}).gate() == 1.0  # handed a policy on: all of them
