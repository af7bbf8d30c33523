"""Training lanes: the environments a stage trains on, each filling some of the crane slots.

PPO's batch holds M rows of trajectory per crane slot (TowerCrane1, TowerCrane2): arrays shaped
(..., M, n_slots, ...). Where the rows come from is a stage's lanes:

- C3: one lane, the dual-crane environment, whose two cranes fill the two slots.
- C2: one lane per crane, a dual-crane environment in which only that crane has lifts (the
  other stays parked). Each network is evaluated on its own crane's steps only, never on the
  rows where its crane idles.
- C1: one lane per crane, an environment of that crane alone on site. It is the same MDP as the
  dual-crane environment with the other crane absent (nothing of an absent crane is measured,
  its mast included), and steps about 1.8x faster.

Every lane runs ``num_envs / n_lanes`` environments, so an update always takes
``num_envs x num_steps`` environment steps.

**Rehearsal** (``rehearse``): a share of a stage's training lifts are the earlier stages' (C2: C1
lifts, the other crane off site; C3: C1 and C2 lifts, one crane parked or absent), in the same
lanes, so that the network keeps what it learned there. A network trained through C3 alone lifts
only beside a moving crane: seed 1's C3 policy of the plain network's design
(``configs/default.yaml``) did 92 % of C3 lifts but 19 % of C1's and 24 % of C2's.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import chex
import jax.numpy as jnp
import numpy as np

from liftpath.crane.params import CraneParams, crane_params
from liftpath.env.core import DualCraneEnv
from liftpath.env.core import make_env as make_site_env
from liftpath.env.factory import resolve_site
from liftpath.env.tasks import STAGES, concat_pools, on_host, random_lift_tasks
from liftpath.env.types import pack_tasks
from liftpath.shield import shielded
from liftpath.site.model import Site


@chex.dataclass(frozen=True)
class LaneParams:
    """The values of a stage's lanes."""

    lanes: tuple  # EnvParams per lane
    cranes: CraneParams  # (n_slots, ...) the crane of every slot (the residual prior reads it)


@dataclass(frozen=True)
class Lane:
    """One environment of the stage and the crane slots its cranes fill."""

    env: DualCraneEnv
    cranes: tuple[int, ...]
    """the environment's cranes that train"""
    slots: tuple[int, ...]
    """the crane slot each of them fills"""


@dataclass(frozen=True)
class Lanes:
    """The lanes of a stage (static: shapes and indices, no arrays)."""

    lanes: tuple[Lane, ...]
    n_slots: int

    @classmethod
    def whole(cls, env: DualCraneEnv) -> Lanes:
        """One environment whose every crane is its own slot."""
        cranes = tuple(range(env.n_cranes))
        return cls((Lane(env, cranes, cranes),), env.n_cranes)

    def source(self, slot: int) -> tuple[int, int] | None:
        """(lane, crane of its environment) filling ``slot``; None if no lane trains it."""
        for i, lane in enumerate(self.lanes):
            if slot in lane.slots:
                return i, lane.cranes[lane.slots.index(slot)]
        return None

    def counts_episodes(self) -> tuple[bool, ...]:
        """Per slot: whether its rows count their lane's episodes (one slot per lane does)."""
        return tuple(
            (src := self.source(s)) is not None and self.lanes[src[0]].slots[0] == s
            for s in range(self.n_slots)
        )

    def to_slots(self, per_lane: list[chex.Array]) -> chex.Array:
        """Per-lane arrays (M, env cranes, ...) as one (M, n_slots, ...); zeros in untrained
        slots."""
        columns = []
        for s in range(self.n_slots):
            src = self.source(s)
            if src is None:
                columns.append(jnp.zeros_like(per_lane[0][:, 0]))
            else:
                columns.append(per_lane[src[0]][:, src[1]])
        return jnp.stack(columns, 1)

    def broadcast_to_slots(self, per_lane: list[chex.Array]) -> chex.Array:
        """Per-lane figures (M,), one per environment, on every slot of their lane (M, n_slots)."""
        return self.to_slots(
            [
                jnp.broadcast_to(x[:, None], (x.shape[0], lane.env.n_cranes))
                for x, lane in zip(per_lane, self.lanes, strict=True)
            ]
        )

    def to_lane(self, lane: int, slotted: chex.Array) -> chex.Array:
        """(M, n_slots, ...) as lane ``lane``'s (M, env cranes, ...); zeros for its other
        cranes."""
        here = self.lanes[lane]
        columns = [
            slotted[:, here.slots[here.cranes.index(c)]]
            if c in here.cranes
            else jnp.zeros_like(slotted[:, 0])
            for c in range(here.env.n_cranes)
        ]
        return jnp.stack(columns, 1)

    def per_lane(self, num_envs: int) -> int:
        """Environments in each lane."""
        return num_envs // len(self.lanes)


def rehearsed_tasks(
    site: Site, stage: str, n_tasks: int, seed: int, rehearse: float, neighbours: float = 0.0
) -> object:
    """``n_tasks`` random lifts of ``stage``, of which ``rehearse`` (a fraction) are the earlier
    stages' in equal shares, each drawn with its own seed; ``neighbours`` of every stage's with
    modules already set beside their places."""
    earlier = STAGES[: STAGES.index(stage)] if len(site.cranes) > 1 else ()
    old = round(rehearse * n_tasks) if earlier else 0
    pools = [random_lift_tasks(site, stage, n_tasks - old, seed, neighbours=neighbours)]
    for i, s in enumerate(earlier):
        n = old // len(earlier) + (i < old % len(earlier))
        if n:
            pools.append(
                random_lift_tasks(site, s, n, seed + 7919 * (i + 1), neighbours=neighbours)
            )
    return concat_pools(pools)


def alone(site: Site, k: int) -> Site:
    """The site with crane ``k`` only, and only its modules."""
    crane = site.cranes[k]
    modules = tuple(m for m in site.modules if m.crane == crane.id)
    ids = {m.id for m in modules}
    current = tuple(m for m in site.current_lifts if m in ids)
    return dataclasses.replace(site, cranes=(crane,), modules=modules, current_lifts=current)


def stage_lanes(
    site: Site | str | None,
    stage: str,
    n_tasks: int,
    seed: int,
    shield: bool = False,
    rehearse: float = 0.0,
    neighbours: float = 0.0,
    **env_kwargs: object,
) -> tuple[Lanes, LaneParams]:
    """The lanes of ``stage`` on ``site``: ``n_tasks`` random lifts (``rehearse`` of them the
    earlier stages', ``neighbours`` with modules set beside their places), drawn and checked once
    as for the dual-crane environment, then split by the crane that lifts (see above); every
    command through the anti-collision shield if ``shield`` (``liftpath.shield``)."""
    site = resolve_site(site)

    def make_env(on: Site, pool: object, **kwargs: object) -> tuple:
        env, params = make_site_env(on, pool, **kwargs)
        return (shielded(env, on, float(params.dt)) if shield else env), params

    tasks = rehearsed_tasks(site, stage, n_tasks, seed, rehearse, neighbours)
    cranes = crane_params(site.cranes)
    if stage == "c3" or len(site.cranes) == 1:
        env, params = make_env(site, tasks, **env_kwargs)
        return Lanes.whole(env), LaneParams(lanes=(params,), cranes=cranes)
    if stage == "c2":
        env, whole = make_env(site, tasks, **env_kwargs)
    lanes, lane_params = [], []
    active = np.asarray(tasks.active)
    for k in np.flatnonzero(active.any(0)):
        k = int(k)
        rows = np.flatnonzero(active[:, k])
        if stage == "c1":  # the other crane is not on site: an environment of this one alone
            own = on_host(lambda x, r=rows, k=k: x[r][:, k : k + 1], tasks)
            lane_env, p = make_env(alone(site, k), own, **env_kwargs)
            lanes.append(Lane(lane_env, (0,), (k,)))
        else:
            mine = on_host(lambda x, r=rows: x[r], whole.tasks)
            p = whole.replace(tasks=mine, task_table=pack_tasks(mine))
            lanes.append(Lane(env, (k,), (k,)))
        lane_params.append(p)
    return Lanes(tuple(lanes), len(site.cranes)), LaneParams(
        lanes=tuple(lane_params), cranes=cranes
    )
