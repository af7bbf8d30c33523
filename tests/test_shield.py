"""The anti-collision shield: safe states stay safe whatever is commanded, and it earns its keep."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import run_cli
from liftpath.env.core import commanded, initial_state, task_fields
from liftpath.env.factory import make
from liftpath.env.types import ShieldMemory
from liftpath.learn.evaluate import random_policy, run_episodes, summarise
from liftpath.shield import (
    _back_off,
    _choose,
    _envelopes,
    _options,
    _queried_test,
    _quick_test,
    _slow_down,
    envelope,
    shield_command,
    shielded,
)


@pytest.fixture(scope="module")
def guarded(site):
    env, params = make(site=site, stage="c3", n_tasks=32, seed=3)
    return env, shielded(env, site), params


def remembered(senv, params, s):
    """``s`` with its clearances in the shield's memory, as a step leaves them (the quick test
    then has them to go by)."""
    clr = senv.clearance(params, s)
    seen = s.shield.seeing(s.t, s.q, clr.external, clr.exempt, clr.internal)
    return s.replace(shield=seen)


@pytest.fixture(scope="module")
def checks(guarded):
    """Jitted: a state from draws, whether it is safe, and one shielded step from it."""
    env, senv, params = guarded
    tasks = params.tasks
    brake = jnp.zeros((2, 3))

    @jax.jit
    def state_at(task, along, offset, speed, loaded, remember=False):
        s = initial_state(params, task)
        # somewhere on the way start -> pick -> place, nudged: near the site and the other crane
        legs = jnp.where(
            along[:, None] < 1.0,
            tasks.start_q[task] + along[:, None] * (tasks.pick_q[task] - tasks.start_q[task]),
            tasks.pick_q[task]
            + (along[:, None] - 1.0) * (tasks.place_q[task] - tasks.pick_q[task]),
        )
        q = jnp.clip(legs + offset, params.cranes.q_min, params.cranes.q_max)
        v = speed * params.cranes.v_max
        s = s.replace(q=q, v=v, loaded=loaded & (along >= 1.0))
        return jax.lax.cond(remember, lambda: remembered(senv, params, s), lambda: s)

    @jax.jit
    def is_safe(s):
        clr = senv.clearance(params, s)
        ok_now = jnp.all(clr.external_ok) & jnp.all(clr.internal_ok)
        return ok_now & envelope(senv, params, s, brake)[0]

    @jax.jit
    def shielded_step(s, action):
        command, s2, _ = shield_command(senv, params, s, action)
        _, moved, _, _, _, info = env.step_no_reset(s2, command, params)
        return moved, info["collision"], command

    @jax.jit
    def plain_step(s, action):
        return env.step_no_reset(s, action, params)[1]

    return state_at, is_safe, shielded_step, plain_step


unit = st.floats(-1.0, 1.0, allow_nan=False, width=32)
draws = st.tuples(
    st.integers(0, 31),
    st.lists(st.floats(0.0, 2.0, width=32), min_size=2, max_size=2),
    st.lists(unit, min_size=6, max_size=6),
    st.lists(unit, min_size=6, max_size=6),
    st.lists(st.booleans(), min_size=2, max_size=2),
    st.lists(unit, min_size=6, max_size=6),
    st.booleans(),
)


@settings(max_examples=150)
@given(draws)
def test_from_any_safe_state_and_any_command_the_shielded_next_state_is_safe(checks, draw):
    state_at, is_safe, shielded_step, _ = checks
    task, along, offset, speed, loaded, action, remember = draw
    offset = np.asarray(offset, np.float32).reshape(2, 3) * np.array([0.3, 4.0, 4.0], np.float32)
    s = state_at(
        jnp.int32(task),
        jnp.asarray(along),
        jnp.asarray(offset),
        jnp.asarray(speed).reshape(2, 3),
        jnp.asarray(loaded),
        jnp.asarray(remember),
    )
    if not bool(is_safe(s)):
        return  # the property speaks of safe states only
    moved, collided, command = shielded_step(s, jnp.asarray(action).reshape(2, 3))
    assert not bool(collided)
    assert bool(is_safe(moved))
    assert bool(jnp.all(jnp.abs(command) <= 1.0))


def test_without_the_shield_random_commands_lead_safe_states_out_of_safety(checks):
    """The property above is not empty: the draws give safe states, and from them unshielded
    commands often reach states from which no braking keeps the rules."""
    state_at, is_safe, _, plain_step = checks
    rng = np.random.default_rng(0)
    safe, lost = 0, 0
    for _ in range(200):
        s = state_at(
            jnp.int32(rng.integers(32)),
            jnp.asarray(rng.uniform(0.0, 2.0, 2), jnp.float32),
            jnp.asarray(rng.uniform(-1, 1, (2, 3)) * [0.3, 4.0, 4.0], jnp.float32),
            jnp.asarray(rng.uniform(-1, 1, (2, 3)), jnp.float32),
            jnp.asarray(rng.random(2) < 0.5),
        )
        if bool(is_safe(s)):
            safe += 1
            action = jnp.sign(jnp.asarray(rng.uniform(-1, 1, (2, 3)), jnp.float32))
            lost += not bool(is_safe(plain_step(s, action)))
    assert safe >= 50
    assert lost > 0


def test_two_simulations_judge_every_option_as_its_own_whole_envelope_does(guarded):
    """The shield checks only what the commands change (``_envelopes``). On the states that
    shielded random commands visit, where braking keeps the rules, each option's verdict is the
    one its whole joint envelope gives."""
    _, senv, params = guarded
    step = jax.vmap(senv.step_no_reset, in_axes=(0, 0, None))

    def verdicts(s, wanted):
        whole = jax.vmap(lambda c: envelope(senv, params, s, c)[0])(_options(wanted)[:-1])
        return whole, _envelopes(senv, params, s, wanted)

    @jax.jit
    def compare(key):
        first = jax.vmap(lambda i: initial_state(params, i % 32))(jnp.arange(64))

        def visit(s, k):
            commands = jax.random.uniform(k, (64, 2, 3), minval=-1.0, maxval=1.0)
            return step(s, commands, params)[1], s

        _, states = jax.lax.scan(visit, first, jax.random.split(key, 60))
        states = jax.tree_util.tree_map(lambda x: x.reshape(-1, *x.shape[2:]), states)
        wanted = jnp.sign(jax.random.uniform(key, (states.q.shape[0], 2, 3), minval=-1.0))
        return jax.vmap(verdicts)(states, wanted)

    whole, fast = (np.asarray(x) for x in compare(jax.random.PRNGKey(5)))
    np.testing.assert_array_equal(fast, whole)
    assert (~whole[:, 0]).mean() > 0.01  # the commands together are sometimes refused,
    assert (~whole[:, 1:]).any(axis=0).all()  # and each crane's alone sometimes


def test_the_quick_checks_choose_what_checking_every_option_exactly_chooses(guarded, monkeypatch):
    """Random commands from the same starts, through the shield as it runs (the quick test, the
    queries only where it fails, gathered in chunks) and through exact checks of every option
    at every step: the same commands at every step. Where the quick test passes, the exact
    envelope of the commands keeps every rule with at least the test's bound as its margin;
    where the first steps' queries pass, it keeps every rule."""
    import liftpath.shield

    monkeypatch.setattr(liftpath.shield, "CHUNK", 16)  # 64 environments: gathered in chunks
    _, senv, params = guarded
    exact = dataclasses.replace(senv, guard=dataclasses.replace(senv.guard, quick=False))
    first = jax.vmap(lambda i: initial_state(params, i % 32))(jnp.arange(64))

    def rollout(env):
        step = jax.vmap(env.step, in_axes=(0, 0, 0, None))

        def visit(s, k):
            commands = jax.random.uniform(k, (64, 2, 3), minval=-1.0, maxval=1.0)
            out = step(jax.random.split(k, 64), s, commands, params)
            return out[1], (s, commands, out[5]["shield_command"])

        return jax.lax.scan(visit, first, jax.random.split(jax.random.PRNGKey(2), 40))[1]

    def bounds(s, action):
        wanted = commanded(s, action)
        clear, bound = _quick_test(senv, params, s, wanted)
        ok, margin = envelope(senv, params, s, wanted)
        queried = [_queried_test(senv, k, params, s, wanted) for k in (1, 3)]
        return clear, bound, ok, margin, _envelopes(senv, params, s, wanted), jnp.stack(queried)

    states, actions, quick = jax.jit(rollout, static_argnums=0)(senv)
    _, _, checked = jax.jit(rollout, static_argnums=0)(exact)
    np.testing.assert_array_equal(np.asarray(quick), np.asarray(checked))
    flat = jax.tree_util.tree_map(lambda x: x.reshape(-1, *x.shape[2:]), (states, actions))
    out = (np.asarray(x) for x in jax.jit(jax.vmap(bounds))(*flat))
    clear, bound, ok, margin, safe, queried = out
    assert 0.2 < clear.mean() < 0.95  # each way taken often
    assert ok[clear].all() and (margin[clear] >= bound[clear] - 1e-4).all()
    assert (bound[clear] > 0).all()
    for passes in queried.T:  # each decides some of what the quick test leaves, never wrongly
        assert ok[passes].all() and (passes & ~clear).sum() > 0 and (~passes & ok).sum() > 0
    assert (~safe[:, 0] & ~clear).sum() > 0  # and the commands together sometimes refused


def test_the_cranes_alone_are_checked_against_the_other_cranes_resting_module(guarded):
    _, senv, params = guarded
    s = initial_state(params, jnp.int32(0))
    module = np.asarray(task_fields(s).module_at_pick)[1]  # on TowerCrane2's truck
    offset = module[:2] - np.asarray(params.cranes.base)[0]
    depth = float(params.cranes.jib_z[0]) - float(module[2])  # TowerCrane1's hook in it
    q = s.q.at[0].set(jnp.array([np.arctan2(offset[1], offset[0]), np.hypot(*offset), depth]))
    through = s.replace(q=q)
    assert not bool(senv.internal_clearance(params, through)[2][0])
    lifted = through.replace(loaded=jnp.array([False, True]))  # on TowerCrane2's hook instead
    assert bool(senv.internal_clearance(params, lifted)[2][0])


def test_random_commands_collide_without_the_shield_and_never_with_it(guarded):
    env, senv, params = guarded
    key = jax.random.PRNGKey(7)
    plain = summarise(params, run_episodes(env, params, random_policy, key, 64))
    guarded_run = summarise(params, run_episodes(senv, params, random_policy, key, 64))
    assert plain["collision_rate"] > 0.1
    assert guarded_run["collision_rate"] == 0.0
    assert guarded_run["shield_interventions"] > 0
    assert guarded_run["min_external_clearance_outside_m"] >= 0.6 - 1e-4
    assert guarded_run["min_internal_clearance_m"] >= 2.0 - 1e-4


def test_where_either_crane_could_move_alone_the_one_with_right_of_way_moves(guarded, site):
    _, senv, params = guarded
    s = initial_state(params, jnp.int32(0))
    either = jnp.array([False, True, True])  # both together unsafe, each alone safe
    loaded_second = s.replace(loaded=jnp.array([False, True]))
    assert int(_choose(senv.guard, params, s, either)) == 1  # nobody loaded: crane 1 first
    assert int(_choose(senv.guard, params, loaded_second, either)) == 2
    by_id = dataclasses.replace(
        senv.guard, rules=dataclasses.replace(senv.guard.rules, priority="id")
    )
    assert int(_choose(by_id, params, loaded_second, either)) == 1
    assert int(_choose(senv.guard, params, s, jnp.array([False, False, True]))) == 2
    assert int(_choose(senv.guard, params, s, jnp.array([False, False, False]))) == 3


def test_when_both_cranes_stand_held_the_one_without_right_of_way_backs_off(guarded):
    _, senv, params = guarded
    s = initial_state(params, jnp.int32(0)).replace(loaded=jnp.array([True, False]))
    mem = ShieldMemory.fresh(2).replace(held=jnp.array([True, True]))
    asked = jnp.array([[0.5, 0.0, 0.0], [-0.4, 0.2, 0.0]])
    out = _back_off(senv.guard, params, s, mem, asked, jnp.array([True, True]))
    assert out.backing.tolist() == [0, senv.guard.rules.back_off_steps]
    np.testing.assert_allclose(out.retreat[1], -asked[1])
    moving = s.replace(v=s.v.at[0, 0].set(0.01))
    still_moving = _back_off(senv.guard, params, moving, mem, asked, jnp.array([True, True]))
    assert still_moving.backing.tolist() == [0, 0]


def test_the_slow_down_zone_scales_commands_by_the_clearances_last_measured(guarded):
    _, senv, params = guarded
    zone = senv.guard.rules
    s = initial_state(params, jnp.int32(0))
    assert np.allclose(_slow_down(senv, params, s), zone.slow_down_speed)  # before a first step
    mem = s.shield.seeing(s.t, s.q, jnp.array([0.6 + 1.0, 9.0]), jnp.array([False, False]), 15.0)
    half = zone.slow_down_speed + (1 - zone.slow_down_speed) / 2  # 1 m into the 2 m zone
    np.testing.assert_allclose(_slow_down(senv, params, s.replace(shield=mem))[:, 0], [half, 1])
    near = mem.replace(seen_apart=jnp.float32(2.0 + 0.5))  # the cranes 0.5 m beyond the 2 m rule
    expected = zone.slow_down_speed + (1 - zone.slow_down_speed) * 0.25
    np.testing.assert_allclose(_slow_down(senv, params, s.replace(shield=near))[:, 0], expected)
    corridor = mem.seeing(s.t, s.q, jnp.array([0.1, 9.0]), jnp.array([True, False]), 15.0)
    np.testing.assert_allclose(_slow_down(senv, params, s.replace(shield=corridor)), 1.0)
    moved = s.replace(shield=mem, t=s.t + 1)  # measured at another step: not this state's
    assert np.allclose(_slow_down(senv, params, moved), zone.slow_down_speed)


def test_evaluate_random_with_the_shield_reports_its_interventions(monkeypatch, capsys):
    import json

    args = ["evaluate", "--policy", "random", "--stage", "c3", "--episodes", "16", "--json"]
    code, out, _ = run_cli(monkeypatch, capsys, *args, "--shield")
    assert code == 0
    result = json.loads(out)
    assert result["shield"] is True and result["policy"] == "random"
    assert result["collision_rate"] == 0.0
    assert 0 < result["shield_interventions"] <= result["steps"]


def test_plan_rl_with_the_shield_records_where_it_intervened(monkeypatch, capsys, tmp_path):
    from liftpath.liftplan import load_plan

    path = tmp_path / "plan.json"
    args = ["plan", "--method", "rl", "--policy", "scripted", "--shield", "-o", str(path)]
    code, out, _ = run_cli(monkeypatch, capsys, *args)
    assert code == 0, out
    plan = load_plan(path)
    flags = [track.shielded for track in plan.cranes]
    assert all(
        f is not None and len(f) == len(t.t) for f, t in zip(flags, plan.cranes, strict=True)
    )
    steps = np.any(np.stack(flags), 0)
    assert plan.metrics["shield_interventions"] == int(np.sum(steps)) > 0
    assert plan.metrics["rules_ok"]


def test_a_training_config_takes_the_shield_as_true_or_false(tmp_path):
    from liftpath.errors import LiftpathError
    from liftpath.learn.config import load_config

    path = tmp_path / "c.yaml"
    path.write_text("shield: true\n")
    assert load_config(path).shield is True
    path.write_text("shield: 3\n")
    with pytest.raises(LiftpathError, match="shield must be true or false"):
        load_config(path)


def test_site_files_carry_the_shield_zones_and_refuse_bad_ones(site, tmp_path):
    import yaml

    from liftpath.errors import SiteError
    from liftpath.site.io import load_site, site_to_dict

    data = site_to_dict(site)
    data["rules"]["shield"] |= {"stop_margin_m": 0.2, "priority": "lower"}
    path = tmp_path / "site.yaml"
    path.write_text(yaml.safe_dump(data))
    rules = load_site(path).rules.shield
    assert (rules.stop_margin_m, rules.priority, rules.slow_down_m) == (0.2, "lower", 2.0)
    data["rules"]["shield"]["priority"] = "sideways"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(SiteError, match="priority"):
        load_site(path)


def test_a_plan_tracked_through_the_shield_records_where_it_intervened(site):
    from liftpath.liftplan import scripted_plan
    from liftpath.plan.guard import guard_plan

    plan = scripted_plan(site)
    guarded_plan = guard_plan(site, tuple(site.current_lifts), plan)
    flags = [track.shielded for track in guarded_plan.cranes]
    assert all(
        f is not None and len(f) == len(t.t) for f, t in zip(flags, plan.cranes, strict=True)
    )
    count = guarded_plan.metrics["shield_interventions"]
    assert count > 0  # the scripted waypoints pass close to the storey: the shield slows them
    assert sum(int(np.sum(f)) for f in flags) >= count
    np.testing.assert_array_equal(guarded_plan.cranes[0].q, plan.cranes[0].q)  # the plan stays
