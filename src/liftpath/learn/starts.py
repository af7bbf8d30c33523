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
    initial_state,
    slew_to_go,
    task_fields,
    with_first_observations,
)
from liftpath.env.types import EnvParams, pack_tasks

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
    params = _moved_starts(env, params, jnp.float32(fraction), jnp.float32(close), key)
    return with_first_observations(env, params)  # apart: make_env compiled it for this pool


@functools.partial(jax.jit, static_argnums=0)
def _moved_starts(
    env: DualCraneEnv,
    params: EnvParams,
    fraction: chex.Array,
    close: chex.Array,
    key: chex.PRNGKey,
) -> EnvParams:
    """Every candidate start (one part-way, ``CLOSE_TRIES`` close) checked in one clearance
    query: each copy of the engine in a program costs seconds of compilation."""
    t = params.tasks
    part_q, part_loaded, moved = _part_way(params, fraction, key)
    k_pick, k_q = jax.random.split(jax.random.fold_in(key, 1))
    tries = _close_tries(params, k_q)
    q = jnp.concatenate([part_q[None], tries])
    loaded = jnp.concatenate([part_loaded[None], jnp.zeros(tries.shape[:-1], bool)])
    ok, near = jax.vmap(lambda q, loaded: _checked(env, params, q, loaded))(q, loaded)
    keep = ok[0][:, None] | ~moved
    start_q = jnp.where(keep[..., None], part_q, t.start_q)
    start_loaded = jnp.where(keep, part_loaded, False)
    good = ok[1:] & near[1:]  # (tries, p)
    p = t.start_q.shape[0]
    use = (jax.random.uniform(k_pick, (p,)) < close) & jnp.any(good, 0)
    tasks = t.replace(
        start_q=jnp.where(use[:, None, None], tries[jnp.argmax(good, 0), jnp.arange(p)], start_q),
        start_loaded=jnp.where(use[:, None], False, start_loaded),
    )
    return params.replace(tasks=tasks, task_table=pack_tasks(tasks))


def _part_way(params: EnvParams, fraction: chex.Array, key: chex.PRNGKey) -> tuple:
    """(q (p, n, 3), loaded (p, n), moved (p, 1)): each lift, for ``fraction`` of them, at a
    random point of its way; the others at their own start."""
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
    return q, moved & t.active & (leg >= LOADED_FROM), moved


def _close_tries(params: EnvParams, key: chex.PRNGKey) -> chex.Array:
    """(CLOSE_TRIES, p, n, 3) random configurations of each lift's lifting cranes anywhere in
    their workspace (the others where they start)."""
    t, c = params.tasks, params.cranes
    lo = c.q_min.at[:, 0].set(-jnp.pi)
    hi = c.q_max.at[:, 0].set(jnp.pi)
    tries = jax.random.uniform(key, (CLOSE_TRIES, *t.start_q.shape), minval=lo, maxval=hi)
    return jnp.where(t.active[None, ..., None], tries, t.start_q[None])


def _checked(
    env: DualCraneEnv, params: EnvParams, q: chex.Array, loaded: chex.Array
) -> tuple[chex.Array, chex.Array]:
    """(p,) for every lift at ``q`` (p, n, 3) carrying ``loaded`` (p, n): whether it keeps every
    rule, and whether it is close (within ``CLOSE_EXTERNAL_M`` of the clearance rule to an
    obstacle, or ``CLOSE_INTERNAL_M`` of the separation rule to the other crane)."""
    external_band = params.rules[0] + CLOSE_EXTERNAL_M
    internal_band = params.rules[1] + CLOSE_INTERNAL_M

    def check(task: chex.Array) -> tuple:
        state = initial_state(params, task).replace(q=q[task], loaded=loaded[task])
        clr = env.clearance(params, state)
        f = task_fields(state)
        ok = jnp.all(clr.external_ok | ~f.present) & jnp.all(clr.internal_ok)
        near = jnp.any((clr.external < external_band) & f.active)
        return ok, near | jnp.any(clr.internal < internal_band)

    return jax.vmap(check)(jnp.arange(q.shape[0]))
