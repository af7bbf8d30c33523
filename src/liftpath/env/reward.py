"""Rewards per crane: the terms of the paper's Tables 1 and 2, each coefficient a named field.

Each step, for crane i (its target is the pick-up point until it carries its module, then the
set-down point; φ, r, h errors are target minus current):

| term | value | when |
|---|---|---|
| DR1 | ``pick`` (+2000) | the hook attaches the module (within d_on) |
| DR2 | ``place`` (+2000) | the hook releases it (within d_off of the set-down point) |
| CR1 | ``-c_slew * (φ_err / 180°)²`` | while the lift is not done |
| CR2 | ``-c_trolley * (r_err / 12 m)²`` | while the lift is not done |
| CR3 | ``-c_hoist * (h_err / 20 m)²`` | while the lift is not done |
| CR_d | ``+near`` (+0.5) per axis under 3°, 0.5 m, 1.5 m | while the lift is not done |
| DR_c | ``collision`` (-50) minus the step budget (below) | external clearance under its rule |
| CR_c | ``-c_clearance * (d_recommended - max(d_c, 0))`` | external clearance d_c under it |
| CR_y | ``-c_time - c_energy * mean(action²)`` | while the lift is not done |
| DR_T | ``crane_collision`` (-50) minus the step budget | internal clearance under its rule |
| CR_T | ``-c_internal * (d_recommended_internal - max(d_T, 0))`` | internal d_T under it |
| CR_p | ``progress * (w - w')`` | the hook's progress [m] along its way in to the target |
| CR_f | ``fine * (tanh(d / fine_m) - tanh(d' / fine_m))`` | its approach, resolved near it |
| CR_h | ``travel * (u - u')`` | its climb [m] to its travel height away from the target |

w and w' are the lengths of the hook's way in to its target (the one it had before the step),
before and after the step: through the approach corridor over the target (``env.core._way_in``;
inside it, ``plumb`` metres more for each metre off its axis);
d and d' its straight distances. u and u' how far the hook is under its travel height
(``EnvParams.travel_z``: a module hanging there clears every obstacle on site), counted away from
the target only: beyond 2 m in plan, in full beyond 5 m (``env.core.TRAVEL_NEAR_M``,
``TRAVEL_FADE_M``). CR_h pays for lifting a module over the core instead of through it. CR_p,
CR_f and CR_h are differences of a potential, so hovering earns nothing: what a lift collects
from them is fixed by where it starts and ends, and the fastest lift collects it soonest.

**Colliding never pays** with the paper's coefficients. Every per-step penalty is bounded by
``max_step_penalty(config)``; a collision also charges ``c_budget`` times that bound for every
step left to the time limit. So ending an episode by a collision is worse than any way of
carrying on to the limit.

Two presets (``PRESETS``; ``reward:`` in a training config):

- ``paper``: the paper's Tables 1 and 2 (the defaults above; CR_p, CR_f and CR_h off). Its terms are
  quadratic in joint-space errors, so within a metre of a target they pay under 1e-3 a step.
- ``shaped`` (the default curriculum's, ``configs/default.yaml``): the metric approach terms CR_p,
  CR_f and CR_h, a pick worth 5 and a set-down 10 (25-50x the most a step can earn), a constant 10
  for any collision, a cost of 0.01 a step while the lift is under way, and a small internal
  clearance term. It has no external one (CR_c): the set-down point lies within centimetres of
  the installed modules, and a cost for being near them kept the hook hovering over it.
  Its scale is fixed (about +20 for a whole lift), so it needs no running normalisation.
"""

from __future__ import annotations

import chex
import jax.numpy as jnp


@chex.dataclass(frozen=True)
class RewardConfig:
    pick: float = 2000.0
    """DR1: the hook attaches the module"""
    place: float = 2000.0
    """DR2: the module is set down"""
    c_slew: float = 0.2
    """CR1 coefficient on (slew error / 180°)²"""
    c_trolley: float = 0.1
    """CR2 coefficient on (trolley error / 12 m)²"""
    c_hoist: float = 0.1
    """CR3 coefficient on (hook depth error / 20 m)²"""
    near: float = 0.5
    """CR_d: bonus per axis whose error is under its threshold"""
    near_slew: float = 0.05235987755982988
    """CR_d slew threshold [rad] (3°)"""
    near_trolley: float = 0.5
    """CR_d trolley threshold [m]"""
    near_hoist: float = 1.5
    """CR_d hook threshold [m]"""
    collision: float = -50.0
    """DR_c: external clearance under its rule (before the step budget is charged)"""
    c_clearance: float = 0.5
    """CR_c coefficient [1/m] on how far the external clearance is under d_recommended"""
    d_recommended: float = 2.0
    """CR_c: external clearance the crane is asked to keep [m]"""
    c_time: float = 0.05
    """CR_y: cost of each control step while the lift is not done"""
    c_energy: float = 0.05
    """CR_y: cost of the mean squared action (drive effort)"""
    crane_collision: float = -50.0
    """DR_T: internal clearance under its rule (before the step budget is charged)"""
    c_internal: float = 0.25
    """CR_T coefficient [1/m] on how far the internal clearance is under its recommendation"""
    d_recommended_internal: float = 4.0
    """CR_T: internal clearance the cranes are asked to keep [m]"""
    progress: float = 0.0
    """CR_p coefficient [1/m] on the hook's approach to its target"""
    fine: float = 0.0
    """CR_f coefficient on the approach measured by tanh(d / fine_m)"""
    fine_m: float = 1.0
    """CR_f distance scale [m]"""
    travel: float = 0.0
    """CR_h coefficient [1/m] on the climb to the travel height away from the target"""
    plumb: float = 0.0
    """[m of way per m] inside the approach corridor, how much longer CR_p counts the hook's way
    in for each metre it is off the corridor's axis: above 0, centring over the target pays
    before coming down (set-downs between set modules, a few centimetres apart)"""
    c_budget: float = 1.0
    """multiple of the step budget (steps left x the largest step penalty) a collision costs"""


PRESETS = {
    "paper": RewardConfig(),
    "shaped": RewardConfig(
        pick=5.0,
        place=10.0,
        c_slew=0.0,
        c_trolley=0.0,
        c_hoist=0.0,
        near=0.0,
        collision=-10.0,
        c_clearance=0.0,
        c_time=0.01,
        c_energy=0.0,
        crane_collision=-10.0,
        c_internal=0.01,
        progress=0.1,
        fine=0.5,
        travel=0.1,
        c_budget=0.0,
    ),
}
"""the named rewards a training config can choose (``reward: paper`` or ``reward: shaped``)"""


TERMS = (
    *("dr1", "dr2", "cr1", "cr2", "cr3", "cr_d", "dr_c", "cr_c", "cr_y", "dr_t", "cr_t"),
    *("cr_p", "cr_f", "cr_h"),
)
"""the reward terms, in the order ``info["reward_terms"]`` reports them"""


def max_step_penalty(cfg: RewardConfig, max_radius_error: float, max_hook_error: float) -> float:
    """The largest penalty any single step can give a crane (errors bounded by the crane ranges)."""
    return (
        cfg.c_slew
        + cfg.c_trolley * (max_radius_error / 12.0) ** 2
        + cfg.c_hoist * (max_hook_error / 20.0) ** 2
        + cfg.c_clearance * cfg.d_recommended
        + cfg.c_time
        + cfg.c_energy
        + cfg.c_internal * cfg.d_recommended_internal
    )


def reward_terms(
    cfg: RewardConfig,
    error: chex.Array,
    action: chex.Array,
    working: chex.Array,
    attached: chex.Array,
    released: chex.Array,
    external: chex.Array,
    external_hit: chex.Array,
    internal: chex.Array,
    internal_hit: chex.Array,
    scored: chex.Array,
    step_budget: chex.Array,
    way: chex.Array,
    next_way: chex.Array,
) -> chex.Array:
    """Every term for every crane, (n, len(TERMS)).

    error (n, 3) target minus configuration (slew wrapped); working (n,) the lift is under way;
    attached/released (n,) events of this step; external (n,) and internal (n,) clearances (each
    crane's least internal clearance, a large number where there is no other crane); *_hit (n,)
    rule breaches; scored (n,) cranes that receive rewards; step_budget () = max_step_penalty x
    steps left to the time limit; way and next_way (n, 3) the hook's way in to the target it had
    before the step, its straight distance and how far it is under its travel height away from
    the target [m] (``env.core._way_in``), before and after it.
    """
    e_slew, e_trolley, e_hoist = error[:, 0], error[:, 1], error[:, 2]
    on = working.astype(jnp.float32)
    near = (
        (jnp.abs(e_slew) < cfg.near_slew).astype(jnp.float32)
        + (jnp.abs(e_trolley) < cfg.near_trolley)
        + (jnp.abs(e_hoist) < cfg.near_hoist)
    )
    external = jnp.maximum(external, 0.0)  # CR_c and CR_T stop growing at contact:
    internal = jnp.maximum(internal, 0.0)  # beyond it DR_c and DR_T take over
    budget = cfg.c_budget * step_budget
    fine = jnp.tanh(way[:, 1] / cfg.fine_m) - jnp.tanh(next_way[:, 1] / cfg.fine_m)
    terms = [
        cfg.pick * attached,
        cfg.place * released,
        -cfg.c_slew * (e_slew / jnp.pi) ** 2 * on,
        -cfg.c_trolley * (e_trolley / 12.0) ** 2 * on,
        -cfg.c_hoist * (e_hoist / 20.0) ** 2 * on,
        cfg.near * near * on,
        (cfg.collision - budget) * external_hit,
        -cfg.c_clearance * jnp.maximum(cfg.d_recommended - external, 0.0),
        -(cfg.c_time + cfg.c_energy * jnp.mean(action**2, -1)) * on,
        (cfg.crane_collision - budget) * internal_hit,
        -cfg.c_internal * jnp.maximum(cfg.d_recommended_internal - internal, 0.0),
        cfg.progress * (way[:, 0] - next_way[:, 0]) * on,
        cfg.fine * fine * on,
        cfg.travel * (way[:, 2] - next_way[:, 2]) * on,
    ]
    return jnp.stack(terms, -1) * scored[:, None]
