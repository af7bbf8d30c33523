"""Starts part-way through a lift: a start-state curriculum for the training lifts.

A lift from its start is long (250-600 control steps), and a policy that has not yet learned to
reach the pick-up point never sees a module hanging from its hook. So a fraction of the training
lifts start somewhere along the lift's three-phase way in joint space instead: from the start to
over the pick-up point at travel height, down to it, up again carrying the module, over to the
set-down point and down to it. A start that breaks a clearance rule keeps the lift's own start.
Only geometry is used (no operator and no demonstration); held-out lifts always start at their
own start.

A fraction of the training lifts can also start close to trouble (``close_starts``): the lifting
cranes anywhere in their workspace, hook at any depth, within ``CLOSE_EXTERNAL_M`` of the
clearance rule to an obstacle or ``CLOSE_INTERNAL_M`` of the separation rule to the other crane,
but inside both rules. A held-out lift that starts there is rare, yet nearly every collision of a
trained policy is one (its hook a metre from a module, its rope beside the parked crane's jib,
hit in the first steps): the policy must learn to back away before it sets off.
"""

from __future__ import annotations

import functools

import chex
import jax
import jax.numpy as jnp

from liftpath.crane.kinematics import wrap_angle
from liftpath.env.core import (
    DualCraneEnv,
    _first_observations,
    _initial_state,
    _task_fields,
    slew_to_go,
)
from liftpath.env.types import EnvParams, EnvState, pack_tasks

LOADED_FROM = 2
"""the legs from this one on carry the module"""
CLOSE_EXTERNAL_M = 1.5
"""[m] above the clearance rule within which a close start has an obstacle"""
CLOSE_INTERNAL_M = 3.0
"""[m] above the separation rule within which a close start has the other crane"""
CLOSE_TRIES = 16
"""random configurations tried for each close start (none close and safe: the lift's own)"""


def _waypoints(params: EnvParams) -> chex.Array:
    """(p, 6, n, 3) every task's way: start, over the pick-up point, at it, over it, over the
    set-down point, at it (travel height = the hook's shortest depth)."""
    t = params.tasks
    high = jnp.broadcast_to(params.cranes.q_min[:, 2], t.pick_q.shape[:-1])
    over_pick = t.pick_q.at[..., 2].set(high)
    over_place = t.place_q.at[..., 2].set(high)
    return jnp.stack([t.start_q, over_pick, t.pick_q, over_pick, over_place, t.place_q], 1)


def along_the_way(
    env: DualCraneEnv, params: EnvParams, fraction: float, key: chex.PRNGKey, close: float = 0.0
) -> EnvParams:
    """The training pool with ``fraction`` of its lifts starting part-way along their way and
    ``close`` of them (drawn apart, and winning) close to an obstacle or the other crane."""
    if fraction <= 0 and close <= 0:
        return params
    return _along_the_way(env, params, jnp.float32(fraction), jnp.float32(close), key)


@functools.partial(jax.jit, static_argnums=0)
def _along_the_way(
    env: DualCraneEnv,
    params: EnvParams,
    fraction: chex.Array,
    close: chex.Array,
    key: chex.PRNGKey,
) -> EnvParams:
    params = _part_way(env, params, fraction, key)
    params = _close_to_trouble(env, params, close, jax.random.fold_in(key, 1))
    tasks = params.tasks.replace(start_obs=_first_observations(env, params))
    return params.replace(tasks=tasks, task_table=pack_tasks(tasks))


def _part_way(
    env: DualCraneEnv, params: EnvParams, fraction: chex.Array, key: chex.PRNGKey
) -> EnvParams:
    t = params.tasks
    p, n = t.start_q.shape[:2]
    k_pick, k_leg, k_at = jax.random.split(key, 3)
    way = _waypoints(params)
    legs = way.shape[1] - 1
    leg = jax.random.randint(k_leg, (p, n), 0, legs)
    at = jax.random.uniform(k_at, (p, n, 1))
    a = jnp.take_along_axis(way, leg[:, None, :, None], 1)[:, 0]
    b = jnp.take_along_axis(way, leg[:, None, :, None] + 1, 1)[:, 0]
    sector = jnp.where((leg >= LOADED_FROM)[..., None], t.blocked[..., 1, :], t.blocked[..., 0, :])
    step = (b - a).at[..., 0].set(slew_to_go(sector, a[..., 0], b[..., 0]))  # round parked cranes
    q = a + at * step
    q = q.at[..., 0].set(wrap_angle(q[..., 0]))
    moved = jax.random.uniform(k_pick, (p, 1)) < fraction
    q = jnp.where(moved[..., None] & t.active[..., None], q, t.start_q)
    loaded = moved & t.active & (leg >= LOADED_FROM)
    tasks = t.replace(start_q=q, start_loaded=loaded)
    candidate = params.replace(tasks=tasks, task_table=pack_tasks(tasks))
    states = jax.vmap(lambda task: _initial_state(candidate, task))(jnp.arange(p))
    ok, _ = jax.vmap(lambda state: _within_rules(env, candidate, state))(states)
    keep = ok[:, None] | ~moved
    tasks = t.replace(
        start_q=jnp.where(keep[..., None], q, t.start_q),
        start_loaded=jnp.where(keep, loaded, False),
    )
    return params.replace(tasks=tasks, task_table=pack_tasks(tasks))


def _within_rules(env: DualCraneEnv, params: EnvParams, state: EnvState) -> tuple:
    """Whether a start keeps every rule, and its clearances."""
    clr = env.clearance(params, state)
    present = _task_fields(state).present
    return jnp.all(clr.external_ok | ~present) & jnp.all(clr.internal_ok), clr


def _close_to_trouble(
    env: DualCraneEnv, params: EnvParams, fraction: chex.Array, key: chex.PRNGKey
) -> EnvParams:
    """``fraction`` of the pool's lifts start, empty, at the first of ``CLOSE_TRIES`` random
    configurations of their lifting cranes that keeps every rule with little to spare."""
    t, c = params.tasks, params.cranes
    p, n = t.start_q.shape[:2]
    k_pick, k_q = jax.random.split(key)
    lo = c.q_min.at[:, 0].set(-jnp.pi)
    hi = c.q_max.at[:, 0].set(jnp.pi)
    tries = jax.random.uniform(k_q, (CLOSE_TRIES, p, n, 3), minval=lo, maxval=hi)
    tries = jnp.where(t.active[None, ..., None], tries, t.start_q[None])
    external_band = params.rules[0] + CLOSE_EXTERNAL_M
    internal_band = params.rules[1] + CLOSE_INTERNAL_M

    def close_and_safe(q: chex.Array, task: chex.Array) -> chex.Array:
        state = _initial_state(params, task).replace(q=q, loaded=jnp.zeros((n,), bool))
        ok, clr = _within_rules(env, params, state)
        near = jnp.any((clr.external < external_band) & _task_fields(state).active)
        return ok & (near | jnp.any(clr.internal < internal_band))

    index = jnp.arange(p)
    good = jax.vmap(lambda qs: jax.vmap(close_and_safe)(qs, index))(tries)  # (tries, p)
    use = (jax.random.uniform(k_pick, (p,)) < fraction) & jnp.any(good, 0)
    q = tries[jnp.argmax(good, 0), index]
    tasks = t.replace(
        start_q=jnp.where(use[:, None, None], q, t.start_q),
        start_loaded=jnp.where(use[:, None], False, t.start_loaded),
    )
    return params.replace(tasks=tasks, task_table=pack_tasks(tasks))
