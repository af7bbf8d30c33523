"""Starts part-way through a lift: a start-state curriculum for the training lifts.

A lift from its start is long (250-600 control steps), and a policy that has not yet learned to
reach the pick-up point never sees a module hanging from its hook. So a fraction of the training
lifts start somewhere along the lift's three-phase way in joint space instead: from the start to
over the pick-up point at travel height, down to it, up again carrying the module, over to the
set-down point and down to it. A start that breaks a clearance rule keeps the lift's own start.
Only geometry is used (no operator and no demonstration); held-out lifts always start at their
own start.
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
from liftpath.env.types import EnvParams, pack_tasks

LOADED_FROM = 2
"""the legs from this one on carry the module"""


def _waypoints(params: EnvParams) -> chex.Array:
    """(p, 6, n, 3) every task's way: start, over the pick-up point, at it, over it, over the
    set-down point, at it (travel height = the hook's shortest depth)."""
    t = params.tasks
    high = jnp.broadcast_to(params.cranes.q_min[:, 2], t.pick_q.shape[:-1])
    over_pick = t.pick_q.at[..., 2].set(high)
    over_place = t.place_q.at[..., 2].set(high)
    return jnp.stack([t.start_q, over_pick, t.pick_q, over_pick, over_place, t.place_q], 1)


def along_the_way(
    env: DualCraneEnv, params: EnvParams, fraction: float, key: chex.PRNGKey
) -> EnvParams:
    """The training pool with ``fraction`` of its lifts starting part-way along their way."""
    if fraction <= 0:
        return params
    return _along_the_way(env, params, jnp.float32(fraction), key)


@functools.partial(jax.jit, static_argnums=0)
def _along_the_way(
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

    def safe(task: chex.Array) -> chex.Array:
        state = _initial_state(candidate, task)
        clr = env.clearance(candidate, state)
        present = _task_fields(state).present
        return jnp.all(clr.external_ok | ~present) & jnp.all(clr.internal_ok)

    ok = jax.vmap(safe)(jnp.arange(p))
    keep = ok[:, None] | ~moved
    tasks = t.replace(
        start_q=jnp.where(keep[..., None], q, t.start_q),
        start_loaded=jnp.where(keep, loaded, False),
    )
    out = params.replace(tasks=tasks, task_table=pack_tasks(tasks))
    tasks = tasks.replace(start_obs=_first_observations(env, out))
    return out.replace(tasks=tasks, task_table=pack_tasks(tasks))
