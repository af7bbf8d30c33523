"""A scripted crane operator: the classic three-phase lift, as a pure JAX policy.

Raise the hook to travel height (its shortest depth), slew and trolley over the target, lower onto
it. Every axis follows a braking profile (speed at most sqrt(2 a |error|)) so that it stops on its
target. It knows nothing about obstacles beyond travelling high, and nothing about the other
crane: it is a baseline and a demonstrator for the tests and for imitation, not a planner.
"""

from __future__ import annotations

import chex
import jax.numpy as jnp

from liftpath.env.core import target_error, task_fields
from liftpath.env.types import EnvParams, EnvState

PLAN_TOLERANCE = (0.01, 0.3)
"""slew [rad] and trolley [m] errors under which the hook may go down"""


def _braking(error: chex.Array, v_max: chex.Array, a_max: chex.Array) -> chex.Array:
    speed = jnp.minimum(v_max, jnp.sqrt(2.0 * a_max * jnp.abs(error)) * 0.8)
    return jnp.clip(jnp.sign(error) * speed / v_max, -1.0, 1.0)


def scripted_action(params: EnvParams, state: EnvState) -> chex.Array:
    """Actions (n, 3) in [-1, 1] for every crane; cranes without a lift stay still."""
    t = task_fields(state)
    p = params.cranes
    error = target_error(params, state)
    over_target = (jnp.abs(error[:, 0]) < PLAN_TOLERANCE[0]) & (
        jnp.abs(error[:, 1]) < PLAN_TOLERANCE[1]
    )
    travel = p.q_min[:, 2]
    high = state.q[:, 2] <= travel + 0.5
    hoist_target = jnp.where(over_target, error[:, 2], travel - state.q[:, 2])
    plan = jnp.where(high[:, None] | over_target[:, None], error[:, :2], 0.0)
    wanted = jnp.concatenate([plan, hoist_target[:, None]], -1)
    action = _braking(wanted, p.v_max, p.a_max)
    return jnp.where((t.active & ~state.done)[:, None], action, 0.0)
