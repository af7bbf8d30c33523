"""Sweep tables: the obstacles each crane part can come near, per slew sector and trolley band.

The environment steps hundreds of thousands of times a second, so it cannot measure every part
against every obstacle. When a scene is compiled, each crane's slew circle is cut into ``sectors``
and its trolley range into ``bands``; for each cell, an obstacle is kept on a part's list only if
its exact distance to a box holding everything that part can sweep there is below ``cap``. At run
time a part is measured against its cell's list only, so every clearance is exact wherever it is
below ``cap`` and reported as ``cap`` otherwise; the rules (0.6 m, 2 m) lie far below it. The
cranes' clearance to each other has a cap of its own, ``internal_cap`` (15 m): a jib slewing at
full speed needs about 9 m of arc to stop, so a policy must see the other crane coming from
farther than the 5 m that suffices for standing obstacles.

Three lists per cell: the load (as large as the biggest module carried), the hook block and rope
(small), and the upper parts (jib, counter-jib, trolley: their height never changes, so most
obstacles drop out by height alone; the list is empty on sites like the case study). Pairs of
parts of two cranes that can never come within ``cap`` of each other, and the upper parts against
the modules standing on trucks or set down, are left out the same way (``SweepPlan``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import chex
import jax
import jax.numpy as jnp
import numpy as np

from liftpath.crane.params import CraneParams
from liftpath.crane.parts import (
    HANGING_PARTS,
    HOOK,
    LOAD,
    MAST,
    PART_NAMES,
    ROPE,
    crane_boxes,
    guided_load_yaw,
    in_corridors,
    part_mask,
)
from liftpath.geometry.kernels import ROUNDING, distance_components
from liftpath.site.model import Crane, Obstacle

FAR = 1.0e6
INTERNAL_CAP = 15.0
"""[m] the cap of the clearances between the cranes (``SweepPlan.internal_cap``)"""
UPPER_PARTS = (1, 2, 3)
"""jib, counter-jib and trolley: the parts whose height never changes"""
NOTHING_NEAR = -1000
"""``external_id`` where nothing is within the cap"""
DUMMY_DISTANCE = 1.0e5
"""where padding entries of the lists stand: far from everything"""
LANES = 8
"""float32 lanes of the CPU's vector unit: XLA vectorises a kernel loop along its last axis,
fully only where that axis is a multiple of this, so the lists are padded to one"""


@chex.dataclass(frozen=True)
class SweepTables:
    obstacles: chex.Array  # (8, m + 1) rows cx, cy, cz, hx, hy, hz, cos, sin of yaw; last pads
    load: chex.Array  # (n, sectors, bands, k_load) int32 obstacle indices near the load
    hook: chex.Array  # (n, sectors, bands, k_hook) int32 ... near the hook block and rope
    upper: chex.Array  # (n, sectors, k_upper) int32 ... near jib, counter-jib, trolley (may be 0)
    band_min: chex.Array  # (n,) trolley radius where band 0 starts [m]
    band_width: chex.Array  # (n,) [m]


@dataclass(frozen=True)
class SweepPlan:
    """The static part of a compiled scene: which checks can be skipped, proven at compile time."""

    internal_pairs: tuple[tuple[int, int, int, int], ...]
    """(crane i, crane j, part of i, part of j) pairs that can come within ``internal_cap``"""
    upper_meets_modules: bool
    """whether an upper part can come within the cap of a module on its truck or set down"""
    cap: float = 5.0
    """[m] the external clearances are exact below it"""
    internal_cap: float = INTERNAL_CAP
    """[m] the clearances between the cranes are exact below it"""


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
    mid = -math.pi + (2 * np.arange(sectors) + 1) * half_angle
    inner = r0 * math.cos(half_angle)  # the chord closes the sector on the inside
    centre_r = 0.5 * (inner + r1)[None, :]
    shape = (sectors, len(r0))
    return np.stack(
        [
            base[0] + centre_r * np.cos(mid)[:, None],
            base[1] + centre_r * np.sin(mid)[:, None],
            np.full(shape, 0.5 * (z0 + z1)),
            np.broadcast_to(0.5 * (r1 - inner)[None, :] + grow_radial, shape),
            np.broadcast_to(r1[None, :] * math.sin(half_angle) + grow_tangential, shape),
            np.full(shape, 0.5 * (z1 - z0)),
            np.broadcast_to(mid[:, None], shape),
        ],
        -1,
    )


def _near(cells: np.ndarray, boxes: np.ndarray, cap: float) -> list[np.ndarray]:
    """For each cell box, the indices of the obstacle boxes closer than ``cap``."""
    from liftpath.geometry import box_distance

    if len(boxes) == 0:
        return [np.zeros(0, int)] * int(np.prod(cells.shape[:-1]))
    d = box_distance(cells.reshape(-1, 1, 7), boxes[None])
    return [np.flatnonzero(row < cap) for row in d]


def _pad(lists: list[np.ndarray], shape: tuple[int, ...], pad: int, least: int = 1) -> np.ndarray:
    k = -(-max(least, max(len(x) for x in lists)) // LANES) * LANES
    out = np.full((len(lists), k), pad, np.int32)
    for i, x in enumerate(lists):
        out[i, : len(x)] = x
    return out.reshape(*shape, k)


def _obstacle_boxes(comp: np.ndarray) -> np.ndarray:
    return np.concatenate([comp[:, :6], np.arctan2(comp[:, 7], comp[:, 6])[:, None]], 1)


def sweep_tables(
    cranes: Sequence[Crane],
    obstacles: Sequence[Obstacle],
    max_load_size: tuple[float, float, float],
    cap: float = 5.0,
    sectors: int = 512,
    bands: int = 16,
) -> SweepTables:
    """Compile the lists; ``max_load_size`` (length, width, height) bounds every load carried.

    Each cell's box is the slew sector between two trolley radii, grown by the part's half length
    along the jib and half width across (plus what its corners travel while the slew crosses the
    sector), spanning every height the part can take.
    """
    comp = obstacle_components(obstacles)
    m = len(obstacles)
    boxes = _obstacle_boxes(comp[:m]).astype(np.float32)
    length, width, height = max_load_size
    load, hook, upper = [], [], []
    for c in cranes:
        g = c.geometry
        edges = np.linspace(*c.trolley_range, bands + 1)
        z_hook_low = c.jib_height - c.hook_range[1]

        def near(
            half_l: float,
            half_w: float,
            z0: float,
            z1: float,
            c: Crane = c,
            r0: np.ndarray = edges[:-1],
            r1: np.ndarray = edges[1:],
        ) -> list:
            travel = math.hypot(half_l, half_w) * 2 * math.pi / sectors  # corners, across a sector
            cells = _cell_boxes(c.base, sectors, r0, r1, half_l + travel, half_w + travel, z0, z1)
            return _near(cells, boxes, cap)

        load += near(
            0.5 * length, 0.5 * width, z_hook_low - g.rigging_height - height, c.jib_height
        )
        hook += near(0.4, 0.4, z_hook_low, c.jib_height - g.trolley_height)
        # upper parts: the jib and the counter-jib (pointing the other way), trolley included
        half_w = 0.5 * max(g.jib_width, g.trolley_length) + 0.5 * g.jib_width
        z0, z1 = (
            c.jib_height - max(g.counterweight_drop, g.trolley_height),
            c.jib_height + g.jib_depth,
        )
        arms = [
            _cell_boxes(c.base, sectors, np.zeros(1), np.array([reach]), half_w, half_w, z0, z1)
            for reach in (c.jib_length, c.counter_jib_length)
        ]
        arms[1] = np.roll(arms[1], sectors // 2, axis=0)
        upper += [
            np.union1d(a, b) for a, b in zip(*(_near(x, boxes, cap) for x in arms), strict=True)
        ]
    n = len(cranes)
    widths = [(c.trolley_range[1] - c.trolley_range[0]) / bands for c in cranes]
    # far-away rows up to a multiple of LANES: sites a few obstacles apart (a storey's lifts,
    # each beside one more set module) share their compilations
    comp = np.concatenate([comp, np.repeat(comp[-1:], -len(comp) % LANES, 0)])
    return SweepTables(
        obstacles=jnp.asarray(comp.T),  # component-major: see ``capped_clearance``
        load=jnp.asarray(_pad(load, (n, sectors, bands), m)),
        hook=jnp.asarray(_pad(hook, (n, sectors, bands), m)),
        upper=jnp.asarray(_pad(upper, (n, sectors), m, least=0)),
        band_min=jnp.asarray(np.array([c.trolley_range[0] for c in cranes], np.float32)),
        band_width=jnp.asarray(np.array(widths, np.float32)),
    )


def _part_reach(c: Crane, max_load_size: tuple[float, float, float]) -> list[tuple]:
    """For each part: (inner radius, outer radius, lowest z, highest z) over every configuration."""
    g = c.geometry
    (r0, r1), (h0, h1) = c.trolley_range, c.hook_range
    z, length, width, height = c.jib_height, *max_load_size
    load_half = math.hypot(0.5 * length, 0.5 * width)
    half_jib = 0.5 * g.jib_width
    return [
        (0.0, g.mast_width / math.sqrt(2), 0.0, z),
        (0.0, math.hypot(c.jib_length, half_jib), z, z + g.jib_depth),
        (
            0.0,
            math.hypot(c.counter_jib_length, half_jib),
            z - g.counterweight_drop,
            z + g.jib_depth,
        ),
        (r0 - g.trolley_length, r1 + g.trolley_length, z - g.trolley_height, z),
        (r0 - 0.1, r1 + 0.1, z - h1 + g.hook_block_height, z - g.trolley_height),
        (r0 - 0.6, r1 + 0.6, z - h1, z - h0 + g.hook_block_height),
        (
            r0 - load_half,
            r1 + load_half,
            z - h1 - g.rigging_height - height,
            z - h0 - g.rigging_height,
        ),
    ]


def _gap(a: tuple, b: tuple, distance: float) -> float:
    """A lower bound on the distance between two parts' reaches, masts ``distance`` apart."""
    (ai, ao, az0, az1), (bi, bo, bz0, bz1) = a, b
    plan = max(0.0, distance - ao - bo, ai - distance - bo, bi - distance - ao)
    return math.hypot(plan, max(0.0, az0 - bz1, bz0 - az1))


def sweep_plan(
    cranes: Sequence[Crane],
    max_load_size: tuple[float, float, float],
    module_boxes: np.ndarray,
    cap: float = 5.0,
    internal_cap: float = INTERNAL_CAP,
) -> SweepPlan:
    """Prove, once, which checks can never matter. ``module_boxes`` (k, 7): every resting pose."""
    reach = [_part_reach(c, max_load_size) for c in cranes]
    pairs = []
    for i, j in itertools.combinations(range(len(cranes)), 2):
        d = math.dist(cranes[i].base, cranes[j].base)
        for pi, pj in itertools.product(range(len(PART_NAMES)), repeat=2):
            if _gap(reach[i][pi], reach[j][pj], d) < internal_cap:
                pairs.append((i, j, pi, pj))
    z0 = module_boxes[:, 2] - module_boxes[:, 5]
    z1 = module_boxes[:, 2] + module_boxes[:, 5]
    meets = any(
        bool(np.any(np.maximum(parts[k][2] - z1, z0 - parts[k][3]) < cap))
        for parts in reach
        for k in UPPER_PARTS
    )
    return SweepPlan(tuple(pairs), meets, cap=cap, internal_cap=internal_cap)


def cell(tables: SweepTables, q: chex.Array) -> tuple[chex.Array, chex.Array]:
    """Slew sector and trolley band (each (n,) int32) of configurations q (n, 3)."""
    sectors, bands = tables.load.shape[1], tables.load.shape[2]
    sector = jnp.floor((q[:, 0] + jnp.pi) / (2 * jnp.pi) * sectors).astype(jnp.int32)
    band = jnp.floor((q[:, 1] - tables.band_min) / tables.band_width).astype(jnp.int32)
    return jnp.clip(sector, 0, sectors - 1), jnp.clip(band, 0, bands - 1)


@chex.dataclass(frozen=True)
class CappedClearance:
    external: chex.Array  # (n,) least distance to the environment, at most the cap [m]
    external_id: chex.Array  # (n,) obstacle; -1 own mast; -2 - k crane k's module (k < n), then
    # the installed modules; NOTHING_NEAR
    external_part: chex.Array  # (n,) PART_NAMES index of the closest part
    external_ok: chex.Array  # (n,) bool: every part keeps its required clearance
    exempt: chex.Array  # (n,) bool: the load is inside an approach corridor (its own rule)
    nearest_part: chex.Array  # (n, 8) components of the closest part
    nearest_obstacle: chex.Array  # (n, 8) components of the nearest obstacle
    internal: chex.Array  # (n_pairs,) least distance between the cranes of each pair [m], at most
    # plan.internal_cap
    internal_ok: chex.Array  # (n_pairs,) bool


def box_components(boxes: chex.Array) -> chex.Array:
    """(..., 7) boxes as (..., 8) kernel components (cos and sin in place of the yaw)."""
    return jnp.concatenate([boxes[..., :6], jnp.cos(boxes[..., 6:]), jnp.sin(boxes[..., 6:])], -1)


def _split(boxes: chex.Array) -> tuple[chex.Array, ...]:
    """(..., 8) components as a tuple of eight (...) arrays."""
    return tuple(boxes[..., i] for i in range(8))


def _dist(a: chex.Array, b: chex.Array) -> chex.Array:
    return distance_components(_split(a), _split(b))


def min_and_index(d: chex.Array) -> tuple[chex.Array, chex.Array]:
    """Least value along the last axis and its index (ties: lowest index).

    Two plain reductions: XLA's CPU backend vectorises them, while one variadic (value, index)
    reduction compiles to scalar code, 3.4x slower with the distance kernel fused into it.
    """
    least = jnp.min(d, -1)
    index = jax.lax.broadcasted_iota(jnp.int32, d.shape, d.ndim - 1)
    first = jnp.min(jnp.where(d == least[..., None], index, d.shape[-1] - 1), -1)
    return least, first


def _take(x: chex.Array, index: chex.Array) -> chex.Array:
    """x[i, index[i]] for x (n, k, ...) by a one-hot sum (a gather is slow inside vmap)."""
    hot = jnp.arange(x.shape[1])[None, :] == index[:, None]
    hot = hot.reshape(hot.shape + (1,) * (x.ndim - 2))
    return jnp.sum(jnp.where(hot, x, 0), 1).astype(x.dtype)


def capped_clearance(
    tables: SweepTables,
    plan: SweepPlan,
    cranes: CraneParams,
    rules: chex.Array,
    q: chex.Array,
    loaded: chex.Array,
    present: chex.Array,
    load_size: chex.Array,
    corridors: chex.Array,
    resting: chex.Array,
    resting_here: chex.Array,
    installed: chex.Array,
) -> CappedClearance:
    """The scene query on the sweep tables: exact below ``plan.cap``, for configurations q (n, 3).

    ``present`` (n,) switches whole cranes off (stage C1 has one); ``resting`` (n, 7) are the
    modules standing on their trucks or set down, obstacles for every crane where ``resting_here``;
    ``installed`` (m, 7) modules set earlier beside the set-down places, obstacles for every crane.
    """
    n = q.shape[0]
    inside = in_corridors(cranes, q, load_size, corridors, rules[2], rules[3])  # (n, 2)
    parts, exists = _parts(cranes, q, loaded, present, load_size, corridors, inside)
    sector, band = cell(tables, q)
    rows = jnp.arange(n)

    # CHECKS: (parts, obstacle ids (n, k), obstacle components: 8 arrays (n, k)); ids < 0 are
    # dynamic. Each component is gathered on its own so that the kernel reads contiguous rows:
    # gathering (n, k, 8) rows and slicing them makes the fused loop strided, 1.6x slower.
    checks = []
    for part_ids, table in (((LOAD,), tables.load), ((ROPE, HOOK), tables.hook)):
        ids = table[rows, sector, band]
        checks.append((part_ids, ids, tuple(row[ids] for row in tables.obstacles)))
    if tables.upper.shape[-1]:
        ids = tables.upper[rows, sector]
        checks.append((UPPER_PARTS, ids, tuple(row[ids] for row in tables.obstacles)))
    # dynamic: the modules on their trucks, set down or installed, and the crane's own mast
    m = installed.shape[0]
    rest = jnp.concatenate([box_components(resting), box_components(installed), parts[:, MAST]])
    rest_ids = jnp.concatenate([-2 - jnp.arange(n + m), jnp.full((n,), -1)]).astype(jnp.int32)
    here = jnp.concatenate(
        [
            jnp.broadcast_to(resting_here, (n, n)),
            jnp.ones((n, m), bool),
            jnp.eye(n, dtype=bool),
        ],
        -1,
    )
    k = 2 * n + m
    checks.append(
        (
            HANGING_PARTS,
            jnp.broadcast_to(rest_ids, (n, k)),
            _split(jnp.broadcast_to(rest, (n, k, 8))),
            here,
        )
    )
    if plan.upper_meets_modules:
        checks.append(
            (
                UPPER_PARTS,
                jnp.broadcast_to(rest_ids[: n + m], (n, n + m)),
                _split(jnp.broadcast_to(rest[: n + m], (n, n + m, 8))),
                here[:, : n + m],
            )
        )

    # SLOTS: one per (check, part), each with its least distance and that obstacle's column
    least, cols, slot_part, slot_check = [], [], [], []
    for c, (part_ids, _, boxes, *here) in enumerate(checks):
        part = _split(parts[:, jnp.array(part_ids), None])  # (n, parts, 1) each
        d = distance_components(part, tuple(b[:, None] for b in boxes))  # (n, parts, k)
        valid = exists[:, jnp.array(part_ids), None] & (here[0][:, None, :] if here else True)
        m, col = min_and_index(jnp.where(valid, d, FAR))
        least.append(m)
        cols.append(col)
        slot_part += part_ids
        slot_check += [c] * len(part_ids)
    least, cols = jnp.concatenate(least, 1), jnp.concatenate(cols, 1)  # (n, slots)
    nearest, slot = min_and_index(least)
    col = _take(cols, slot)
    which = jnp.array(slot_check)[slot]
    ident, box = jnp.full((n,), -1, jnp.int32), parts[:, MAST]
    for c, (_, ids, boxes, *_) in enumerate(checks):
        ident = jnp.where(which == c, _take(ids, col), ident)
        picked = jnp.stack([_take(b, col) for b in boxes], -1)
        box = jnp.where((which == c)[:, None], picked, box)
    slot_part = np.array(slot_part)
    part_dist = jnp.stack(
        [
            jnp.min(least[:, slot_part == p], -1) if p in slot_part else jnp.full((n,), FAR)
            for p in range(len(PART_NAMES))
        ],
        1,
    )
    part = jnp.array(slot_part)[slot]

    # RULES: the load alone may be exempt, inside its approach corridor
    exempt = jnp.any(inside, -1) & loaded
    required = jnp.where((jnp.arange(7) == LOAD)[None] & exempt[:, None], rules[4], rules[0])
    internal = _internal(parts, exists, plan, n)
    return CappedClearance(
        external=jnp.minimum(nearest, plan.cap),
        external_id=jnp.where(nearest < plan.cap, ident, NOTHING_NEAR),
        external_part=part,
        external_ok=jnp.all(part_dist >= required - ROUNDING, -1),
        exempt=exempt,
        nearest_part=_take(parts, part),
        nearest_obstacle=box,
        internal=jnp.minimum(internal, plan.internal_cap),
        internal_ok=internal >= rules[1] - ROUNDING,
    )


def _parts(
    cranes: CraneParams,
    q: chex.Array,
    loaded: chex.Array,
    present: chex.Array,
    load_size: chex.Array,
    corridors: chex.Array,
    inside: chex.Array,
) -> tuple[chex.Array, chex.Array]:
    """(n, 7, 8) every crane's part components at q, and (n, 7) which of them exist."""
    boxes = crane_boxes(cranes, q, load_size, guided_load_yaw(q, inside, corridors))
    return box_components(boxes), part_mask(loaded) & present[:, None]


def internal_clearance(
    plan: SweepPlan,
    cranes: CraneParams,
    rules: chex.Array,
    q: chex.Array,
    loaded: chex.Array,
    present: chex.Array,
    load_size: chex.Array,
    corridors: chex.Array,
    resting: chex.Array,
    resting_here: chex.Array,
) -> tuple[chex.Array, chex.Array, chex.Array]:
    """The cranes' clearance to each other alone, as ``capped_clearance`` gives it (``internal``
    and ``internal_ok``, (n_pairs,) each), without the site's obstacles; and (n,) whether each
    crane keeps its rule to the modules of the other cranes that rest (``resting`` (n, 7) where
    ``resting_here``), on their trucks or set down."""
    n = q.shape[0]
    inside = in_corridors(cranes, q, load_size, corridors, rules[2], rules[3])
    parts, exists = _parts(cranes, q, loaded, present, load_size, corridors, inside)
    internal = _internal(parts, exists, plan, n)
    near = list(HANGING_PARTS) + (list(UPPER_PARTS) if plan.upper_meets_modules else [])
    d = _dist(parts[:, jnp.array(near), None], box_components(resting)[None, None])
    others = resting_here[None, :] & ~jnp.eye(n, dtype=bool)  # (n, n): crane i, module j
    d = jnp.where(exists[:, jnp.array(near), None] & others[:, None, :], d, FAR)
    exempt = jnp.any(inside, -1) & loaded  # the load inside its corridor keeps that rule
    required = jnp.where((jnp.array(near) == LOAD)[None] & exempt[:, None], rules[4], rules[0])
    modules_ok = jnp.all(jnp.min(d, -1) >= required - ROUNDING, -1)
    return jnp.minimum(internal, plan.internal_cap), internal >= rules[1] - ROUNDING, modules_ok


def _internal(parts: chex.Array, exists: chex.Array, plan: SweepPlan, n: int) -> chex.Array:
    """(n_pairs,) least distance between every pair of cranes, over the pairs of parts that can
    come within the internal cap (proven at compile time; FAR where none can)."""
    out = []
    for i, j in itertools.combinations(range(n), 2):
        pairs = [(a, b) for ci, cj, a, b in plan.internal_pairs if (ci, cj) == (i, j)]
        if not pairs:
            out.append(jnp.array(FAR))
            continue
        a, b = (jnp.array(x) for x in zip(*pairs, strict=True))
        d = _dist(parts[i, a], parts[j, b])
        out.append(jnp.min(jnp.where(exists[i, a] & exists[j, b], d, FAR)))
    return jnp.stack(out) if out else jnp.zeros((0,))
