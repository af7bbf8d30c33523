"""Environment data: the task pool, the parameters and the state, all pytrees of arrays."""

from __future__ import annotations

import chex
import jax.numpy as jnp
import numpy as np

from liftpath.crane.params import CraneParams
from liftpath.env.reward import RewardConfig
from liftpath.sweep import SweepTables


@chex.dataclass(frozen=True)
class TaskPool:
    """Tasks compiled with the scene: resets draw an index, never build or check a task."""

    start_q: chex.Array  # (p, n, 3) start configuration [rad, m, m]
    pick_hook: chex.Array  # (p, n, 3) hook point that attaches the module [m]
    place_hook: chex.Array  # (p, n, 3) hook point that sets it down [m]
    pick_q: chex.Array  # (p, n, 3) configuration with the hook at pick_hook
    place_q: chex.Array  # (p, n, 3) configuration with the hook at place_hook
    load_size: chex.Array  # (p, n, 3) module length, width, height [m]
    corridors: chex.Array  # (p, n, 2, 4) approach corridors: hook x, y, module bottom z, yaw
    module_at_pick: chex.Array  # (p, n, 7) the module waiting on its truck, as a box
    module_at_place: chex.Array  # (p, n, 7) the module set down, as a box
    active: chex.Array  # (p, n) bool: the crane moves and has a lift
    present: chex.Array  # (p, n) bool: the crane is on site (C1 has one crane only)
    start_obs: chex.Array | None = None  # (p, n, OBS_SIZE) first observation, set by make_env
    start_loaded: chex.Array | None = None  # (p, n) bool: starts carrying its module (or None)
    blocked: chex.Array | None = None  # (p, n, 2, 2) slew sector the parked cranes block
    # (centre, half-width [rad]; half-width < 0: none), empty (0) and loaded (1); see
    # env.core.parked_ways. None: none anywhere
    neighbours: chex.Array | None = None  # (p, n, NEIGHBOURS, 7) modules already set beside
    # each crane's set-down place, as boxes (FAR_BOX where none): obstacles for every crane.
    # None: none anywhere (no slots: the clearance query then costs what it did without them)

    def complete(self) -> TaskPool:
        """The pool with its optional fields that are None filled as ``pack_tasks`` fills them
        (no first observation, none loaded, nothing blocked, no module set beside a place): one
        pytree shape whatever made it."""
        p, n = self.start_q.shape[:2]
        fill = {"blocked": (NO_SECTOR, jnp.float32), "start_loaded": (False, bool)}
        filled = {
            name: jnp.full((p, *shape), *fill.get(name, (0.0, jnp.float32)))
            for name, shape in _row_layout(n, 0)
            if getattr(self, name) is None
        }
        return self.replace(**filled) if filled else self


@chex.dataclass(frozen=True)
class EnvParams:
    cranes: CraneParams
    sweep: SweepTables
    tasks: TaskPool
    task_table: chex.Array  # (p, F) the pool packed one task a row (see pack_tasks)
    rules: chex.Array  # (5,) min clearance, min separation, corridor radius, height, clearance
    reward: RewardConfig
    step_penalty: float  # the most any step can cost a crane (see env.reward)
    travel_z: chex.Array  # (n,) hook height [m] at which a module clears every obstacle
    dt: float = 0.5  # control step [s]
    max_steps: int = 500  # time limit [control steps]


@chex.dataclass(frozen=True)
class ShieldMemory:
    """What the anti-collision shield (``liftpath.shield``) carries from step to step; an
    environment without a shield keeps it as it starts."""

    held: chex.Array  # (n,) bool: the shield braked the crane instead of its command
    backing: chex.Array  # (n,) int32 control steps of backing off left
    retreat: chex.Array  # (n, 3) the command the crane backs off with
    # the clearances the environment found at its last step, for the slow-down zone and the
    # shield's quick test:
    seen_t: chex.Array  # () int32 the step they belong to (-1: none)
    seen_q: chex.Array  # (n, 3) the configuration they belong to
    seen_site: chex.Array  # (n,) least distance to the site [m], at most the cap; -inf: unusable
    seen_apart: chex.Array  # () least distance between the cranes [m], at most the internal cap

    @classmethod
    def fresh(cls, n: int) -> ShieldMemory:
        """At a start: every crane stands still, nothing held (the first step starts slowly)."""
        return cls(
            held=jnp.zeros((n,), bool),
            backing=jnp.zeros((n,), jnp.int32),
            retreat=jnp.zeros((n, 3)),
            seen_t=jnp.int32(-1),
            seen_q=jnp.zeros((n, 3)),
            seen_site=jnp.full((n,), -jnp.inf),
            seen_apart=jnp.float32(-jnp.inf),
        )

    def seeing(
        self,
        t: chex.Array,
        q: chex.Array,
        external: chex.Array,
        exempt: chex.Array,
        internal: chex.Array,
    ) -> ShieldMemory:
        """This memory keeping the clearances found at step ``t`` in configuration ``q``: the
        least distances to the site (n,) (unusable where the load is ``exempt``, inside its
        corridor) and between the cranes (n_pairs,)."""
        return self.replace(
            seen_t=t,
            seen_q=q,
            seen_site=jnp.where(exempt, -jnp.inf, external),
            seen_apart=jnp.min(internal, initial=jnp.inf),
        )


@chex.dataclass(frozen=True)
class EnvState:
    q: chex.Array  # (n, 3) slew [rad], trolley [m], hook depth [m]
    v: chex.Array  # (n, 3) axis velocities [rad/s, m/s, m/s]
    loaded: chex.Array  # (n,) bool: carrying its module
    done: chex.Array  # (n,) bool: its module is set down
    task: chex.Array  # () int32 index into the task pool
    task_row: chex.Array  # (F,) that task, packed: read by every step without a gather
    t: chex.Array  # () int32 control steps since reset
    episode_return: chex.Array  # (n,) reward summed since reset
    shield: ShieldMemory  # the shield's memory (unused without one)


def _row_layout(n: int, k: int) -> list[tuple[str, tuple[int, ...]]]:
    """The fields of a packed task of ``n`` cranes with ``k`` neighbour slots, and their shapes."""
    from liftpath.env.observe import OBS_SIZE

    return [
        ("start_q", (n, 3)),
        ("pick_hook", (n, 3)),
        ("place_hook", (n, 3)),
        ("pick_q", (n, 3)),
        ("place_q", (n, 3)),
        ("load_size", (n, 3)),
        ("corridors", (n, 2, 4)),
        ("module_at_pick", (n, 7)),
        ("module_at_place", (n, 7)),
        ("active", (n,)),
        ("present", (n,)),
        ("start_obs", (n, OBS_SIZE)),
        ("start_loaded", (n,)),
        ("blocked", (n, 2, 2)),
        ("neighbours", (n, k, 7)),
    ]


NO_SECTOR = -1.0
"""the half-width of ``TaskPool.blocked`` where nothing is blocked"""
NEIGHBOURS = 4
"""modules set beside a crane's set-down place that a task can hold (``TaskPool.neighbours``)"""
FAR_BOX = np.array([1.0e5, 1.0e5, 1.0e5, 0.1, 0.1, 0.1, 0.0], np.float32)
"""a box far from everything: a module slot that holds none"""


def pack_tasks(pool: TaskPool) -> chex.Array:
    """Every task of a pool as one row (p, F) of float32, so that a reset reads one slice."""
    pool = pool.complete()
    p, n, k = pool.neighbours.shape[:3]
    columns = [
        jnp.asarray(getattr(pool, name), jnp.float32).reshape(p, -1)
        for name, _ in _row_layout(n, k)
    ]
    return jnp.concatenate(columns, -1)


def unpack_task(row: chex.Array, n: int) -> TaskPool:
    """One packed row back to a task (a TaskPool without the leading axis)."""
    without = sum(int(np.prod(shape)) for _, shape in _row_layout(n, 0))
    fields, start = {}, 0
    for name, shape in _row_layout(n, (row.shape[-1] - without) // (7 * n)):
        size = int(np.prod(shape))
        fields[name] = row[start : start + size].reshape(shape)
        start += size
    fields["active"] = fields["active"] > 0.5
    fields["present"] = fields["present"] > 0.5
    fields["start_loaded"] = fields["start_loaded"] > 0.5
    return TaskPool(**fields)
