"""Observations: one vector of ``OBS_SIZE`` numbers per crane, the same layout in every stage.

The other crane's block is zero in stage C1 (its "present" flag is 0), so that a network trained
in C1 takes C2 and C3 observations unchanged. Every entry is scaled as below and clipped to [-1, 1].

| index | entry | unit before scaling | scale |
|---|---|---|---|
| 0, 1 | sin φ, cos φ of the slew | - | 1 |
| 2 | trolley radius r | m | / r_max |
| 3 | hook depth h | m | / h_max |
| 4, 5, 6 | slew, trolley, hoist speed | rad/s, m/s, m/s | / top speed |
| 7 | slew error to the target (wrapped) | rad | / π |
| 8 | trolley error to the target | m | / r_max |
| 9 | hook depth error to the target | m | / h_max |
| 10 | carries its module | 0/1 | 1 |
| 11 | has set its module down | 0/1 | 1 |
| 12 | external clearance, exact up to the cap | m | / cap |
| 13, 14, 15 | direction to the nearest obstacle (along jib, across, up) | - | unit; 0 past cap |
| 16 | the other crane is on site | 0/1 | 1 |
| 17, 18 | sin, cos of the other crane's slew | - | 1 |
| 19 | its trolley radius | m | / its r_max |
| 20 | its hook depth | m | / its h_max |
| 21, 22, 23 | its slew, trolley, hook errors to its own target | rad, m, m | / π, r_max, h_max |
| 24 | it carries its module | 0/1 | 1 |
| 25 | internal clearance to it, exact up to its cap (15 m) | m | / internal cap |
| 26, 27 | its mast from this mast, in this crane's jib frame | m | / 100 m |
| 28, 29, 30 | hook to target point (along jib, across, up), coarse | m | tanh(x / 10 m) |
| 31, 32, 33 | the same, fine | m | tanh(x / 1 m) |
| 34 | time left to the limit | control steps | / max_steps |
| 35 | this crane's largest trolley radius | m | / 100 m |
| 36 | this crane's jib height | m | / 100 m |
| 37, 38 | sin, cos of the other crane's slew less this one's | - | 1 |
| 39-41 | its hook from this mast and jib, in this jib's frame (along, across, up) | m | /100 m |

The target is the pick-up point until the module is attached, then the set-down point. Entries
28-33 give the hook-to-target vector in metres twice: the coarse one steers across the site, the
fine one resolves the last metre (the 0.3 m release tolerance is 0.005 of entry 8 but 0.29 of
entry 31). The time left makes the time limit part of the state, so that ending an episode there
is a true termination (Pardo et al., "Time Limits in Reinforcement Learning", 2018). Entries 35
and 36 tell one network shared by both cranes which crane it drives. Entries 37-41 place the
other crane's jib and rope in this crane's own frame, where the question a parked crane asks
(is it on my way round, and on which side) is a sign and a comparison instead of a rotation of
world-frame angles.
"""

from __future__ import annotations

import chex
import jax.numpy as jnp

from liftpath.crane.kinematics import hook_position
from liftpath.crane.params import CraneParams
from liftpath.geometry.kernels import distance_components

OBS_SIZE = 42
SITE_SCALE = 100.0
OBS_LAYOUT = "liftpath-obs/4"
"""the name of the layout above, written into exported policies; a change of layout renames it"""
OBS_ENTRIES = (
    *("sin_slew", "cos_slew", "trolley", "hook_depth"),
    *("slew_speed", "trolley_speed", "hoist_speed"),
    *("slew_error", "trolley_error", "hook_error", "loaded", "done"),
    *("external_clearance", "obstacle_along", "obstacle_across", "obstacle_up"),
    *("other_present", "other_sin_slew", "other_cos_slew", "other_trolley", "other_hook_depth"),
    *("other_slew_error", "other_trolley_error", "other_hook_error", "other_loaded"),
    *("internal_clearance", "other_mast_along", "other_mast_across"),
    *("goal_along", "goal_across", "goal_up", "goal_along_fine", "goal_across_fine"),
    *("goal_up_fine", "time_left", "reach", "jib_height"),
    *("other_sin_relative_slew", "other_cos_relative_slew"),
    *("other_hook_along", "other_hook_across", "other_hook_up"),
)
"""short names of the entries, in order"""


GOAL_COARSE_M = 10.0
"""[m] scale of the coarse hook-to-target entries"""
GOAL_FINE_M = 1.0
"""[m] scale of the fine hook-to-target entries"""
OTHER_FROM, OTHER_TO = 16, 28
OTHER_FRAMED = 37
"""the entries that describe the other crane (zero in C1): OTHER_FROM to OTHER_TO, and from
OTHER_FRAMED on"""
OTHER_ENTRIES = (*range(OTHER_FROM, OTHER_TO), *range(OTHER_FRAMED, OBS_SIZE))

STEP = 0.01
"""[m] the finite-difference step of ``nearest_direction``"""


def nearest_direction(part: chex.Array, obstacle: chex.Array) -> chex.Array:
    """Unit vectors (n, 3) from each crane's closest part toward its nearest obstacle.

    The direction in which moving the part shrinks the exact distance fastest: minus the
    distance's gradient with respect to the part's centre, by forward differences over 1 cm (the
    distance is 1-Lipschitz and smooth almost everywhere; ``jax.grad`` of the same expression is
    three times slower inside a vmapped step).
    """
    moved = part[:, None, :] + jnp.concatenate([jnp.zeros((1, 8)), STEP * jnp.eye(3, 8)])[None]
    d = distance_components(
        tuple(moved[..., i] for i in range(8)), tuple(obstacle[:, None, i] for i in range(8))
    )  # (n, 4): at the part and moved 1 cm along x, y, z
    grad = (d[:, 1:] - d[:, :1]) / STEP
    norm = jnp.linalg.norm(grad, axis=-1, keepdims=True)
    return -grad / jnp.maximum(norm, 1e-6)


def observe(
    cranes: CraneParams,
    q: chex.Array,
    v: chex.Array,
    error: chex.Array,
    loaded: chex.Array,
    done: chex.Array,
    present: chex.Array,
    external: chex.Array,
    direction: chex.Array,
    internal: chex.Array,
    cap: float,
    internal_cap: float,
    goal: chex.Array,
    time_left: chex.Array,
) -> chex.Array:
    """Observations (n, OBS_SIZE) for two cranes (or one: then the other block is zero).

    error (n, 3) target minus configuration; external (n,) and internal (n,) clearances, capped
    at ``cap`` and ``internal_cap``;
    direction (n, 3) world-frame unit vectors to the nearest obstacle; goal (n, 3) world vectors
    from the hook to its target point [m]; time_left () the fraction of the time limit left.
    """
    n = q.shape[0]
    phi = q[:, 0]
    c, s = jnp.cos(phi), jnp.sin(phi)
    r_max, h_max = cranes.q_max[:, 1], cranes.q_max[:, 2]
    scale_err = jnp.stack([jnp.full_like(r_max, jnp.pi), r_max, h_max], -1)
    along = direction[:, 0] * c + direction[:, 1] * s
    across = direction[:, 1] * c - direction[:, 0] * s
    beyond = external >= cap
    f = loaded.astype(jnp.float32), done.astype(jnp.float32)
    own = jnp.stack(
        [
            s,
            c,
            q[:, 1] / r_max,
            q[:, 2] / h_max,
            *(v / cranes.v_max).T,
            *(error / scale_err).T,
            f[0],
            f[1],
            jnp.clip(external / cap, -1.0, 1.0),
            jnp.where(beyond, 0.0, along),
            jnp.where(beyond, 0.0, across),
            jnp.where(beyond, 0.0, direction[:, 2]),
        ],
        -1,
    )
    goal_jib = jnp.stack(
        [goal[:, 0] * c + goal[:, 1] * s, goal[:, 1] * c - goal[:, 0] * s, goal[:, 2]], -1
    )
    extra = jnp.concatenate(
        [
            jnp.tanh(goal_jib / GOAL_COARSE_M),
            jnp.tanh(goal_jib / GOAL_FINE_M),
            jnp.broadcast_to(time_left, (n, 1)),
            r_max[:, None] / SITE_SCALE,
            cranes.jib_z[:, None] / SITE_SCALE,
        ],
        -1,
    )
    if n == 1:
        theirs = jnp.zeros((1, OTHER_TO - OTHER_FROM))
        framed = jnp.zeros((1, OBS_SIZE - OTHER_FRAMED))
        return jnp.clip(jnp.concatenate([own, theirs, extra, framed], -1), -1.0, 1.0)
    other = jnp.array([1, 0])
    offset = cranes.base[other] - cranes.base
    present_other = present[other].astype(jnp.float32)
    theirs = jnp.stack(
        [
            present_other,
            s[other],
            c[other],
            q[other, 1] / r_max[other],
            q[other, 2] / h_max[other],
            *(error[other] / scale_err[other]).T,
            f[0][other],
            jnp.clip(internal / internal_cap, -1.0, 1.0),
            (offset[:, 0] * c + offset[:, 1] * s) / SITE_SCALE,
            (offset[:, 1] * c - offset[:, 0] * s) / SITE_SCALE,
        ],
        -1,
    )
    relative = phi[other] - phi
    hook = hook_position(cranes, q)[other] - jnp.concatenate(
        [cranes.base[:, :2], cranes.jib_z[:, None]], -1
    )
    framed = jnp.stack(
        [
            jnp.sin(relative),
            jnp.cos(relative),
            (hook[:, 0] * c + hook[:, 1] * s) / SITE_SCALE,
            (hook[:, 1] * c - hook[:, 0] * s) / SITE_SCALE,
            hook[:, 2] / SITE_SCALE,
        ],
        -1,
    )
    present_other = present_other[:, None]
    out = jnp.concatenate([own, theirs * present_other, extra, framed * present_other], -1)
    return jnp.clip(out, -1.0, 1.0)
