"""Task generators: which lift each crane does, from where it starts, and who else is on site.

A generator returns a ``TaskPool`` compiled with the scene; resets only draw an index into it, so
no task is built or checked inside a step. Three generators:

- ``case_study_tasks``: the site's current lifts (in the case study, module 9578 with TC1 and
  module 30330 with TC2) from the cranes' start configurations.
- ``random_lift_tasks``: random modules of the site's lifts, random start configurations.
- ``random_site(seed)`` (in ``liftpath.env.sites``): random buildings and crane layouts, for
  policies that must generalise beyond one site; compile each with ``make(site=...)``.

Stages: C1 one crane (the other is not on site), C2 one crane moving beside the other parked
where it blocks part of the learner's workspace, C3 both cranes moving, each with its own lift.
Every start is checked with the clearance engine when the pool is compiled: no crane starts in
breach of a rule.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from liftpath.env.types import FAR_BOX, NEIGHBOURS, NO_SECTOR, TaskPool
from liftpath.errors import LiftpathError
from liftpath.site.model import Module, Site
from liftpath.site.reach import hook_point_for, inverse_kinematics

STAGES = ("c1", "c2", "c3")


def _module_box(module: Module, pose_index: int) -> np.ndarray:
    pose = (module.pick, module.place)[pose_index]
    x, y, z = pose.position
    length, width, height = module.size
    return np.array([x, y, z + height / 2, length / 2, width / 2, height / 2, pose.yaw], np.float32)


def _lift(site: Site, k: int, module: Module) -> dict[str, np.ndarray]:
    crane = site.cranes[k]
    pick = hook_point_for(crane, module, module.pick)
    place = hook_point_for(crane, module, module.place)
    return {
        "pick_hook": pick,
        "place_hook": place,
        "pick_q": inverse_kinematics(crane, pick),
        "place_q": inverse_kinematics(crane, place),
        "load_size": np.array(module.size),
        "corridors": np.array(
            [
                [*pick[:2], module.pick.position[2], module.pick.yaw],
                [*place[:2], module.place.position[2], module.place.yaw],
            ]
        ),
        "module_at_pick": _module_box(module, 0),
        "module_at_place": _module_box(module, 1),
    }


def _no_lift(site: Site, k: int) -> dict[str, np.ndarray]:
    far = np.full(3, 1.0e5)
    start = np.array(site.cranes[k].start)
    return {
        "pick_hook": far,
        "place_hook": far,
        "pick_q": start,
        "place_q": start,
        "load_size": np.zeros(3),
        "corridors": np.full((2, 4), 1.0e5),
        "module_at_pick": FAR_BOX,
        "module_at_place": FAR_BOX,
    }


def _pool(rows: list[dict[str, np.ndarray]]) -> TaskPool:
    """Stack task dicts (each field shaped (n, ...)) into a pool."""
    fields = {k: jnp.asarray(np.stack([r[k] for r in rows]).astype(np.float32)) for k in rows[0]}
    fields["active"] = fields["active"].astype(bool)
    fields["present"] = fields["present"].astype(bool)
    if "blocked" not in fields:
        fields["blocked"] = jnp.full((*fields["active"].shape, 2, 2), NO_SECTOR)
    return TaskPool(**fields)


def _with_parked_ways(site: Site, pool: TaskPool) -> tuple[TaskPool, np.ndarray]:
    """The pool with the sectors its parked cranes block (``env.core.parked_ways``), and (p,)
    whether each task can be done at all."""
    from liftpath.env.core import parked_ways

    reachable, sectors = parked_ways(site, pool)
    return pool.replace(blocked=jnp.asarray(sectors)), reachable


def _task(
    site: Site,
    lifts: list[Module | None],
    start_q: np.ndarray,
    active: list[bool],
    present: list[bool],
) -> dict[str, np.ndarray]:
    per_crane = [
        _lift(site, k, m) if m is not None else _no_lift(site, k) for k, m in enumerate(lifts)
    ]
    task = {key: np.stack([c[key] for c in per_crane]) for key in per_crane[0]}
    task.update(
        start_q=np.asarray(start_q, float), active=np.array(active), present=np.array(present)
    )
    return task


def _check_stage(site: Site, stage: str) -> None:
    if stage not in STAGES:
        raise LiftpathError(f"stage: unknown stage {stage!r} (expected one of {', '.join(STAGES)})")
    if stage != "c1" and len(site.cranes) != 2:
        raise LiftpathError(
            f"stage {stage}: needs a site with two cranes, {site.name!r} has {len(site.cranes)}"
        )


def _lifts_by_crane(site: Site) -> list[list[Module]]:
    return [[m for m in site.modules if m.crane == c.id] for c in site.cranes]


def case_study_tasks(site: Site, stage: str) -> TaskPool:
    """The site's current lifts from the cranes' start configurations.

    C1 and C2 give one task per crane with a current lift (that crane learns; in C2 the other is
    parked at its start), C3 one task with every crane lifting.
    """
    _check_stage(site, stage)
    current = [None] * len(site.cranes)
    for module_id in site.current_lifts:
        module = site.module(module_id)
        current[site.crane_index(module.crane)] = module
    if all(m is None for m in current):
        raise LiftpathError(f"site {site.name!r} has no current lifts")
    start = np.array([c.start for c in site.cranes])
    n = len(site.cranes)
    if stage == "c3":
        busy = [m is not None for m in current]
        return _pool([_task(site, current, start, busy, [True] * n)])
    rows = []
    for k, module in enumerate(current):
        if module is None:
            continue
        lifts = [module if j == k else None for j in range(n)]
        one = [j == k for j in range(n)]
        rows.append(_task(site, lifts, start, one, one if stage == "c1" else [True] * n))
    return _pool(rows) if stage == "c1" else _with_parked_ways(site, _pool(rows))[0]


def _random_q(crane: object, rng: np.random.Generator) -> np.ndarray:
    (r0, r1), (h0, h1) = crane.trolley_range, crane.hook_range
    return np.array(
        [
            rng.uniform(-math.pi, math.pi),
            rng.uniform(r0, r1),
            rng.uniform(h0, min(h1, h0 + 0.5 * (h1 - h0))),
        ]
    )


def _parked_q(
    site: Site, learner: int, parked: int, lift: Module, rng: np.random.Generator
) -> np.ndarray:
    """A parked configuration of the other crane aimed at a point of the learner's lift."""
    crane, other = site.cranes[parked], site.cranes[learner]
    pick = hook_point_for(other, lift, lift.pick)[:2]
    place = hook_point_for(other, lift, lift.place)[:2]
    aim = pick + rng.uniform(0.2, 0.8) * (place - pick)
    dx, dy = aim - np.array(crane.base)
    (r0, r1), (h0, h1) = crane.trolley_range, crane.hook_range
    slew = math.atan2(dy, dx) + rng.uniform(-0.35, 0.35)
    return np.array([slew, rng.uniform(r0, r1), rng.uniform(h0, h0 + 0.4 * (h1 - h0))])


def random_lift_tasks(
    site: Site,
    stage: str,
    n_tasks: int,
    seed: int = 0,
    crane: int | None = None,
    neighbours: float = 0.0,
) -> TaskPool:
    """``n_tasks`` random lifts of the site's modules from random, rule-abiding starts.

    ``crane`` (C1 and C2): the index of the crane that lifts in every task; by default each task
    draws one of the cranes that have modules. ``neighbours``: the share of the tasks in which
    some of the modules beside each lift's place are already set (``set_neighbours``)."""
    from liftpath.env.core import safe_tasks

    _check_stage(site, stage)
    rng = np.random.default_rng(seed)
    by_crane = _lifts_by_crane(site)
    if not any(by_crane):
        raise LiftpathError(f"site {site.name!r} has no modules to lift")
    if crane is not None and not by_crane[crane]:
        raise LiftpathError(f"site {site.name!r}: crane {site.cranes[crane].id} has no modules")
    kept: list[TaskPool] = []
    count = 0
    for _ in range(20):
        pool = _pool(
            [
                _random_task(site, stage, by_crane, rng, crane, neighbours)
                for _ in range(2 * n_tasks + 8)
            ]
        )
        ok = safe_tasks(site, pool)
        if stage == "c2":  # the parked crane must leave the learner a way round
            pool, reachable = _with_parked_ways(site, pool)
            ok = ok & reachable
        safe = np.flatnonzero(ok)[: n_tasks - count]
        kept.append(on_host(lambda x, s=safe: x[s], pool))
        count += len(safe)
        if count == n_tasks:
            return concat_pools(kept)
    raise LiftpathError(f"could not find {n_tasks} safe random {stage} tasks on {site.name!r}")


def _random_task(
    site: Site,
    stage: str,
    by_crane: list[list[Module]],
    rng: np.random.Generator,
    crane: int | None = None,
    neighbours: float = 0.0,
) -> dict[str, np.ndarray]:
    n = len(site.cranes)
    start = np.array([_random_q(c, rng) for c in site.cranes])
    if stage == "c3":
        lifts = [mods[rng.integers(len(mods))] if mods else None for mods in by_crane]
        task = _task(site, lifts, start, [m is not None for m in lifts], [True] * n)
    else:
        k = int(rng.choice([j for j, m in enumerate(by_crane) if m])) if crane is None else crane
        lifts = [None] * n
        lifts[k] = by_crane[k][rng.integers(len(by_crane[k]))]
        active = [j == k for j in range(n)]
        if stage == "c2":
            start[1 - k] = _parked_q(site, k, 1 - k, lifts[k], rng)
        task = _task(site, lifts, start, active, active if stage == "c1" else [True] * n)
    if neighbours:  # no draw without them: pools stay as they were
        drawn = rng.random() < neighbours
        task["neighbours"] = (
            _set_neighbours(site, lifts, rng) if drawn else np.tile(FAR_BOX, (n, NEIGHBOURS, 1))
        )
    return task


NEIGHBOUR_GAP_M = 2.5
"""[m] the widest gap, beyond the modules' half-lengths, at which a module counts as beside
another's place (the case study's rows: 0.05 m along a row, 2 m across the corridor)"""


def _set_neighbours(site: Site, lifts: list[Module | None], rng: np.random.Generator) -> np.ndarray:
    """(n, NEIGHBOURS, 7) for each lift, each of the (at most NEIGHBOURS) nearest modules beside
    its place set there with even odds, as boxes; FAR_BOX elsewhere. A module some crane lifts
    in the task is never among them."""
    lifted = {m.id for m in lifts if m is not None}
    boxes = np.tile(FAR_BOX, (len(lifts), NEIGHBOURS, 1))
    for k, lift in enumerate(lifts):
        if lift is None:
            continue
        near = []
        for m in site.modules:
            reach = (max(m.size[:2]) + max(lift.size[:2])) / 2 + NEIGHBOUR_GAP_M
            d = math.dist(m.place.position[:2], lift.place.position[:2])
            if m.storey == lift.storey and m.id not in lifted and d <= reach:
                near.append((d, m.id))
        for j, (_, module_id) in enumerate(sorted(near)[:NEIGHBOURS]):
            if rng.random() < 0.5:
                boxes[k, j] = _module_box(site.module(module_id), 1)
    return boxes


def concat_pools(pools: list[TaskPool]) -> TaskPool:
    """One pool holding the tasks of several."""
    return on_host(lambda *x: np.concatenate(x, 0), *pools)


def on_host(fn: Callable, *pools: TaskPool) -> TaskPool:
    """``fn`` applied to every field of the pools as NumPy arrays: slicing and stacking pools
    on the host compiles nothing (as JAX operations, each field's shape compiled its own)."""
    return jax.tree_util.tree_map(lambda *x: jnp.asarray(fn(*map(np.asarray, x))), *pools)
