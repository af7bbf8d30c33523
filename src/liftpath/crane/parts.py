"""A crane's parts as VA-OBBs, for any configuration.

Parts, in this order along the second axis of ``crane_boxes``:
mast, jib, counter-jib (with its counterweight), trolley, hoist rope, hook block, load.
The load hangs ``rigging_height`` below the hook point with its long axis along the jib and its
bottom horizontal (the lift's standing assumptions), except inside the approach corridor over its
pick or place point, where the riggers guide it to the module's pose there (``guided_load_yaw``).
Where a crane carries nothing the load box is still returned and ``part_mask`` switches it off.
"""

from __future__ import annotations

import chex
import jax.numpy as jnp

from liftpath.crane.kinematics import hook_position
from liftpath.crane.params import CraneParams

PART_NAMES = ("mast", "jib", "counter_jib", "trolley", "rope", "hook", "load")
MAST, JIB, COUNTER_JIB, TROLLEY, ROPE, HOOK, LOAD = range(len(PART_NAMES))
HANGING_PARTS = (ROPE, HOOK, LOAD)
"""parts that hang below the jib and so can meet the crane's own mast"""
ROPE_HALF_WIDTH = 0.05
HOOK_HALF_WIDTH = 0.4


def _box(
    cx: chex.Array,
    cy: chex.Array,
    cz: chex.Array,
    hx: chex.Array,
    hy: chex.Array,
    hz: chex.Array,
    yaw: chex.Array,
) -> chex.Array:
    return jnp.stack(jnp.broadcast_arrays(cx, cy, cz, hx, hy, hz, yaw), -1)


def in_corridors(
    p: CraneParams,
    q: chex.Array,
    load_size: chex.Array,
    corridors: chex.Array,
    radius: chex.Array,
    height: chex.Array,
) -> chex.Array:
    """(n, 2) true where a crane's load is inside its pick (0) or place (1) approach corridor.

    corridors (n, 2, 4): hook x, y [m], module bottom z [m] and module yaw [rad] at each pose.
    Inside: the hook within ``radius`` of the corridor's axis in plan and the load's bottom less
    than ``height`` above the module's bottom there.
    """
    hook = hook_position(p, q)
    bottom = hook[:, 2] - p.geom("rigging_height") - load_size[:, 2]
    plan = jnp.linalg.norm(hook[:, None, :2] - corridors[..., :2], axis=-1)
    return (plan <= radius) & (bottom[:, None] - corridors[..., 2] < height)


def guided_load_yaw(q: chex.Array, inside: chex.Array, corridors: chex.Array) -> chex.Array:
    """The load's yaw (n,): the module's pose inside a corridor, along the jib elsewhere."""
    yaw = jnp.where(inside[:, 0], corridors[:, 0, 3], q[:, 0])
    return jnp.where(inside[:, 1], corridors[:, 1, 3], yaw)


def crane_boxes(
    p: CraneParams, q: chex.Array, load_size: chex.Array, load_yaw: chex.Array | None = None
) -> chex.Array:
    """Boxes (n, 7 parts, 7) of every crane's parts at q (n, 3); load_size (n, 3) = L, W, H.

    ``load_yaw`` (n,) defaults to the slew: the load along the jib. The hook block and rope turn
    with the load.
    """
    phi, r, h = q[..., 0], q[..., 1], q[..., 2]
    hanging_yaw = phi if load_yaw is None else load_yaw  # rope, hook block and load turn together
    bx, by, zj = p.base[..., 0], p.base[..., 1], p.jib_z
    c, s = jnp.cos(phi), jnp.sin(phi)
    depth, jib_w = p.geom("jib_depth"), p.geom("jib_width")
    drop, trolley_h = p.geom("counterweight_drop"), p.geom("trolley_height")
    hook_h, rigging = p.geom("hook_block_height"), p.geom("rigging_height")
    half_mast = 0.5 * p.geom("mast_width")
    z_hook = zj - h
    rope_top, rope_bottom = zj - trolley_h, z_hook + hook_h
    length, width, height = load_size[..., 0], load_size[..., 1], load_size[..., 2]
    xr, yr = bx + r * c, by + r * s

    half_jib, half_cj = 0.5 * p.jib_length, 0.5 * p.counter_jib_length
    boxes = [
        _box(bx, by, 0.5 * zj, half_mast, half_mast, 0.5 * zj, 0.0),
        _box(
            bx + half_jib * c,
            by + half_jib * s,
            zj + 0.5 * depth,
            half_jib,
            0.5 * jib_w,
            0.5 * depth,
            phi,
        ),
        _box(
            bx - half_cj * c,
            by - half_cj * s,
            zj + 0.5 * (depth - drop),
            half_cj,
            0.5 * jib_w,
            0.5 * (depth + drop),
            phi,
        ),
        _box(
            xr,
            yr,
            zj - 0.5 * trolley_h,
            0.5 * p.geom("trolley_length"),
            0.5 * jib_w,
            0.5 * trolley_h,
            phi,
        ),
        _box(
            xr,
            yr,
            0.5 * (rope_top + rope_bottom),
            ROPE_HALF_WIDTH,
            ROPE_HALF_WIDTH,
            jnp.maximum(0.5 * (rope_top - rope_bottom), 1e-3),
            hanging_yaw,
        ),
        _box(
            xr,
            yr,
            z_hook + 0.5 * hook_h,
            HOOK_HALF_WIDTH,
            HOOK_HALF_WIDTH,
            0.5 * hook_h,
            hanging_yaw,
        ),
        _box(
            xr,
            yr,
            z_hook - rigging - 0.5 * height,
            0.5 * length,
            0.5 * width,
            0.5 * height,
            hanging_yaw,
        ),
    ]
    return jnp.stack(boxes, -2)


def part_mask(loaded: chex.Array) -> chex.Array:
    """(n, 7) true for the parts that exist: all of them, the load only where loaded."""
    present = jnp.ones((*loaded.shape, len(PART_NAMES)), bool)
    return present.at[..., LOAD].set(loaded)
