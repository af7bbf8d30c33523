"""Sweep tables: the obstacles each crane part can come near, per slew sector and trolley band.

The environment steps millions of times a second, so it cannot measure every part against every
obstacle. When a scene is compiled, each crane's slew circle is cut into ``sectors`` and its
trolley range into ``bands``; for each cell, every obstacle whose bounding circle stays farther
than ``cap`` from everything the crane's parts can sweep there is dropped. At run time a part is
measured only against its cell's list, so a clearance is exact wherever it is below ``cap`` and
reported as ``cap`` otherwise (``capped_clearance``); the rules (0.6 m, 2 m) lie far below it.

Two lists per cell: the hanging parts (rope, hook and a load as large as the biggest module, by
slew sector and trolley band) and the upper parts (jib, counter-jib and trolley, by slew sector;
their height never changes, so most obstacles drop out by height alone).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import chex
import jax
import jax.numpy as jnp
import numpy as np

from liftpath.crane.params import CraneParams
from liftpath.crane.parts import (
    HANGING_PARTS,
    LOAD,
    MAST,
    crane_boxes,
    guided_load_yaw,
    in_corridors,
    part_mask,
)
from liftpath.geometry.kernels import ROUNDING, distance_components
from liftpath.site.model import Crane, Obstacle

FAR = 1.0e6
UPPER_PARTS = (1, 2, 3)
"""jib, counter-jib and trolley: the parts whose height never changes"""

DUMMY_DISTANCE = 1.0e5
"""where padding entries of the lists stand: far from everything"""


@chex.dataclass(frozen=True)
class SweepTables:
    obstacles: chex.Array  # (m + 1, 8) cx, cy, cz, hx, hy, hz, cos yaw, sin yaw; last is padding
    hanging: chex.Array  # (n, sectors, bands, k_hanging) int32 obstacle indices
    upper: chex.Array  # (n, sectors, k_upper) int32 obstacle indices
    band_min: chex.Array  # (n,) trolley radius where band 0 starts [m]
    band_width: chex.Array  # (n,) [m]


def obstacle_components(obstacles: Sequence[Obstacle]) -> np.ndarray:
    """Obstacles as kernel components (m + 1, 8), with a far-away padding box last."""
    rows = [
        (*o.center, *(0.5 * np.asarray(o.size)), math.cos(o.yaw), math.sin(o.yaw))
        for o in obstacles
    ]
    rows.append((DUMMY_DISTANCE, DUMMY_DISTANCE, DUMMY_DISTANCE, 0.1, 0.1, 0.1, 1.0, 0.0))
    return np.array(rows, np.float32)


def _cell_boxes(
    base: tuple[float, float],
    sectors: int,
    r0: np.ndarray,
    r1: np.ndarray,
    grow_radial: float,
    grow_tangential: float,
    z0: float,
    z1: float,
) -> np.ndarray:
    """Boxes (sectors, len(r0), 7) holding every slew sector x radial interval, grown in plan."""
    half_angle = math.pi / sectors
    mid = -math.pi + (2 * np.arange(sectors) + 1) * half_angle  # (sectors,)
    inner = r0 * math.cos(half_angle)  # the chord closes the sector on the inside
    centre_r = 0.5 * (inner + r1)[None, :]
    cx = base[0] + centre_r * np.cos(mid)[:, None]
    cy = base[1] + centre_r * np.sin(mid)[:, None]
    hx = 0.5 * (r1 - inner)[None, :] + grow_radial
    hy = r1[None, :] * math.sin(half_angle) + grow_tangential
    shape = cx.shape
    return np.stack(
        [
            cx,
            cy,
            np.full(shape, 0.5 * (z0 + z1)),
            hx + 0 * cx,
            hy + 0 * cx,
            np.full(shape, 0.5 * (z1 - z0)),
            np.broadcast_to(mid[:, None], shape),
        ],
        -1,
    )


def _near(cells: np.ndarray, boxes: np.ndarray, cap: float) -> list[np.ndarray]:
    """For each cell box, the indices of the obstacle boxes closer than ``cap``."""
    from liftpath.geometry import box_distance

    d = box_distance(cells.reshape(-1, 1, 7), boxes[None])
    return [np.flatnonzero(row < cap) for row in d]


def _pad(lists: list[np.ndarray], shape: tuple[int, ...], pad: int) -> np.ndarray:
    k = max(1, max(len(x) for x in lists))
    out = np.full((len(lists), k), pad, np.int32)
    for i, x in enumerate(lists):
        out[i, : len(x)] = x
    return out.reshape(*shape, k)


def sweep_tables(
    cranes: Sequence[Crane],
    obstacles: Sequence[Obstacle],
    max_load_size: tuple[float, float, float],
    cap: float = 5.0,
    sectors: int = 512,
    bands: int = 16,
) -> SweepTables:
    """Compile the lists; ``max_load_size`` (length, width, height) bounds every load carried.

    Every cell is covered by a box: the slew sector between two trolley radii, grown by half the
    load's length along the jib and half its width across (plus what the load's corners travel
    while the slew crosses the sector). An obstacle stays on the cell's list when its exact
    distance to that box is below ``cap``, so nothing a part can come within ``cap`` of is left out.
    """
    comp = obstacle_components(obstacles)
    m = len(obstacles)
    boxes = np.concatenate([comp[:m, :6], np.arctan2(comp[:m, 7], comp[:m, 6])[:, None]], 1).astype(
        np.float32
    )
    length, width, height = max_load_size
    corner_travel = math.hypot(length, width) * math.pi / sectors
    hanging, upper = [], []
    for c in cranes:
        g = c.geometry
        r_lo, r_hi = c.trolley_range
        edges = np.linspace(r_lo, r_hi, bands + 1)
        lowest = c.jib_height - c.hook_range[1] - g.rigging_height - height
        cells = _cell_boxes(
            c.base,
            sectors,
            edges[:-1],
            edges[1:],
            max(0.5 * length, 0.4) + corner_travel,
            max(0.5 * width, 0.4) + corner_travel,
            lowest,
            c.jib_height - g.trolley_height,
        )
        hanging += _near(cells, boxes, cap)
        top, bottom = (
            c.jib_height + g.jib_depth,
            c.jib_height - max(g.counterweight_drop, g.trolley_height),
        )
        half_w = 0.5 * max(g.jib_width, g.trolley_length) + 0.5 * g.jib_width
        jib = _cell_boxes(
            c.base, sectors, np.array([0.0]), np.array([c.jib_length]), half_w, half_w, bottom, top
        )
        counter = _cell_boxes(
            c.base,
            sectors,
            np.array([0.0]),
            np.array([c.counter_jib_length]),
            half_w,
            half_w,
            bottom,
            top,
        )
        counter = np.roll(counter, sectors // 2, axis=0)  # the counter-jib points the other way
        near_jib, near_counter = _near(jib, boxes, cap), _near(counter, boxes, cap)
        upper += [np.union1d(a, b) for a, b in zip(near_jib, near_counter, strict=True)]
    n = len(cranes)
    return SweepTables(
        obstacles=jnp.asarray(comp),
        hanging=jnp.asarray(_pad(hanging, (n, sectors, bands), m)),
        upper=jnp.asarray(_pad(upper, (n, sectors), m)),
        band_min=jnp.asarray(np.array([c.trolley_range[0] for c in cranes], np.float32)),
        band_width=jnp.asarray(
            np.array(
                [(c.trolley_range[1] - c.trolley_range[0]) / bands for c in cranes], np.float32
            )
        ),
    )


def cell(tables: SweepTables, q: chex.Array) -> tuple[chex.Array, chex.Array]:
    """Slew sector and trolley band (each (n,) int32) of configurations q (n, 3)."""
    sectors, bands = tables.hanging.shape[1], tables.hanging.shape[2]
    sector = jnp.floor((q[:, 0] + jnp.pi) / (2 * jnp.pi) * sectors).astype(jnp.int32)
    band = jnp.floor((q[:, 1] - tables.band_min) / tables.band_width).astype(jnp.int32)
    return jnp.clip(sector, 0, sectors - 1), jnp.clip(band, 0, bands - 1)


@chex.dataclass(frozen=True)
class CappedClearance:
    external: chex.Array  # (n,) least distance to the environment, at most the cap [m]
    external_id: chex.Array  # (n,) obstacle index; -1 own mast; -2 - k module resting for crane k
    external_part: chex.Array  # (n,) PART_NAMES index of the closest part
    external_ok: chex.Array  # (n,) bool: every part keeps its required clearance
    nearest_part: chex.Array  # (n, 8) components of the closest part
    nearest_obstacle: chex.Array  # (n, 8) components of the nearest obstacle
    internal: chex.Array  # (n_pairs,) least distance between the cranes of each pair, capped [m]
    internal_parts: chex.Array  # (n_pairs, 2) closest part of each crane
    internal_ok: chex.Array  # (n_pairs,) bool


def part_components(boxes: chex.Array) -> chex.Array:
    """Crane part boxes (n, 7, 7) as kernel components (n, 7, 8)."""
    return _box_components(boxes)


def _unstack(x: chex.Array) -> tuple[chex.Array, ...]:
    return tuple(x[..., i] for i in range(8))


def _dist(a: chex.Array, b: chex.Array) -> chex.Array:
    return distance_components(_unstack(a), _unstack(b))


def capped_clearance(
    tables: SweepTables,
    cranes: CraneParams,
    rules: chex.Array,
    q: chex.Array,
    loaded: chex.Array,
    present: chex.Array,
    load_size: chex.Array,
    corridors: chex.Array,
    resting: chex.Array,
    resting_here: chex.Array,
    cap: float,
) -> CappedClearance:
    """The scene query on the sweep tables: exact below ``cap``, for configurations q (n, 3).

    ``present`` (n,) switches whole cranes off (stage C1 has one); ``resting`` (n, 7) are the
    modules standing on their trucks or set down, obstacles for every crane where ``resting_here``.
    """
    n = q.shape[0]
    inside = in_corridors(cranes, q, load_size, corridors, rules[2], rules[3])  # (n, 2)
    boxes = crane_boxes(cranes, q, load_size, guided_load_yaw(q, inside, corridors))
    parts = part_components(boxes)  # (n, 7, 8)
    exists = part_mask(loaded) & present[:, None]
    sector, band = cell(tables, q)
    rows = jnp.arange(n)
    near_hanging = tables.hanging[rows, sector, band]  # (n, kh)
    near_upper = tables.upper[rows, sector]  # (n, ku)
    hanging, upper = jnp.array(HANGING_PARTS), jnp.array(UPPER_PARTS)
    obst_hang, obst_up = tables.obstacles[near_hanging], tables.obstacles[near_upper]

    # STATIC OBSTACLES from the cell's lists
    d_hang = _dist(parts[:, hanging, None], obst_hang[:, None])  # (n, 3, kh)
    d_up = _dist(parts[:, upper, None], obst_up[:, None])  # (n, 3, ku)

    # DYNAMIC OBSTACLES: resting modules, and the own mast for the hanging parts
    rest = jnp.concatenate([_box_components(resting), parts[:, MAST]], 0)  # (n + n, 8)
    moving = parts[:, 1:]  # (n, 6, 8)
    d_dyn = _dist(moving[:, :, None], rest[None, None])  # (n, 6, 2n)
    own_mast = jnp.arange(2 * n)[None, None, :] == (n + rows)[:, None, None]
    is_hanging = jnp.isin(jnp.arange(1, 7), hanging)[None, :, None]
    dyn_valid = jnp.concatenate([jnp.broadcast_to(resting_here, (n, n)), own_mast[:, 0, n:]], -1)
    dyn_valid = jnp.where(own_mast, is_hanging, dyn_valid[:, None, :])
    d_dyn = jnp.where(dyn_valid, d_dyn, FAR)

    # PER PART: the nearest of each kind, found by one reduction that keeps value and column
    d_hang = jnp.where(exists[:, hanging, None], d_hang, FAR)
    d_up = jnp.where(exists[:, upper, None], d_up, FAR)
    d_dyn = jnp.where(exists[:, 1:, None], d_dyn, FAR)
    m_hang, c_hang = min_and_index(d_hang)  # (n, 3)
    m_up, c_up = min_and_index(d_up)  # (n, 3)
    m_dyn, c_dyn = min_and_index(d_dyn)  # (n, 6), parts 1-6
    dyn_ids = jnp.concatenate([-2 - jnp.arange(n), jnp.full((n,), -1)]).astype(jnp.int32)
    rest_b = jnp.broadcast_to(rest, (n, 2 * n, 8))
    dist, ident, box = [jnp.full((n,), FAR)], [jnp.full((n,), -1)], [parts[:, MAST]]
    for p in range(1, 7):
        static, i = (m_hang, c_hang, near_hanging, obst_hang), HANGING_PARTS
        if p in UPPER_PARTS:
            static, i = (m_up, c_up, near_upper, obst_up), UPPER_PARTS
        m_s, c_s, ids_s, boxes_s = static
        j = i.index(p)
        dynamic = m_dyn[:, p - 1] < m_s[:, j]
        dist.append(jnp.where(dynamic, m_dyn[:, p - 1], m_s[:, j]))
        ident.append(
            jnp.where(dynamic, _take(dyn_ids[None], c_dyn[:, p - 1]), _take(ids_s, c_s[:, j]))
        )
        box.append(
            jnp.where(dynamic[:, None], _take(rest_b, c_dyn[:, p - 1]), _take(boxes_s, c_s[:, j]))
        )
    part_dist, part_id, part_box = jnp.stack(dist, 1), jnp.stack(ident, 1), jnp.stack(box, 1)
    least, part = min_and_index(part_dist)

    # RULES: the load alone may be exempt, inside its approach corridor
    exempt = jnp.any(inside, -1) & loaded
    required = jnp.where((jnp.arange(7) == LOAD)[None] & exempt[:, None], rules[4], rules[0])
    internal, internal_parts = _internal(parts, exists)
    return CappedClearance(
        external=jnp.minimum(least, cap),
        external_id=_take(part_id, part),
        external_part=part,
        external_ok=jnp.all(part_dist >= required - ROUNDING, -1),
        nearest_part=_take(parts, part),
        nearest_obstacle=_take(part_box, part),
        internal=jnp.minimum(internal, cap),
        internal_parts=internal_parts,
        internal_ok=internal >= rules[1] - ROUNDING,
    )


def min_and_index(d: chex.Array) -> tuple[chex.Array, chex.Array]:
    """Least value along the last axis and its index, in one reduction (ties: lowest index).

    ``jnp.min`` and ``jnp.argmin`` side by side make XLA compute ``d`` twice, fused into each.
    """
    index = jax.lax.broadcasted_iota(jnp.int32, d.shape, d.ndim - 1)

    def keep_less(a: tuple, b: tuple) -> tuple:
        (av, ai), (bv, bi) = a, b
        take_b = (bv < av) | ((bv == av) & (bi < ai))
        return jnp.where(take_b, bv, av), jnp.where(take_b, bi, ai)

    init = (jnp.array(jnp.inf, d.dtype), jnp.array(0, jnp.int32))
    return jax.lax.reduce((d, index), init, keep_less, (d.ndim - 1,))


def _take(x: chex.Array, index: chex.Array) -> chex.Array:
    """x[i, index[i]] for x (n, k, ...) by a one-hot sum (a gather is slow inside vmap)."""
    hot = jnp.arange(x.shape[1])[None, :] == index[:, None]
    hot = hot.reshape(hot.shape + (1,) * (x.ndim - 2))
    return jnp.sum(jnp.where(hot, x, 0), 1).astype(x.dtype)


def _box_components(boxes: chex.Array) -> chex.Array:
    return jnp.concatenate([boxes[..., :6], jnp.cos(boxes[..., 6:]), jnp.sin(boxes[..., 6:])], -1)


def _internal(parts: chex.Array, exists: chex.Array) -> tuple[chex.Array, chex.Array]:
    n, p = exists.shape
    pairs = list(itertools.combinations(range(n), 2))
    if not pairs:
        return jnp.zeros((0,)), jnp.zeros((0, 2), jnp.int32)
    i, j = (jnp.array(x) for x in zip(*pairs, strict=True))
    d = _dist(parts[i][:, :, None], parts[j][:, None, :])  # (pairs, 7, 7)
    d = jnp.where(exists[i][:, :, None] & exists[j][:, None, :], d, FAR).reshape(len(pairs), -1)
    least, flat = min_and_index(d)
    return least, jnp.stack([flat // p, flat % p], -1)
