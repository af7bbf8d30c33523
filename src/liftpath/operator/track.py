"""The tracking controller: drives a lift plan's q(t) through the environment.

Every step it commands the plan's velocity one step on plus a correction of part of the position
error (``track_action``); the plan's clock waits while the crane lags and follows the
environment's pick and release events. ``liftpath plan --shield`` tracks the classical plans
through the shield with it (``liftpath.plan.guard``), and ``liftpath demos record --source
planner`` records what it executes (``liftpath.learn.record``), so that every recorded observation
is the environment's and every action is what the crane did.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from liftpath.env.core import DualCraneEnv, initial_state
from liftpath.env.types import EnvParams, unpack_task

TRACK_GAIN = 0.5
"""fraction of the position error to the plan that the tracking controller removes per step"""


HOLD_S = 30.0
"""[s] how far past its pick (release) time the plan's clock looks for the crane after an event"""


MAX_LAG_S = 0.3
"""[s] the plan's clock stops while any axis is further than this (at its top speed) from the
plan: the crane then catches up on the plan's path instead of cutting a corner off it"""


@dataclasses.dataclass
class _PlanClock:
    """One crane's plan as arrays on its own clock, and where the crane is on it."""

    t: np.ndarray  # (T,) time stamps [s]
    q: np.ndarray  # (T, 3) slew unwrapped [rad], trolley [m], hook depth [m]
    v: np.ndarray  # (T, 3) velocities [rad/s, m/s, m/s]
    t_pick: float
    t_release: float
    now: float = 0.0
    picked: bool = False

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        q = np.array([np.interp(t, self.t, self.q[:, a]) for a in range(3)])
        v = np.array([np.interp(t, self.t, self.v[:, a]) for a in range(3)])
        return q, v

    def nearest_after(self, t0: float, q: np.ndarray, scale: np.ndarray) -> float:
        """The time at or after t0 (within HOLD_S) where the plan passes closest to q."""
        window = (self.t >= t0) & (self.t <= t0 + HOLD_S)
        if not window.any():
            return t0
        d = self.q[window] - q
        d[:, 0] = (d[:, 0] + np.pi) % (2 * np.pi) - np.pi
        return float(self.t[window][np.argmin(np.sum((d / scale) ** 2, -1))])


def _clock(track: object, v_max: np.ndarray) -> _PlanClock:
    q = np.asarray(track.q, float).copy()
    q[:, 0] = np.unwrap(q[:, 0])
    events = {e.kind: e.t for e in track.events}
    return _PlanClock(
        t=np.asarray(track.t, float),
        q=q,
        v=np.asarray(track.action, float) * v_max,
        t_pick=float(events["pick"]),
        t_release=float(events["release"]),
    )


def track_action(
    clock: _PlanClock, q: np.ndarray, v: np.ndarray, v_max: np.ndarray, dt: float
) -> np.ndarray:
    """The command that follows the plan: its velocity at the end of the step (divided by the
    crane's top speeds) plus a correction of ``TRACK_GAIN`` of the position error expected then."""
    q_want, v_want = clock.at(clock.now + dt)
    q_next = q + 0.5 * (v + v_want) * dt  # where the drives would be at the plan's velocity
    error = q_want - q_next
    error[0] = (error[0] + np.pi) % (2 * np.pi) - np.pi
    command = v_want + 2.0 * TRACK_GAIN * error / dt
    return np.clip(command / v_max, -1.0, 1.0)


def _lag(clock: _PlanClock, q: np.ndarray, v_max: np.ndarray, dt: float) -> float:
    """[s] how far the crane is from where the last command aimed (the plan one step on), at
    top speed."""
    q_plan, _ = clock.at(clock.now + dt)
    error = q_plan - q
    error[0] = (error[0] + np.pi) % (2 * np.pi) - np.pi
    return float(np.max(np.abs(error) / v_max))


def _advance(
    clock: _PlanClock,
    dt: float,
    events: tuple[bool, bool, bool],
    q: np.ndarray,
    v_max: np.ndarray,
    scale: np.ndarray,
) -> None:
    """Move the plan's clock by one step unless the crane lags (``MAX_LAG_S``), synchronised with
    the environment's events (loaded, attached, released): a pick (release) that comes early jumps
    the clock to where the plan leaves the pick (release) point closest to the crane; one that is
    late holds the clock at the plan's pick (release) time."""
    loaded, attached, released = events
    if _lag(clock, q, v_max, dt) <= MAX_LAG_S:
        clock.now += dt
    clock.picked |= attached
    if attached and clock.now < clock.t_pick:
        clock.now = clock.nearest_after(clock.t_pick, q, scale)
    elif released and clock.now < clock.t_release:
        clock.now = clock.nearest_after(clock.t_release, q, scale)
    if not clock.picked and clock.now >= clock.t_pick:
        clock.now = clock.t_pick  # waiting for the hook to attach
    elif loaded and not released and clock.now >= clock.t_release:
        clock.now = clock.t_release  # waiting for the release


def track_plan(
    env: DualCraneEnv, params: EnvParams, task: int, plan: object, site: object
) -> tuple[dict, bool]:
    """Drive task ``task`` of the environment along a plan; (rows per step, success). Rows:
    ``obs``, ``action`` (the tracker's), ``working``, ``reward`` and ``shielded`` (the shield,
    where the environment has one, changed that crane's command)."""
    step = _jitted_step(env)
    state = initial_state(params, jnp.int32(task))
    obs = params.tasks.start_obs[task]
    t = unpack_task(state.task_row, env.n_cranes)
    v_max = np.asarray(params.cranes.v_max, float)
    scale = np.asarray(params.cranes.q_max, float) - np.asarray(params.cranes.q_min, float)
    scale[:, 0] = np.pi
    active = np.asarray(t.active)
    ids = [c.id for c in site.cranes]
    clocks = {k: _clock(plan.track(ids[k]), v_max[k]) for k in np.flatnonzero(active)}
    dt = float(params.dt)
    rows = []
    success = False
    for _ in range(int(params.max_steps)):
        q, v = np.asarray(state.q, float), np.asarray(state.v, float)
        done = np.asarray(state.done)
        action = np.zeros((env.n_cranes, 3))
        for k, clock in clocks.items():
            if not done[k]:
                action[k] = track_action(clock, q[k], v[k], v_max[k], dt)
        working = active & ~done
        obs2, state, reward, term, trunc, info = step(state, jnp.asarray(action), params)
        held = info.get("shield_intervened", np.zeros(env.n_cranes, bool))
        rows.append({"obs": np.asarray(obs), "action": action, "working": working,
                     "reward": np.asarray(reward), "shielded": np.asarray(held)})  # fmt: skip
        loaded = np.asarray(state.loaded)
        for k, clock in clocks.items():
            events = (bool(loaded[k]), bool(info["attached"][k]), bool(info["released"][k]))
            _advance(clock, dt, events, np.asarray(state.q[k], float), v_max[k], scale[k])
        obs = obs2
        if bool(term) or bool(trunc):
            success = bool(info["success"])
            break
    stacked = {k: np.stack([r[k] for r in rows])[:, None] for k in rows[0]}  # (T, 1, n, ...)
    return stacked, success


@functools.lru_cache(maxsize=4)
def _jitted_step(env: DualCraneEnv) -> Callable:
    return jax.jit(env.step_no_reset)
