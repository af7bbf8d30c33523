"""The scripted operator's rules as a function of one crane's observation: the residual
policy's prior (``liftpath.policy.networks``, ``residual: true``) and the demonstrator.

``scripted_prior`` is the rule of ``liftpath.operator.scripted.scripted_action`` (raise the hook to
travel height, slew and trolley over the target, lower onto it, each axis on a braking profile)
computed from the observation alone and the crane's limits (``prior_constants``), with two rules
for a second crane: the slew goes the long way round when the short way would sweep through the
other crane (``detour``), and the upper crane carries its module under the other crane's jib
near it (``travel_depth``, ``clearing_radius``). ``gate`` fades a learned correction out over
the target. Nothing here is learned: these are the baseline's and the demonstrator's rules.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp

GATE_M = 3.0
"""horizontal distance to the target [m] under which the learned correction and the exploration
noise fade out, so that the final approach is the operator's (exact docking on the pick and
set-down points)"""
NOISE_FLOOR = 0.05
"""fraction of the exploration noise kept over the target"""
DETOUR_MARGIN_M = 3.5
"""margin [m] the lower crane's jib end keeps from the other crane's rope and mast"""


def prior_constants(cranes: object) -> dict:
    """The crane limits the prior needs, each with the cranes as the leading axis (n, ...)."""
    n = cranes.base.shape[0]
    other = jnp.arange(n)[::-1]
    f32 = jnp.float32
    return {
        "h_min": jnp.asarray(cranes.q_min[:, 2], f32),
        "r_max": jnp.asarray(cranes.q_max[:, 1], f32),
        "h_max": jnp.asarray(cranes.q_max[:, 2], f32),
        "v_max": jnp.asarray(cranes.v_max, f32),
        "a_max": jnp.asarray(cranes.a_max, f32),
        "jib_length": jnp.asarray(cranes.jib_length, f32),
        "counter_jib": jnp.asarray(cranes.counter_jib_length, f32),
        "other_r_max": jnp.asarray(cranes.q_max[other, 1], f32),
        "other_jib": jnp.asarray(cranes.jib_length[other], f32),
        "other_counter_jib": jnp.asarray(cranes.counter_jib_length[other], f32),
        "upper": jnp.asarray(cranes.jib_z > cranes.jib_z[other], f32),
        # the hook depth that puts the hook block 2.5 m under the other crane's jib
        "under_depth": jnp.asarray(
            cranes.jib_z - cranes.jib_z[other] + cranes.geom("hook_block_height") + 2.5, f32
        ),
    }


COUNTER_JIB_MARGIN_M = 3.0
"""margin [m] of the detour rule around the other crane's rope from the counter-jib's end"""
JIB_POINTS = jnp.linspace(0.1, 1.0, 10)
"""where along the other crane's jib the detour rule looks (fractions of its length)"""
COUNTER_JIB_POINTS = jnp.array([1 / 3, 2 / 3, 1.0])
LOADED_REACH_M = 9.0
"""distance [m] within which a structure point is in the way of a module at its height"""
ROPE_REACH_M = 4.5
"""distance [m] within which a structure point is in the way of a hoist rope or hook block"""
APPROACH_M = 12.0
"""horizontal distance [m] from the target within which the upper crane lowers its module
under the other jib if that jib is near the target"""
HOOK_REACH_M = 6.0
"""radial distance [m] within which the other crane's hook is in the way of this crane's hook"""


def _other_crane_points(c: dict, obs: chex.Array) -> tuple[chex.Array, chex.Array]:
    """The other crane's hook, mast, jib and counter-jib as points (..., P) x, y [m] in this
    crane's mast frame (world axes), read from the observation: its mast offset (entries 26,
    27), slew (17, 18) and trolley (19)."""
    phi = jnp.arctan2(obs[..., 0], obs[..., 1])
    a, b = obs[..., 26] * 100.0, obs[..., 27] * 100.0  # SITE_SCALE
    cos, sin = jnp.cos(phi), jnp.sin(phi)
    ox, oy = a * cos - b * sin, a * sin + b * cos
    other_phi = jnp.arctan2(obs[..., 17], obs[..., 18])
    hook_r = obs[..., 19] * c["other_r_max"]
    shape = hook_r.shape
    along = jnp.concatenate(
        [
            hook_r[..., None],
            jnp.zeros((*shape, 1)),
            jnp.broadcast_to(JIB_POINTS * c["other_jib"][..., None], (*shape, JIB_POINTS.size)),
            jnp.broadcast_to(
                -COUNTER_JIB_POINTS * c["other_counter_jib"][..., None],
                (*shape, COUNTER_JIB_POINTS.size),
            ),
        ],
        -1,
    )
    px = ox[..., None] + along * jnp.cos(other_phi)[..., None]
    py = oy[..., None] + along * jnp.sin(other_phi)[..., None]
    return px, py


IS_HOOK = jnp.arange(2 + JIB_POINTS.size + COUNTER_JIB_POINTS.size) == 0
IS_MAST = jnp.arange(IS_HOOK.size) == 1


def _travel(distance: chex.Array, v_max: chex.Array, a_max: chex.Array) -> chex.Array:
    """Time [s] to cover ``distance`` from rest at most ``v_max``, accelerating at ``a_max``."""
    ramp = 0.5 * v_max**2 / a_max
    return jnp.where(
        distance < ramp, jnp.sqrt(2.0 * distance / a_max), (distance - ramp) / v_max + v_max / a_max
    )


def _covered(time: chex.Array, v_max: chex.Array, a_max: chex.Array) -> chex.Array:
    """Distance covered from rest in ``time`` (the inverse of ``_travel``)."""
    ramp_time = v_max / a_max
    return jnp.where(
        time < ramp_time, 0.5 * a_max * time**2, v_max * (time - ramp_time) + 0.5 * v_max**2 / a_max
    )


def _radius_when_passing(c: dict, obs: chex.Array, ahead: chex.Array) -> chex.Array:
    """(..., P) the trolley radius when the slew has turned ``ahead`` (..., P) [rad]: both drives
    start together from rest and the trolley heads for the target (an estimate: the operator's
    braking makes the true trolley a little slower)."""
    r = obs[..., 2:3] * c["r_max"][..., None]
    dr = obs[..., 8:9] * c["r_max"][..., None]
    v, a = c["v_max"][..., None, :], c["a_max"][..., None, :]
    time = _travel(ahead, v[..., 0], a[..., 0])
    return r + jnp.sign(dr) * jnp.minimum(jnp.abs(dr), _covered(time, v[..., 1], a[..., 1]))


def _positive_angle(angle: chex.Array) -> chex.Array:
    """An angle in [-2π, 4π) as the same bearing in [0, 2π) (no modulo: ONNX export)."""
    turn = 2.0 * jnp.pi
    return jnp.where(angle < 0.0, angle + turn, jnp.where(angle >= turn, angle - turn, angle))


CLEAR = 1.0e3
"""the margin of a slew that passes nothing of the other crane"""


def _slew_margin(c: dict, obs: chex.Array, sweep: chex.Array, under: chex.Array) -> chex.Array:
    """(...,) how much room [m] slewing by ``sweep`` (signed, rad) leaves the other crane:
    negative where it passes through it, ``CLEAR`` where it passes nothing.

    The lower crane's jib must not sweep the other crane's hoist rope or mast, nor its
    counter-jib (the opposite bearing) those within the counter-jib's reach. What hangs from
    the upper crane (the hook, and the module when it carries one, only the rope when it hangs
    ``under`` the other jib) must not sweep the other crane's hook, jib or mast, at the radius
    its trolley will have when it passes them. A point counts only if it lies strictly between
    the jib's bearing now and the target's: the target itself was checked when the task was
    made, and a point there would block both ways.
    """
    phi = jnp.arctan2(obs[..., 0], obs[..., 1])[..., None]
    px, py = _other_crane_points(c, obs)
    bearing, dist = jnp.arctan2(py, px), jnp.hypot(px, py)
    direction, span = jnp.sign(sweep)[..., None], jnp.abs(sweep)[..., None]
    ahead = _positive_angle(direction * (bearing - phi)) < span
    behind = _positive_angle(direction * (bearing + jnp.pi - phi)) < span  # the counter-jib's
    passed = ahead | behind
    rope_or_mast = IS_HOOK | IS_MAST
    jib_room = jnp.where(ahead & rope_or_mast, dist - c["jib_length"][..., None], CLEAR)
    cj_room = jnp.where(behind & rope_or_mast, dist - c["counter_jib"][..., None], CLEAR)
    lower_room = jnp.minimum(jib_room - DETOUR_MARGIN_M, cj_room - COUNTER_JIB_MARGIN_M)
    loaded = obs[..., 10:11] > 0.5
    structure = jnp.where(loaded & ~under[..., None], LOADED_REACH_M, ROPE_REACH_M)
    reach = jnp.where(IS_HOOK, HOOK_REACH_M, structure)
    bearing_ahead = _positive_angle(direction * (bearing - phi))
    gap = jnp.abs(dist - _radius_when_passing(c, obs, bearing_ahead))
    upper_room = jnp.where(ahead, gap - reach, CLEAR)
    upper = c["upper"][..., None]
    room = upper * upper_room + (1.0 - upper) * lower_room
    room = jnp.where(passed & (obs[..., 16:17] > 0.5), room, CLEAR)
    return jnp.min(room, -1)


def detour(c: dict, obs: chex.Array, under: chex.Array | None = None) -> chex.Array:
    """The slew error (rad) the operator should follow: the long way round when the short way
    passes through the other crane and the long way leaves more room (see ``_slew_margin``)."""
    under = jnp.zeros(obs.shape[:-1], bool) if under is None else under
    e = obs[..., 7] * jnp.pi
    long = e - jnp.sign(e) * 2.0 * jnp.pi
    short_room, long_room = _slew_margin(c, obs, e, under), _slew_margin(c, obs, long, under)
    return jnp.where((short_room < 0.0) & (long_room > short_room), long, e)


def travel_depth(c: dict, obs: chex.Array) -> chex.Array:
    """(...,) the hook depth [m] to travel at: the highest, except for the upper crane carrying
    a module where the other crane's jib or mast is within ``LOADED_REACH_M`` of where the hook
    is, or of where it goes once within ``APPROACH_M`` of it, or where neither way round is clear
    high. There the module travels with its hook block under the other jib, so that only the rope
    has to pass it (at most the target's depth), unless an obstacle lies within 1.5 m underneath."""
    px, py = _other_crane_points(c, obs)
    phi = jnp.arctan2(obs[..., 0], obs[..., 1])
    r = obs[..., 2] * c["r_max"]
    target_phi, target_r = phi + obs[..., 7] * jnp.pi, r + obs[..., 8] * c["r_max"]

    def near(bearing: chex.Array, radius: chex.Array) -> chex.Array:
        x, y = radius * jnp.cos(bearing), radius * jnp.sin(bearing)
        close = jnp.hypot(px - x[..., None], py - y[..., None]) < LOADED_REACH_M
        return jnp.any(close & ~IS_HOOK, -1)

    to_target = jnp.hypot(r * obs[..., 7] * jnp.pi, obs[..., 8] * c["r_max"])
    crowded = near(phi, r) | (near(target_phi, target_r) & (to_target < APPROACH_M))
    e = obs[..., 7] * jnp.pi
    high = jnp.zeros(obs.shape[:-1], bool)
    long = e - jnp.sign(e) * 2 * jnp.pi
    no_way_high = (_slew_margin(c, obs, e, high) < 0) & (_slew_margin(c, obs, long, high) < 0)
    # something close underneath (a building the module would pass over) keeps it high
    floor_close = (obs[..., 12] < 0.3) & (obs[..., 15] < -0.5)
    low = (
        (c["upper"] > 0.5)
        & (obs[..., 10] > 0.5)
        & (obs[..., 16] > 0.5)
        & (crowded | no_way_high)
        & ~floor_close
    )
    target_depth = (obs[..., 3] + obs[..., 9]) * c["h_max"]
    return jnp.where(low, jnp.minimum(c["under_depth"], target_depth), c["h_min"])


FINAL_GAIN = 1.0
"""[1/s] speed per unit of error in the operator's final approach (the last centimetres): there
the speed is proportional to the error, so the action is Lipschitz in the observation and rounding
is not magnified (the environment's scripted operator brakes by the square root alone)"""
PASSING_WINDOW = 0.35
"""slew angle [rad] ahead within which the upper crane keeps its trolley clear of the other crane"""


def clearing_radius(c: dict, obs: chex.Array, slew: chex.Array, under: chex.Array) -> chex.Array:
    """(...,) the trolley error [m] to follow: toward the target, but for the upper crane kept
    clear (inside or outside, whichever side it is on) of the other crane's parts that the slew
    is about to pass within ``PASSING_WINDOW``."""
    r = obs[..., 2] * c["r_max"]
    target = r + obs[..., 8] * c["r_max"]
    phi = jnp.arctan2(obs[..., 0], obs[..., 1])[..., None]
    px, py = _other_crane_points(c, obs)
    bearing, dist = jnp.arctan2(py, px), jnp.hypot(px, py)
    ahead = _positive_angle(jnp.sign(slew)[..., None] * (bearing - phi))
    loaded = obs[..., 10:11] > 0.5
    structure = jnp.where(loaded & ~under[..., None], LOADED_REACH_M, ROPE_REACH_M)
    reach = jnp.where(IS_HOOK, HOOK_REACH_M, structure)
    close = (ahead < jnp.minimum(PASSING_WINDOW, jnp.abs(slew)[..., None])) & (
        jnp.abs(dist - r[..., None]) < reach
    )
    close = close & (obs[..., 16:17] > 0.5) & (c["upper"][..., None] > 0.5)
    outside = r[..., None] >= dist
    lo = jnp.max(jnp.where(close & outside, dist + reach, -CLEAR), -1)
    hi = jnp.min(jnp.where(close & ~outside, dist - reach, CLEAR), -1)
    kept = jnp.where(lo <= hi, jnp.clip(target, lo, hi), target)
    return obs[..., 8] * c["r_max"] + (kept - target)  # the plain error where nothing is close


def gate(c: dict, obs: chex.Array) -> chex.Array:
    """(...,) 0 over the target, rising to 1 at ``GATE_M`` of horizontal distance from it."""
    r = obs[..., 2] * c["r_max"]
    horizontal = jnp.hypot(r * obs[..., 7] * jnp.pi, obs[..., 8] * c["r_max"])
    return jnp.clip(horizontal / GATE_M, 0.0, 1.0)


def scripted_prior(c: dict, obs: chex.Array) -> chex.Array:
    """The scripted operator's action (..., 3) for one crane, from its observation (..., OBS_SIZE).

    Same rule as ``liftpath.operator.scripted.scripted_action`` (raise the hook to travel height,
    slew and trolley over the target, lower onto it, each axis on a braking profile), with two
    additions for two cranes: the slew goes the long way round when the short way would sweep
    through the other crane (``detour``), and the upper crane carries its module under the other
    crane's jib near it (``travel_depth``).
    """
    from liftpath.operator.scripted import PLAN_TOLERANCE

    c = jax.tree_util.tree_map(jax.lax.stop_gradient, c)
    scale = jnp.stack([jnp.full_like(c["r_max"], jnp.pi), c["r_max"], c["h_max"]], -1)
    error = obs[..., 7:10] * scale
    depth = obs[..., 3] * c["h_max"]
    travel = travel_depth(c, obs)
    under = travel > c["h_min"] + 0.5
    slew = detour(c, obs, under)
    error = jnp.stack([slew, clearing_radius(c, obs, slew, under), error[..., 2]], -1)
    over = (jnp.abs(error[..., 0]) < PLAN_TOLERANCE[0]) & (
        jnp.abs(error[..., 1]) < PLAN_TOLERANCE[1]
    )
    at_travel = jnp.abs(depth - travel) <= 0.5
    # (travel / h_max - obs) * h_max rather than travel - obs * h_max: exactly 0 at travel height,
    # where the braking profile's square root would magnify any rounding, and the same bits under
    # XLA (which fuses a * b + c into one FMA) and under onnxruntime (which does not)
    rise = (travel / c["h_max"] - obs[..., 3]) * c["h_max"]
    hoist = jnp.where(over, error[..., 2], rise)
    plan = jnp.where((at_travel | over)[..., None], error[..., :2], 0.0)
    wanted = jnp.concatenate([plan, hoist[..., None]], -1)
    # braking (at most sqrt(2 a |error|)), and in the last centimetres proportional to the error,
    # so the action is Lipschitz in the observation (rounding is not magnified)
    braking = jnp.sqrt(2.0 * c["a_max"] * jnp.abs(wanted)) * 0.8
    speed = jnp.minimum(c["v_max"], jnp.minimum(braking, FINAL_GAIN * jnp.abs(wanted)))
    action = jnp.clip(jnp.sign(wanted) * speed / c["v_max"], -1.0, 1.0)
    return action * (1.0 - obs[..., 11:12])  # a crane that has set its module down stays
