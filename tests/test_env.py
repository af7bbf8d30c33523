"""The dual-crane environment: purity, determinism, batching, the lift, rewards, two traps."""

import warnings

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import liftpath.env as lenv
from liftpath.env.core import (
    TRAVEL_FADE_M,
    TRAVEL_NEAR_M,
    _way_in,
    free_bearings,
    initial_state,
    sector_on_short_way,
    slew_is_free,
)
from liftpath.env.observe import OBS_ENTRIES, OTHER_FROM, OTHER_TO
from liftpath.env.reward import PRESETS, TERMS, RewardConfig, max_step_penalty, reward_terms
from liftpath.env.types import FAR_BOX
from liftpath.operator.scripted import scripted_action
from liftpath.site.reach import inverse_kinematics
from liftpath.sweep import INTERNAL_CAP


@pytest.fixture(scope="module")
def c3():
    return lenv.make(stage="c3", n_tasks=32, seed=1)


@pytest.fixture(scope="module")
def c1_case():
    return lenv.make(stage="c1", tasks="casestudy")


def random_rollout(env, params, key, steps=60, batch=None):
    step = env.step if batch is None else jax.vmap(env.step, in_axes=(0, 0, 0, None))
    reset = env.reset if batch is None else jax.vmap(env.reset, in_axes=(0, None))

    def run(key):
        k0, key = jax.random.split(key)
        keys = k0 if batch is None else jax.random.split(k0, batch)
        _obs, state = reset(keys, params)

        def body(carry, key):
            state = carry
            ka, ks = jax.random.split(key)
            shape = (env.n_cranes, 3) if batch is None else (batch, env.n_cranes, 3)
            action = jax.random.uniform(ka, shape, minval=-1, maxval=1)
            ks = ks if batch is None else jax.random.split(ks, batch)
            obs, state, reward, term, trunc, info = step(ks, state, action, params)
            return state, (obs, reward, term, trunc, info["external_clearance"])

        return jax.lax.scan(body, state, jax.random.split(key, steps))

    return jax.jit(run)(key)


def test_the_jitted_step_is_traced_once(c3):
    env, params = c3

    @jax.jit
    @chex.assert_max_traces(n=1)
    def step(key, state, action):
        return env.step(key, state, action, params)

    _, state = env.reset(jax.random.PRNGKey(0), params)
    for i in range(3):
        _, state, *_ = step(jax.random.PRNGKey(i), state, jnp.full((2, 3), 0.3 * i))


def test_every_output_is_finite_under_random_actions(c3):
    env, params = c3
    _, (obs, reward, _, _, clearance) = random_rollout(env, params, jax.random.PRNGKey(3), 120, 16)
    for x in (obs, reward, clearance):
        assert np.all(np.isfinite(np.asarray(x)))
    assert np.all(np.abs(np.asarray(obs)) <= 1.0)
    assert obs.shape[-1] == lenv.OBS_SIZE


def test_the_same_key_gives_the_same_rollout(c3):
    env, params = c3
    a = random_rollout(env, params, jax.random.PRNGKey(7))
    b = random_rollout(env, params, jax.random.PRNGKey(7))
    c = random_rollout(env, params, jax.random.PRNGKey(8))
    chex.assert_trees_all_equal(a, b)
    assert not np.array_equal(np.asarray(a[1][0]), np.asarray(c[1][0]))


def test_vmap_over_64_environments_equals_64_single_rollouts(c3):
    env, params = c3
    key = jax.random.PRNGKey(11)
    steps = 40
    keys = jax.random.split(key, 64)
    _obs0, states = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    actions = jax.random.uniform(key, (steps, 64, 2, 3), minval=-1, maxval=1)
    step_keys = jax.random.split(jax.random.PRNGKey(5), steps * 64).reshape(steps, 64, 2)
    vstep = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None)))
    step = jax.jit(env.step)
    batched = []
    for t in range(steps):
        obs, states, reward, *_ = vstep(step_keys[t], states, actions[t], params)
        batched.append(np.asarray(reward))
    for b in (0, 17, 63):
        _, state = env.reset(keys[b], params)
        for t in range(steps):
            obs_b, state, reward, *_ = step(step_keys[t, b], state, actions[t, b], params)
            np.testing.assert_allclose(np.asarray(reward), batched[t][b], rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(np.asarray(obs_b), np.asarray(obs[b]), atol=1e-5)


def run_scripted(env, params, task, steps=600):
    state = initial_state(params, jnp.int32(task))
    step = jax.jit(env.step_no_reset)
    act = jax.jit(scripted_action)
    total, events = 0.0, []
    for _ in range(steps):
        _, state, reward, term, trunc, info = step(state, act(params, state), params)
        total += float(jnp.sum(reward))
        events += [name for name in ("attached", "released") if bool(jnp.any(info[name]))]
        if term or trunc:
            return total, events, info
    raise AssertionError("the scripted lift did not end")


def test_a_scripted_operator_completes_each_case_study_lift_in_c1(c1_case):
    env, params = c1_case
    assert params.task_table.shape[0] == 2  # 9578 with TC1, 30330 with TC2
    for task in range(2):
        total, events, info = run_scripted(env, params, task)
        assert events == ["attached", "released"]
        assert bool(info["success"]) and not bool(info["collision"])
        assert total > 0


def test_a_scripted_collision_terminates_the_episode_with_dr_c(c1_case):
    env, params = c1_case
    site_crane = lenv.resolve_site(None).cranes[0]
    state = initial_state(params, jnp.int32(0))
    # the hook 2 m west of the core's east face at 20 m: one trolley step from hitting it
    q = inverse_kinematics(site_crane, (-8.0, 0.0, 20.0))
    state = state.replace(q=state.q.at[0].set(jnp.asarray(q, jnp.float32)))
    step = jax.jit(env.step_no_reset)
    for _ in range(40):
        _, state, _reward, term, _, info = step(
            state, jnp.array([[0.0, 1.0, 0.0], [0, 0, 0]]), params
        )
        if term:
            break
    assert bool(term) and bool(info["collision"])
    terms = np.asarray(info["reward_terms"])[0]
    steps_left = params.max_steps - int(state.t)
    assert terms[TERMS.index("dr_c")] == pytest.approx(-50.0 - params.step_penalty * steps_left)
    assert int(info["nearest_obstacle"][0]) >= 0


def terms_for(**overrides):
    args = dict(
        error=jnp.zeros((2, 3)),
        action=jnp.zeros((2, 3)),
        working=jnp.array([True, True]),
        attached=jnp.array([False, False]),
        released=jnp.array([False, False]),
        external=jnp.array([5.0, 5.0]),
        external_hit=jnp.array([False, False]),
        internal=jnp.array([5.0, 5.0]),
        internal_hit=jnp.array([False, False]),
        scored=jnp.array([True, True]),
        step_budget=jnp.array(100.0),
        way=jnp.full((2, 3), 10.0),
        next_way=jnp.full((2, 3), 10.0),
    )
    config = overrides.pop("config", RewardConfig())
    args.update(overrides)
    return dict(zip(TERMS, np.asarray(reward_terms(config, **args))[0], strict=True))


def test_dr1_and_dr2_reward_pick_up_and_set_down():
    assert terms_for(attached=jnp.array([True, False]))["dr1"] == 2000
    assert terms_for(released=jnp.array([True, False]))["dr2"] == 2000
    assert terms_for()["dr1"] == 0


def test_cr1_to_cr3_are_quadratic_in_the_normalised_errors():
    t = terms_for(error=jnp.array([[jnp.pi / 2, 6.0, 10.0], [0, 0, 0]]))
    cfg = RewardConfig()
    assert t["cr1"] == pytest.approx(-cfg.c_slew * 0.25)
    assert t["cr2"] == pytest.approx(-cfg.c_trolley * 0.25)
    assert t["cr3"] == pytest.approx(-cfg.c_hoist * 0.25)


def test_cr_d_pays_half_a_point_per_axis_under_its_threshold():
    assert terms_for(error=jnp.array([[0.04, 0.4, 1.4], [0, 0, 0]]))["cr_d"] == 1.5
    assert terms_for(error=jnp.array([[0.06, 0.4, 1.6], [0, 0, 0]]))["cr_d"] == 0.5


def test_cr_c_and_cr_t_grow_as_the_clearances_drop_below_the_recommended():
    cfg = RewardConfig()
    t = terms_for(external=jnp.array([1.5, 5.0]), internal=jnp.array([3.0, 5.0]))
    assert t["cr_c"] == pytest.approx(-cfg.c_clearance * (cfg.d_recommended - 1.5))
    assert t["cr_t"] == pytest.approx(-cfg.c_internal * (cfg.d_recommended_internal - 3.0))
    assert terms_for()["cr_c"] == 0 and terms_for()["cr_t"] == 0


def test_cr_y_charges_time_and_effort_while_the_lift_is_under_way():
    cfg = RewardConfig()
    t = terms_for(action=jnp.array([[1.0, 0.0, 0.0], [0, 0, 0]]))
    assert t["cr_y"] == pytest.approx(-(cfg.c_time + cfg.c_energy / 3))
    assert terms_for(working=jnp.array([False, True]))["cr_y"] == 0


def test_dr_c_and_dr_t_charge_the_collision_and_the_step_budget():
    t = terms_for(external_hit=jnp.array([True, False]), internal_hit=jnp.array([True, False]))
    assert t["dr_c"] == pytest.approx(-50 - 100) and t["dr_t"] == pytest.approx(-50 - 100)


def test_cranes_that_are_not_scored_get_nothing():
    t = terms_for(scored=jnp.array([False, True]), attached=jnp.array([True, True]))
    assert all(v == 0 for v in t.values())


def test_ending_an_episode_by_colliding_never_pays(c3):
    """Trap 2: the collision charge exceeds any penalties that carrying on could cost."""
    env, params = c3
    _, (_, reward, term, _, _) = random_rollout(env, params, jax.random.PRNGKey(2), 200, 32)
    reward = np.asarray(reward)
    assert reward.min() >= -params.step_penalty * params.max_steps - 100 - 1e-3
    budget = max_step_penalty(RewardConfig(), 40.0, 40.0)
    assert budget > 0
    # every non-terminal step costs less than the bound
    steady = reward[~np.asarray(term)]
    assert steady.min() >= -params.step_penalty - 1e-4


def test_the_auto_reset_reads_a_precompiled_task_and_checks_nothing(c3):
    """Trap 1: resets draw from the pool; no task is generated or checked inside a step."""
    env, params = c3
    reset = jax.jit(env.reset).lower(jax.random.PRNGKey(0), params).compile()
    step = (
        jax.jit(env.step_no_reset)
        .lower(env.reset(jax.random.PRNGKey(0), params)[1], jnp.zeros((2, 3)), params)
        .compile()
    )

    def flops(compiled):
        cost = compiled.cost_analysis()
        return (cost[0] if isinstance(cost, list) else cost)["flops"]

    assert flops(reset) < 0.01 * flops(step)
    obs, state = env.reset(jax.random.PRNGKey(4), params)
    np.testing.assert_array_equal(np.asarray(obs), np.asarray(params.tasks.start_obs[state.task]))


def test_every_task_in_a_pool_starts_within_the_rules(c3):
    _, params = c3
    assert params.task_table.shape[0] == 32
    assert np.all(lenv.safe_tasks(lenv.resolve_site(None), params.tasks))


def test_modules_set_beside_a_place_are_obstacles_at_its_set_down(site):
    assert lenv.random_lift_tasks(site, "c1", 4, seed=5).neighbours is None  # none unless asked
    pool = lenv.random_lift_tasks(site, "c1", 24, seed=5, neighbours=1.0)
    boxes = np.asarray(pool.neighbours)  # (p, n, 4, 7)
    assert np.all(lenv.safe_tasks(site, pool))
    # a lift whose module has a set neighbour along its row, 0.05 m from its place
    place = np.asarray(pool.module_at_place)

    def half_x(b):  # a box's half extent along x
        return np.abs(np.cos(b[..., 6])) * b[..., 3] + np.abs(np.sin(b[..., 6])) * b[..., 4]

    apart = np.abs(boxes[..., 0] - place[:, :, None, 0])
    gap = apart - half_x(boxes) - half_x(place)[:, :, None]
    i, k, j = (int(x[0]) for x in np.nonzero(np.isclose(gap, 0.05, atol=1e-3)))
    assert np.asarray(pool.active)[i, k]
    crane = site.cranes[k]
    env, params = lenv.make_env(site, pool, first_observations=False)
    nowhere = np.broadcast_to(FAR_BOX, boxes.shape)
    _, alone = lenv.make_env(site, pool.replace(neighbours=nowhere), first_observations=False)
    toward = np.sign(boxes[i, k, j, 0] - place[i, k, 0]) * np.array([0.3, 0.0, 0.0])
    hook = np.asarray(pool.place_hook)[i, k]
    clearance = jax.jit(env.clearance)  # one compilation, not the engine op by op
    for offset, within in ((np.zeros(3), True), (toward, False)):
        q = jnp.asarray(inverse_kinematics(crane, hook + offset), jnp.float32)
        for p, with_it in ((params, within), (alone, True)):
            state = initial_state(p, jnp.int32(i))
            state = state.replace(q=state.q.at[k].set(q), loaded=state.loaded.at[k].set(True))
            clr = clearance(p, state)
            assert bool(clr.exempt[k])  # inside the set-down corridor: touching is allowed
            assert bool(clr.external_ok[k]) == with_it


def test_c1_has_one_crane_on_site_and_c2_parks_the_other():
    _, p1 = lenv.make(stage="c1", n_tasks=8)
    _, p2 = lenv.make(stage="c2", n_tasks=8)
    assert np.all(np.asarray(p1.tasks.present).sum(-1) == 1)
    assert np.all(np.asarray(p2.tasks.present).all(-1))
    assert np.all(np.asarray(p2.tasks.active).sum(-1) == 1)
    assert np.all(np.asarray(p1.tasks.start_obs)[..., OTHER_FROM:OTHER_TO] == 0)


def test_the_internal_clearance_is_observed_up_to_its_own_cap(c3):
    env, params = c3
    states = jax.vmap(lambda i: initial_state(params, i))(jnp.arange(32))
    key = jax.random.PRNGKey(3)
    lo, hi = params.cranes.q_min.at[:, 0].set(-np.pi), params.cranes.q_max.at[:, 0].set(np.pi)
    states = states.replace(q=jax.random.uniform(key, states.q.shape, minval=lo, maxval=hi))

    def looks(s):
        c = env.clearance(params, s)
        return c, env.observe(params, s, c)[0]

    clr, obs = jax.jit(jax.vmap(looks))(states)
    seen = np.asarray(obs)[..., OBS_ENTRIES.index("internal_clearance")] * INTERNAL_CAP
    internal = np.minimum(np.asarray(clr.internal), INTERNAL_CAP)  # (32, 1): one pair
    np.testing.assert_allclose(seen, np.repeat(internal, 2, -1), atol=1e-4)
    assert np.any((internal > env.plan.cap) & (internal < INTERNAL_CAP))  # beyond the 5 m cap


def test_gymnasium_check_env_passes_with_warnings_as_errors():
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    import liftpath  # noqa: F401  (registers liftpath/TowerCrane-v0)

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for stage in ("c1", "c2"):
            env = gymnasium.make("liftpath/TowerCrane-v0", stage=stage, n_tasks=8)
            check_env(env.unwrapped, skip_render_check=True)


def test_the_vector_environment_steps_a_batch():
    import gymnasium

    env = gymnasium.make_vec("liftpath/TowerCrane-v0", num_envs=4, stage="c1", n_tasks=8,
                             vectorization_mode="vector_entry_point")  # fmt: skip
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, lenv.OBS_SIZE)
    obs, reward, term, _trunc, _ = env.step(np.zeros((4, 3), np.float32))
    assert reward.shape == (4,) and term.dtype == bool and np.all(np.isfinite(obs))


def test_pettingzoo_parallel_api_test_passes_with_warnings_as_errors():
    from pettingzoo.test import parallel_api_test

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(lenv.parallel_env(stage="c3", n_tasks=8), num_cycles=100)


def test_gymnasium_refuses_stage_c3_with_a_pointer_to_pettingzoo():
    from liftpath.env.gym import TowerCraneEnv
    from liftpath.errors import LiftpathError

    with pytest.raises(LiftpathError, match="parallel_env"):
        TowerCraneEnv(stage="c3")


def test_the_direction_to_the_nearest_obstacle_points_at_it():
    from liftpath.env.observe import nearest_direction

    part = jnp.array([[0.0, 0, 0, 1, 1, 1, 1, 0], [0.0, 0, 0, 1, 1, 1, 1, 0]])
    obstacle = jnp.array([[5.0, 0, 0, 1, 1, 1, 1, 0], [4.0, 4.0, 10.0, 1, 1, 1, 1, 0]])
    direction = np.asarray(nearest_direction(part, obstacle))
    np.testing.assert_allclose(direction[0], [1, 0, 0], atol=1e-3)
    gap = np.array([2.0, 2.0, 8.0])  # corner to corner
    np.testing.assert_allclose(direction[1], gap / np.linalg.norm(gap), atol=1e-2)


def test_the_shaped_reward_pays_progress_along_the_way_in_and_the_last_metre():
    shaped = PRESETS["shaped"]
    way = jnp.array([[12.0, 0.8, 7.0], [5.0, 5.0, 5.0]])
    after = way.at[0].set(jnp.array([11.0, 0.3, 4.0]))
    t = terms_for(config=shaped, way=way, next_way=after)
    assert t["cr_p"] == pytest.approx(shaped.progress * 1.0)
    assert t["cr_f"] == pytest.approx(shaped.fine * (np.tanh(0.8) - np.tanh(0.3)), rel=1e-5)
    assert t["cr_h"] == pytest.approx(shaped.travel * 3.0)  # 3 m nearer the travel height
    paper = terms_for(way=way, next_way=way * 0.5)  # the paper's reward has none of them
    assert paper["cr_p"] == paper["cr_f"] == paper["cr_h"] == 0


def test_a_collision_costs_the_shaped_reward_a_constant():
    hit = terms_for(config=PRESETS["shaped"], external_hit=jnp.array([True, False]))
    assert hit["dr_c"] == PRESETS["shaped"].collision


def test_the_way_in_goes_through_the_approach_corridor_and_over_the_site():
    from types import SimpleNamespace

    params = SimpleNamespace(
        rules=jnp.array([0.6, 2.0, 0.5, 4.0, 0.0]),
        travel_z=jnp.array([30.0]),
        reward=RewardConfig(),
    )
    target = jnp.array([[0.0, 0.0, 10.0]])
    beside = jnp.array([[3.0, 0.0, 10.0]])  # level with the target, 3 m off: round by the top
    way, straight, under = np.asarray(_way_in(params, target, beside))[0]
    assert straight == pytest.approx(3.0)
    assert way == pytest.approx(5.0 + 4.0)
    assert under == pytest.approx(20.0 * (3.0 - TRAVEL_NEAR_M) / TRAVEL_FADE_M)  # fading in
    above = jnp.array([[0.2, 0.0, 16.0]])  # inside the corridor: straight down, no travel height
    way, _, under = np.asarray(_way_in(params, target, above))[0]
    assert (way, under) == pytest.approx((np.hypot(0.2, 6.0), 0.0))
    plumb = SimpleNamespace(**vars(params) | {"reward": RewardConfig(plumb=3.0)})
    way = np.asarray(_way_in(plumb, target, above))[0, 0]  # off the axis counts 3x more
    assert way == pytest.approx(np.hypot(0.2, 6.0) + 3.0 * 0.2)
    far = jnp.array([[40.0, 0.0, 26.0]])  # across the site: 4 m under the travel height
    assert np.asarray(_way_in(params, target, far))[0, 2] == pytest.approx(4.0)


def test_the_way_in_goes_the_long_way_round_a_parked_crane_that_blocks_the_short_one():
    from types import SimpleNamespace

    params = SimpleNamespace(
        rules=jnp.array([0.6, 2.0, 0.5, 4.0, 0.0]),
        travel_z=jnp.array([0.0]),
        reward=RewardConfig(),
    )
    q = jnp.array([[0.0, 30.0, 40.0]])  # a crane at the origin: its hook at (30, 0, 10)
    hook, target = jnp.array([[30.0, 0.0, 10.0]]), jnp.array([[0.0, 30.0, 10.0]])
    goal_q = jnp.array([[np.pi / 2, 30.0, 40.0]])
    in_the_way = (goal_q, jnp.array([[np.pi / 4, 0.1]]))  # the parked crane between them
    way = np.asarray(_way_in(params, target, hook, q, in_the_way))[0, 0]
    assert way == pytest.approx(np.hypot(30.0 * 1.5 * np.pi, 4.0) + 4.0)  # three quarters round
    behind = (goal_q, jnp.array([[-np.pi / 2, 0.1]]))  # the parked crane on the far side
    way = np.asarray(_way_in(params, target, hook, q, behind))[0, 0]
    assert way == pytest.approx(np.sqrt(30.0**2 + 30.0**2 + 4.0**2) + 4.0)  # as with none


def test_c2_tasks_carry_the_slew_sectors_that_the_parked_crane_blocks():
    env, params = lenv.make(stage="c2", n_tasks=24, seed=3)
    t = params.tasks
    free = np.asarray(free_bearings(env, params))
    rows = np.arange(24)
    k = np.argmax(np.asarray(t.active), -1)
    sectors = np.asarray(t.blocked)[rows, k]
    for leg, (start, end) in enumerate([(t.start_q, t.pick_q), (t.pick_q, t.place_q)]):
        start, end = np.asarray(start)[rows, k, 0], np.asarray(end)[rows, k, 0]
        ways = np.asarray(slew_is_free(jnp.asarray(free[rows, k, leg]), start, end))
        short = np.where(np.angle(np.exp(1j * (end - start))) >= 0, 0, 1)
        exact = ~ways[rows, short]  # the short slew passes a bearing no radius gets past
        by_sector = np.asarray(sector_on_short_way(jnp.asarray(sectors[:, leg]), start, end))
        np.testing.assert_array_equal(by_sector, exact)
    assert (sectors[..., 1] > 0).any()  # some lifts have the parked crane in their way
    assert np.all(np.asarray(t.blocked)[rows, 1 - k, :, 1] < 0)  # the parked crane has none
    _, c1 = lenv.make(stage="c1", n_tasks=8)
    assert np.all(np.asarray(c1.tasks.blocked)[..., 1] < 0)


def test_the_shaped_reward_pays_a_loaded_slew_round_the_parked_crane_not_into_it():
    env, params = lenv.make(stage="c2", n_tasks=24, seed=3, reward=PRESETS["shaped"])
    t = params.tasks
    k = np.argmax(np.asarray(t.active), -1)
    pick, place = (np.asarray(x)[np.arange(24), k, 0] for x in (t.pick_q, t.place_q))
    sector = np.asarray(t.blocked)[np.arange(24), k, 1]
    blocked = np.asarray(sector_on_short_way(jnp.asarray(sector), pick, place))
    i = int(np.flatnonzero(blocked)[0])  # a lift whose module cannot slew the short way
    state = initial_state(params, jnp.int32(i))
    state = state.replace(q=t.pick_q[i], loaded=state.loaded.at[k[i]].set(True))
    short = np.sign(np.angle(np.exp(1j * (place[i] - pick[i]))))
    progress = []
    step = jax.jit(env.step)
    for turn in (short, -short):
        action = jnp.zeros((2, 3)).at[k[i], 0].set(turn)
        info = step(jax.random.PRNGKey(0), state, action, params)[-1]
        progress.append(float(info["reward_terms"][k[i], TERMS.index("cr_p")]))
    assert progress[0] < 0 < progress[1]  # into the parked crane costs, round it pays
