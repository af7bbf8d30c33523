"""Evaluation of crane policies on held-out lifts: success, collisions, clearances, lift time.

Every episode runs one task of a pool (task i for episode i) to its end without exploration
noise. Reported over all episodes:

- ``success_rate``: every moving crane set its module down and no clearance rule was breached;
- ``collision_rate``: an external (0.6 m) or internal (2 m) clearance rule was breached;
- ``min_external_clearance_m`` / ``min_internal_clearance_m``: the least clearance any crane on
  site had, over every step of every episode (exact up to the environment's cap, 5 m; the internal
  one only where both cranes are on site; inside the narrow approach corridors over the pick and
  set-down points the environment's exemption applies);
- ``mean_lift_time_s``: mean time from the start to set-down, over the lifts completed in
  successful episodes (one lift per moving crane);
- ``lift_time_ratio``: mean over those lifts of lift time / ``lower_bound_time`` (each axis at its
  limits, no obstacles; see ``liftpath.plan.timing``).
"""

from __future__ import annotations

from collections.abc import Callable

import chex
import jax
import jax.numpy as jnp
import numpy as np

from liftpath.env.core import DualCraneEnv, _initial_state
from liftpath.env.types import EnvParams, EnvState, unpack_task
from liftpath.plan.timing import move_time

Policy = Callable[[chex.Array, EnvState], chex.Array]
"""(obs (B, n, OBS_SIZE), state (B, ...)) -> actions (B, n, 3)"""


def run_episodes(
    env: DualCraneEnv, params: EnvParams, policy: Policy, n_episodes: int
) -> dict[str, np.ndarray]:
    """Run ``n_episodes`` (episode i on task i mod pool size); per-episode arrays."""
    n = env.n_cranes
    pool = params.task_table.shape[0]
    tasks = jnp.arange(n_episodes) % pool
    step = jax.vmap(env.step_no_reset, in_axes=(0, 0, None))

    def run(tasks: chex.Array) -> dict:
        state = jax.vmap(lambda i: _initial_state(params, i))(tasks)
        obs = params.tasks.start_obs[tasks]
        present = jax.vmap(lambda r: unpack_task(r, n).present)(state.task_row)
        b = tasks.shape[0]
        init = {
            "over": jnp.zeros((b,), bool),
            "success": jnp.zeros((b,), bool),
            "collision": jnp.zeros((b,), bool),
            "length": jnp.zeros((b,), jnp.int32),
            "released_at": jnp.full((b, n), -1, jnp.int32),
            "min_external": jnp.full((b,), jnp.inf),
            "min_internal": jnp.full((b,), jnp.inf),
        }

        def body(carry: tuple, _: None) -> tuple:
            state, obs, acc = carry
            action = policy(obs, state)
            obs2, state2, _, term, trunc, info = step(state, action, params)
            live = ~acc["over"]
            ext = jnp.min(jnp.where(present, info["external_clearance"], jnp.inf), -1)
            both = jnp.all(present, -1)
            internal = jnp.min(info["internal_clearance"].reshape(b, -1), -1)
            internal = jnp.where(both, internal, jnp.inf)
            ended = live & (term | trunc)
            acc = {
                "over": acc["over"] | term | trunc,
                "success": acc["success"] | (ended & info["success"]),
                "collision": acc["collision"] | (live & info["collision"]),
                "length": jnp.where(ended, state2.t, acc["length"]),
                "released_at": jnp.where(
                    live[:, None] & info["released"], state2.t[:, None], acc["released_at"]
                ),
                "min_external": jnp.where(
                    live, jnp.minimum(acc["min_external"], ext), acc["min_external"]
                ),
                "min_internal": jnp.where(
                    live, jnp.minimum(acc["min_internal"], internal), acc["min_internal"]
                ),
            }

            def keep(old: chex.Array, new: chex.Array) -> chex.Array:
                shape = (-1,) + (1,) * (old.ndim - 1)
                return jnp.where(live.reshape(shape), new, old)

            state = jax.tree_util.tree_map(keep, state, state2)
            obs = keep(obs, obs2)
            return (state, obs, acc), None

        (_, _, acc), _ = jax.lax.scan(body, (state, obs, init), None, length=params.max_steps)
        return acc

    out = jax.jit(run)(tasks)
    return {k: np.asarray(v) for k, v in out.items()} | {"task": np.asarray(tasks)}


def summarise(params: EnvParams, episodes: dict[str, np.ndarray]) -> dict[str, float]:
    """The metrics of a set of episodes (see the module docstring)."""
    t = params.tasks
    active = np.asarray(t.active)[episodes["task"]]  # (E, n)
    start, pick, place = (np.asarray(x)[episodes["task"]] for x in (t.start_q, t.pick_q, t.place_q))
    v_max, a_max = np.asarray(params.cranes.v_max), np.asarray(params.cranes.a_max)
    times, ratios = [], []
    for e in np.flatnonzero(episodes["success"]):
        for k in np.flatnonzero(active[e]):
            lift = float(episodes["released_at"][e, k]) * float(params.dt)
            bound = move_time(start[e, k], pick[e, k], v_max[k], a_max[k]) + move_time(
                pick[e, k], place[e, k], v_max[k], a_max[k]
            )
            times.append(lift)
            ratios.append(lift / bound if bound > 0 else float("nan"))
    n_ep = len(episodes["success"])

    def least(x: np.ndarray) -> float | None:
        m = float(np.min(x))
        return None if not np.isfinite(m) else m

    return {
        "episodes": n_ep,
        "success_rate": float(np.mean(episodes["success"])),
        "collision_rate": float(np.mean(episodes["collision"])),
        "min_external_clearance_m": least(episodes["min_external"]),
        "min_internal_clearance_m": least(episodes["min_internal"]),
        "mean_lift_time_s": float(np.mean(times)) if times else None,
        "lift_time_ratio": float(np.mean(ratios)) if ratios else None,
    }


def evaluate(
    env: DualCraneEnv, params: EnvParams, policy: Policy, n_episodes: int
) -> dict[str, float]:
    """Run and summarise ``n_episodes`` held-out episodes."""
    return summarise(params, run_episodes(env, params, policy, n_episodes))


def network_policy(nets: dict, stats: dict) -> Policy:
    """The deterministic policy of trained networks."""
    from liftpath.learn.networks import deterministic_action

    return lambda obs, state: deterministic_action(nets, stats, obs)


def scripted_policy(params: EnvParams) -> Policy:
    """The scripted three-phase operator (``liftpath.env.scripted``)."""
    from liftpath.env.scripted import scripted_action

    return lambda obs, state: jax.vmap(lambda s: scripted_action(params, s))(state)
