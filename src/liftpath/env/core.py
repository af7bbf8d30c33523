"""The dual-crane environment: a pure, jittable MDP over the sweep tables (gymnax style).

``env.reset(key, params) -> (obs, state)`` and
``env.step(key, state, action, params) -> (obs, state, reward, terminated, truncated, info)``.
Arrays carry the cranes as their leading axis: ``action`` is (n_cranes, 3) in [-1, 1] (slew,
trolley, hoist), ``obs`` (n_cranes, OBS_SIZE), ``reward`` (n_cranes,). ``terminated`` is set when
every moving crane has set its module down or a clearance rule is breached; ``truncated`` at the
time limit. A finished episode resets itself inside ``step`` (the observation returned is then the
new episode's; ``info`` keeps the finished one's figures).

The lift: a crane's hook attaches its module when it is within d_on of the pick point and not
below it (the slings taut), and releases it within d_off of the set-down point; the drives stop
for both, as an operator's do. The load then hangs along the jib, bottom horizontal; a released
module stands at its installed pose and becomes an obstacle for everyone.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import chex
import jax
import jax.numpy as jnp
import numpy as np

from liftpath.crane.kinematics import hook_position, step_motion, within, wrap_angle
from liftpath.crane.params import crane_params
from liftpath.env.observe import OBS_SIZE, nearest_direction, observe
from liftpath.env.reward import RewardConfig, max_step_penalty, reward_terms
from liftpath.env.types import (
    NO_SECTOR,
    EnvParams,
    EnvState,
    ShieldMemory,
    TaskPool,
    pack_tasks,
    unpack_task,
)
from liftpath.site.model import Site
from liftpath.sweep import (
    CappedClearance,
    SweepPlan,
    capped_clearance,
    internal_clearance,
    sweep_plan,
    sweep_tables,
)


@dataclass(frozen=True)
class DualCraneEnv:
    """The environment's static configuration; everything that varies lives in EnvParams.

    Build both with ``make`` (or ``make_env`` for a site and a task pool of your own).
    """

    plan: SweepPlan
    """checks proven unnecessary when the scene was compiled, and the clearance cap"""
    n_cranes: int = 2
    obs_size: int = OBS_SIZE

    def reset(self, key: chex.PRNGKey, params: EnvParams) -> tuple[chex.Array, EnvState]:
        """Draw a task from the pool; its first observation was computed with the pool."""
        task = jax.random.randint(key, (), 0, params.task_table.shape[0])
        state = initial_state(params, task)
        return task_fields(state).start_obs, state

    def step(
        self, key: chex.PRNGKey, state: EnvState, action: chex.Array, params: EnvParams
    ) -> tuple[chex.Array, EnvState, chex.Array, chex.Array, chex.Array, dict]:
        """One step; an episode that ends starts the next at once (the observation returned is
        then the next episode's first; ``info["final_obs"]`` is the one it ended on)."""
        obs, new_state, reward, terminated, truncated, info = _step(self, params, state, action)
        reset_obs, reset_state = self.reset(key, params)
        over = terminated | truncated
        new_state = jax.tree_util.tree_map(
            lambda a, b: jnp.where(over, a, b), reset_state, new_state
        )
        info = info | {"final_obs": obs}
        obs = jnp.where(over, reset_obs, obs)
        return obs, new_state, reward, terminated, truncated, info

    def step_no_reset(
        self, state: EnvState, action: chex.Array, params: EnvParams
    ) -> tuple[chex.Array, EnvState, chex.Array, chex.Array, chex.Array, dict]:
        """One step without the automatic reset (for evaluation and rollouts to a plan)."""
        return _step(self, params, state, action)

    def clearance(self, params: EnvParams, state: EnvState) -> CappedClearance:
        """The capped scene query for a state (modules resting on trucks or set down included)."""
        scene = _cranes_in(params, state)
        installed = task_fields(state).neighbours.reshape(-1, 7)
        return capped_clearance(params.sweep, self.plan, *scene, *_resting(state), installed)

    def internal_clearance(self, params: EnvParams, state: EnvState) -> tuple:
        """The cranes' clearance to each other alone: ``clearance``'s ``internal`` and
        ``internal_ok``, and (n,) whether each crane keeps its rule to the other cranes'
        resting modules, without querying the site's obstacles."""
        return internal_clearance(self.plan, *_cranes_in(params, state), *_resting(state))

    def observe(self, params: EnvParams, state: EnvState, clr: CappedClearance) -> tuple:
        """Observations (n, OBS_SIZE) and target errors (n, 3) of a state."""
        t = task_fields(state)
        internal, _ = _internal_per_crane(clr, state.q.shape[0])
        error = target_error(params, state)
        goal = _target_hook(state) - hook_position(params.cranes, state.q)
        time_left = 1.0 - state.t.astype(jnp.float32) / params.max_steps
        direction = nearest_direction(clr.nearest_part, clr.nearest_obstacle)
        obs = observe(
            params.cranes,
            state.q,
            state.v,
            error,
            state.loaded,
            state.done,
            t.present,
            clr.external,
            direction,
            internal,
            self.plan.cap,
            self.plan.internal_cap,
            goal,
            time_left,
        )
        return jnp.where(t.present[:, None], obs, 0.0), error  # absent cranes see nothing


def _cranes_in(params: EnvParams, state: EnvState) -> tuple:
    """What the clearance queries take of the cranes in a state, in their order: the cranes'
    parameters, the rules, q, loaded, present, load sizes and corridors."""
    t = task_fields(state)
    return (params.cranes, params.rules, state.q, state.loaded, t.present, t.load_size, t.corridors)


def _resting(state: EnvState) -> tuple[chex.Array, chex.Array]:
    """(n, 7) each crane's module where it rests, on its truck or set down, and (n,) whether it
    rests there (not on the hook)."""
    t = task_fields(state)
    resting = jnp.where(state.done[:, None], t.module_at_place, t.module_at_pick)
    return resting, t.present & ~state.loaded


def task_fields(state: EnvState) -> TaskPool:
    """The state's task, unpacked: each crane's pick, place, start and flags."""
    return unpack_task(state.task_row, state.q.shape[0])


def initial_state(params: EnvParams, task: chex.Array) -> EnvState:
    """The state at the start of task ``task`` of the pool: every crane at rest at its start."""
    row = params.task_table[task]
    n = params.cranes.base.shape[0]
    t = unpack_task(row, n)
    return EnvState(
        q=t.start_q,
        v=jnp.zeros((n, 3)),
        loaded=t.start_loaded,
        done=jnp.zeros((n,), bool),
        task=task,
        task_row=row,
        t=jnp.zeros((), jnp.int32),
        episode_return=jnp.zeros((n,)),
        shield=ShieldMemory.fresh(n),
    )


def _target_hook(state: EnvState) -> chex.Array:
    """(n, 3) the hook point each crane makes for: its pick-up point, then its set-down point."""
    t = task_fields(state)
    return jnp.where(state.loaded[:, None], t.place_hook, t.pick_hook)


TRAVEL_NEAR_M = 2.0
"""distance in plan from its target [m] within which a hook need not keep its travel height"""
TRAVEL_FADE_M = 3.0
"""distance in plan [m] over which the travel height is asked for in full beyond that"""
TRAVEL_MARGIN_M = 0.5
"""margin [m] above the clearance rule with which a module at travel height clears the site"""


def sector_on_short_way(sector: chex.Array, start: chex.Array, end: chex.Array) -> chex.Array:
    """Whether the short slew from ``start`` to ``end`` [rad] passes the ``sector`` (..., 2):
    centre and half-width [rad], a negative half-width for none (``TaskPool.blocked``)."""
    d = wrap_angle(end - start)
    turn = jnp.where(d >= 0, 1.0, -1.0)
    ahead = (turn * (sector[..., 0] - start)) % (2 * jnp.pi)  # the sector's centre, on the way
    apart = jnp.where(ahead <= jnp.abs(d), 0.0, jnp.minimum(ahead - jnp.abs(d), 2 * jnp.pi - ahead))
    return apart <= sector[..., 1]


def slew_to_go(sector: chex.Array, start: chex.Array, end: chex.Array) -> chex.Array:
    """The signed slew [rad] from ``start`` to ``end``: the short way, or the long way round
    where the short one passes the blocked ``sector``."""
    d = wrap_angle(end - start)
    return jnp.where(sector_on_short_way(sector, start, end), d - jnp.sign(d) * 2 * jnp.pi, d)


def _way_in(
    params: EnvParams,
    target: chex.Array,
    hook: chex.Array,
    q: chex.Array | None = None,
    leg: tuple[chex.Array, chex.Array] | None = None,
) -> chex.Array:
    """(n, 3) the hook's way to its target [m], its straight distance and how far it is under its
    travel height away from the target.

    The way goes in through the approach corridor (rules: its radius and height): outside the
    corridor's radius, the distance to the corridor's top over the target plus its height; inside
    it, the straight distance plus ``RewardConfig.plumb`` times the distance off its axis. The
    shaping reward measures progress along it, so that a hook lowered beside its target (where
    the waiting module or the storey below is in the way) has not come closer. Away from the
    target (``TRAVEL_NEAR_M`` and ``TRAVEL_FADE_M`` in plan) the hook should be at its travel
    height (``EnvParams.travel_z``): a straight way across the site runs into the core. Where a
    parked crane blocks the short slew to the target (``leg``: the task's target configuration
    and blocked sector, ``_leg``; ``q`` the cranes' configurations), the way to the corridor's
    top goes the long way round, an arc at the mean of the hook's and the target's radius.
    """
    radius, height = params.rules[2], params.rules[3]
    straight = jnp.linalg.norm(target - hook, axis=-1)
    plan = jnp.linalg.norm(target[:, :2] - hook[:, :2], axis=-1)
    top = target.at[:, 2].add(height)
    around = jnp.linalg.norm(top - hook, axis=-1) + height
    way = jnp.where(plan > radius, around, straight + params.reward.plumb * plan)
    if leg is not None:
        goal_q, sector = leg
        blocked = sector_on_short_way(sector, q[:, 0], goal_q[:, 0])
        arc = 0.5 * (q[:, 1] + goal_q[:, 1]) * jnp.abs(slew_to_go(sector, q[:, 0], goal_q[:, 0]))
        round_ = jnp.sqrt(arc**2 + (goal_q[:, 1] - q[:, 1]) ** 2 + (top[:, 2] - hook[:, 2]) ** 2)
        way = jnp.where(blocked, round_ + height, way)
    away = jnp.clip((plan - TRAVEL_NEAR_M) / TRAVEL_FADE_M, 0.0, 1.0)
    under = jnp.maximum(params.travel_z - hook[:, 2], 0.0) * away
    return jnp.stack([way, straight, under], -1)


def _leg(state: EnvState) -> tuple[chex.Array, chex.Array]:
    """(n, 3) each crane's target configuration and (n, 2) the sector blocked on its way there."""
    t = task_fields(state)
    loaded = state.loaded[:, None]
    sector = jnp.where(loaded, t.blocked[:, 1], t.blocked[:, 0])
    return jnp.where(loaded, t.place_q, t.pick_q), sector


def target_error(params: EnvParams, state: EnvState) -> chex.Array:
    """Each crane's configuration error to its target (n, 3), the slew wrapped."""
    t = task_fields(state)
    target = jnp.where(state.loaded[:, None], t.place_q, t.pick_q)
    error = target - state.q
    return error.at[:, 0].set(wrap_angle(error[:, 0]))


def _internal_per_crane(clr: object, n: int) -> tuple[chex.Array, chex.Array]:
    if n == 1:
        return jnp.full((1,), 1.0e6), jnp.zeros((1,), bool)
    return jnp.repeat(clr.internal, 2), jnp.repeat(~clr.internal_ok, 2)


def commanded(state: EnvState, action: chex.Array) -> chex.Array:
    """The command the drives obey: clipped to [-1, 1], zero for cranes without a lift."""
    return jnp.where(task_fields(state).active[:, None], jnp.clip(action, -1.0, 1.0), 0.0)


def transition(params: EnvParams, state: EnvState, action: chex.Array) -> tuple:
    """The physics of one step: the drives, then the hook attaching or releasing its module.

    Returns (the moved state, attached (n,), released (n,)); ``action`` as ``commanded`` gives.
    """
    t = task_fields(state)
    q, v = step_motion(params.cranes, state.q, state.v, action, params.dt)
    hook = hook_position(params.cranes, q)
    working = t.active & ~state.done
    # The slings must be taut to lift: the hook attaches at or above the pick point, never below.
    taut = hook[:, 2] >= t.pick_hook[:, 2] - 1e-3
    near_pick = within(hook, t.pick_hook, params.cranes.attach_distance) & taut
    attached = working & ~state.loaded & near_pick
    released = working & state.loaded & within(hook, t.place_hook, params.cranes.release_distance)
    loaded = (state.loaded | attached) & ~released
    done = state.done | released
    v = jnp.where((attached | released)[:, None], 0.0, v)  # hooking on and off happen at rest
    moved = state.replace(q=q, v=v, loaded=loaded, done=done, t=state.t + 1)
    return moved, attached, released


def _step(env: DualCraneEnv, params: EnvParams, state: EnvState, action: chex.Array) -> tuple:
    t = task_fields(state)
    n = state.q.shape[0]
    action = commanded(state, action)
    moved, attached, released = transition(params, state, action)
    target, leg = _target_hook(state), _leg(state)
    way = _way_in(params, target, hook_position(params.cranes, state.q), state.q, leg)
    next_way = _way_in(params, target, hook_position(params.cranes, moved.q), moved.q, leg)

    clr = env.clearance(params, moved)
    obs, error = env.observe(params, moved, clr)
    internal, internal_hit = _internal_per_crane(clr, n)
    external_hit = t.present & ~clr.external_ok
    internal_hit = internal_hit & t.present
    collided = jnp.any(external_hit | internal_hit)
    finished = jnp.all(moved.done | ~t.active)
    steps_left = (params.max_steps - moved.t).astype(jnp.float32)
    terms = reward_terms(
        params.reward,
        error,
        action,
        t.active & ~moved.done,
        attached,
        released,
        clr.external,
        external_hit,
        internal,
        internal_hit,
        t.active,
        params.step_penalty * steps_left,
        way,
        next_way,
    )
    reward = jnp.sum(terms, -1)
    terminated = collided | finished
    truncated = (moved.t >= params.max_steps) & ~terminated
    moved = moved.replace(episode_return=state.episode_return + reward)
    info = {
        "reward_terms": terms,
        "external_clearance": clr.external,
        "in_corridor": clr.exempt,
        "internal_clearance": clr.internal,
        "nearest_obstacle": clr.external_id,
        "collision": collided,
        "success": finished & ~collided,
        "attached": attached,
        "released": released,
        "episode_return": moved.episode_return,
        "episode_length": moved.t,
        "q": moved.q,
        "loaded": moved.loaded,
        "action": action,
    }
    return obs, moved, reward, terminated, truncated, info


def make_env(
    site: Site,
    tasks: TaskPool,
    reward: RewardConfig | None = None,
    dt: float = 0.5,
    max_steps: int = 500,
    clearance_cap: float = 5.0,
    first_observations: bool = True,
) -> tuple[DualCraneEnv, EnvParams]:
    """Compile a site and a task pool: sweep tables, the proofs of what to skip, parameters,
    and (unless ``first_observations`` is false, for checks that only query clearances) every
    task's first observation."""
    reward = reward or RewardConfig()
    largest = tuple(float(x) for x in np.max(np.asarray(tasks.load_size).reshape(-1, 3), 0))
    modules = np.concatenate(
        [np.asarray(x).reshape(-1, 7) for x in (tasks.module_at_pick, tasks.module_at_place)]
        + ([] if tasks.neighbours is None else [np.asarray(tasks.neighbours).reshape(-1, 7)])
    )
    env = DualCraneEnv(
        plan=sweep_plan(site.cranes, largest, modules, clearance_cap),
        n_cranes=len(site.cranes),
    )
    r_err = max(c.trolley_range[1] - c.trolley_range[0] for c in site.cranes)
    h_err = max(c.hook_range[1] - c.hook_range[0] for c in site.cranes)
    r = site.rules
    top = max(o.center[2] + o.size[2] / 2 for o in site.obstacles)
    params = EnvParams(
        cranes=crane_params(site.cranes),
        sweep=sweep_tables(site.cranes, site.obstacles, largest, cap=clearance_cap),
        tasks=tasks,
        task_table=pack_tasks(tasks),
        rules=jnp.array(
            [
                r.min_clearance_m,
                r.min_crane_separation_m,
                r.corridor_radius_m,
                r.corridor_height_m,
                r.corridor_clearance_m,
            ],
            jnp.float32,
        ),
        reward=reward,
        step_penalty=float(max_step_penalty(reward, r_err, h_err)),
        travel_z=_travel_heights(site, top + r.min_clearance_m + TRAVEL_MARGIN_M, largest[2]),
        dt=dt,
        max_steps=max_steps,
    )
    if first_observations:
        params = with_first_observations(env, params)
    return env, params


def with_first_observations(env: DualCraneEnv, params: EnvParams) -> EnvParams:
    """``params`` with every task's first observation (after its start changed)."""
    tasks = params.tasks.complete()  # one tree whatever made the pool: one compilation
    params = params.replace(tasks=tasks)
    tasks = tasks.replace(start_obs=_first_observations(env, params))
    return params.replace(tasks=tasks, task_table=pack_tasks(tasks))


def _travel_heights(site: Site, clear_z: float, load_height: float) -> chex.Array:
    """(n,) the hook height at which a crane's largest module hangs clear of ``clear_z``, or the
    crane's highest hook if it cannot lift that high."""
    return jnp.array(
        [
            min(c.jib_height - c.hook_range[0], clear_z + c.geometry.rigging_height + load_height)
            for c in site.cranes
        ],
        jnp.float32,
    )


# The jitted functions below take the parameters as arguments, not as constants, so that pools
# of the same shapes (a stage's training and held-out lifts, the lanes, later runs through the
# persistent compilation cache) share one compilation.


@functools.partial(jax.jit, static_argnums=0)
def _first_observations(env: DualCraneEnv, params: EnvParams) -> chex.Array:
    def first(task: chex.Array) -> chex.Array:
        state = initial_state(params, task)
        return env.observe(params, state, env.clearance(params, state))[0]

    return jax.vmap(first)(jnp.arange(params.task_table.shape[0]))


def safe_tasks(site: Site, tasks: TaskPool, margin: float = 1.0) -> np.ndarray:
    """(p,) true for the tasks whose start breaks no rule and whose lifts leave the others room.

    Each start is checked unloaded; then each moving crane at its pick and place configurations,
    loaded, against the others at their starts, with ``margin`` metres to spare between cranes.
    """
    env, params = make_env(site, tasks, first_observations=False)
    separation = jnp.float32(site.rules.min_crane_separation_m + margin)
    return np.asarray(_safe(env, params, separation))


@functools.partial(jax.jit, static_argnums=0)
def _safe(env: DualCraneEnv, params: EnvParams, separation: chex.Array) -> chex.Array:
    def safe(task: chex.Array) -> chex.Array:
        state = initial_state(params, task)
        t = task_fields(state)
        cranes = jnp.tile(jnp.arange(state.q.shape[0]), 2)  # each crane at its pick, then place
        goals = jnp.concatenate([t.pick_q, t.place_q])
        # the start, then each goal: one clearance query (each copy compiles for seconds)
        at_goal = jnp.arange(len(cranes)), cranes
        q = jnp.tile(state.q, (len(cranes), 1, 1)).at[at_goal].set(goals)
        q = jnp.concatenate([state.q[None], q])
        loaded = jnp.tile(state.loaded, (len(cranes), 1)).at[at_goal].set(True)
        loaded = jnp.concatenate([state.loaded[None], loaded])
        clr = jax.vmap(lambda q, hooked: env.clearance(params, state.replace(q=q, loaded=hooked)))(
            q, loaded
        )
        ok = jnp.all(clr.external_ok[0] | ~t.present) & jnp.all(clr.internal_ok[0])
        room = clr.internal[1:] >= separation
        room = jnp.all(room, tuple(range(1, room.ndim)))
        return ok & jnp.all(room | ~t.active[cranes])

    return jax.vmap(safe)(jnp.arange(params.task_table.shape[0]))


BEARINGS = 180
"""slew bearings (every 2 degrees) at which ``slew_reachable`` tests the moving crane"""
RADII = 12
"""trolley radii (across its range) at which ``slew_reachable`` tests each bearing"""


def slew_reachable(site: Site, tasks: TaskPool) -> np.ndarray:
    """(p,) false for the tasks that no motion can complete while the other cranes stay parked.

    A moving crane can slew past a bearing only if some trolley radius there, hook at its
    highest, keeps the rules against the cranes that stay where they are (its jib and
    counter-jib cannot be retracted). A lift is possible only if, for the way to the pick-up
    (empty) and the way to the set-down (loaded), one direction of slew passes only such bearings.
    This is a necessary condition, not a plan: a task that passes may still need a detour.
    """
    return parked_ways(site, tasks)[0]


def parked_ways(site: Site, tasks: TaskPool) -> tuple[np.ndarray, np.ndarray]:
    """(p,) ``slew_reachable``, and (p, n, 2, 2) ``TaskPool.blocked``: for each moving crane
    beside a parked one, the smallest sector of slew that holds every bearing it cannot pass,
    empty and loaded (the shaped reward's way goes round it)."""
    env, params = make_env(site, tasks, first_observations=False)
    free = free_bearings(env, params)
    reachable = np.asarray(_reachable(params, free))
    free, t = np.asarray(free), params.tasks
    active, present = np.asarray(t.active), np.asarray(t.present)
    beside_parked = active & np.any(present & ~active, -1, keepdims=True)
    sectors = np.full((*free.shape[:3], 2), NO_SECTOR, np.float32)
    for i, k in zip(*np.nonzero(beside_parked), strict=True):
        sectors[i, k] = [_blocked_sector(f) for f in free[i, k]]
    return reachable, sectors


def _blocked_sector(free: np.ndarray) -> tuple[float, float]:
    """Centre and half-width [rad] of the smallest sector holding the bearings not ``free``."""
    blocked = np.flatnonzero(~free)
    if blocked.size == 0:
        return 0.0, NO_SECTOR
    step = 2 * np.pi / free.size
    gaps = np.diff(np.append(blocked, blocked[0] + free.size))  # to the next blocked bearing
    j = int(np.argmax(gaps))  # the sector is all but the widest free gap, after blocked[j]
    first = blocked[(j + 1) % blocked.size]
    width = (blocked[j] - first) % free.size + 1
    centre = -np.pi + step * (first + (width - 1) / 2)
    return float(np.angle(np.exp(1j * centre))), float(width * step / 2)


@functools.partial(jax.jit, static_argnums=0)
def free_bearings(env: DualCraneEnv, params: EnvParams) -> chex.Array:
    """(p, n, 2, BEARINGS) whether crane k of each task, alone moving, empty (0) or loaded (1),
    fits at each bearing at some trolley radius, hook at its highest, beside the other cranes at
    their starts (where they stay parked in C2)."""
    bearings = jnp.linspace(-jnp.pi, jnp.pi, BEARINGS, endpoint=False)

    def passable(state: EnvState, k: int, loaded: bool) -> chex.Array:
        lo, hi = params.cranes.q_min[k, 1], params.cranes.q_max[k, 1]
        radii = jnp.linspace(lo, hi, RADII)

        def fits(bearing: chex.Array, radius: chex.Array) -> chex.Array:
            q = state.q.at[k].set(jnp.stack([bearing, radius, params.cranes.q_min[k, 2]]))
            at = state.replace(q=q, loaded=state.loaded.at[k].set(loaded))
            return jnp.all(env.clearance(params, at).internal_ok)

        grid = jax.vmap(lambda b: jax.vmap(lambda r: fits(b, r))(radii))(bearings)
        return jnp.any(grid, -1)

    def table(task: chex.Array) -> chex.Array:
        state = initial_state(params, task)
        n = state.q.shape[0]
        return jnp.stack(
            [jnp.stack([passable(state, k, False), passable(state, k, True)]) for k in range(n)]
        )

    # in batches of tasks: all at once, a pool of 4,096 tasks would take 64 GB
    return jax.lax.map(table, jnp.arange(params.task_table.shape[0]), batch_size=FREE_BATCH)


FREE_BATCH = 32
"""tasks whose bearing tables ``free_bearings`` computes at once"""


def slew_is_free(free: chex.Array, start: chex.Array, end: chex.Array) -> chex.Array:
    """(..., 2) whether slewing from ``start`` to ``end`` [rad] passes only free bearings
    (``free`` (..., BEARINGS) as ``free_bearings`` gives), turning positive (0) or negative (1)."""
    bearings = jnp.linspace(-jnp.pi, jnp.pi, BEARINGS, endpoint=False)
    ways = []
    for sign in (1.0, -1.0):
        ahead = (sign * (bearings - start[..., None])) % (2 * jnp.pi)
        span = (sign * (end - start)[..., None]) % (2 * jnp.pi)
        ways.append(jnp.all(free | (ahead >= span), -1))
    return jnp.stack(ways, -1)


@jax.jit
def _reachable(params: EnvParams, free: chex.Array) -> chex.Array:
    t = params.tasks
    to_pick = jnp.any(slew_is_free(free[:, :, 0], t.start_q[..., 0], t.pick_q[..., 0]), -1)
    to_place = jnp.any(slew_is_free(free[:, :, 1], t.pick_q[..., 0], t.place_q[..., 0]), -1)
    return jnp.all(~t.active | (to_pick & to_place), -1)
