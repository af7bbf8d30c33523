"""Evaluation of crane policies on held-out lifts: success, collisions, clearances, lift time.

Every episode runs one task of a pool (task i for episode i) to its end without exploration
noise. Reported over all episodes:

- ``success_rate``: every moving crane set its module down and no clearance rule was breached;
- ``collision_rate``: an external (0.6 m) or internal (2 m) clearance rule was breached;
- ``min_external_clearance_m`` / ``min_internal_clearance_m``: the least clearance any crane on
  site had, over every step of every episode (exact up to the environment's cap, 5 m; the internal
  one only where both cranes are on site; inside the narrow approach corridors over the pick and
  set-down points the environment's exemption applies);
- ``min_external_clearance_outside_m``: the same, over the steps where the crane's load is outside
  both approach corridors, where the 0.6 m rule holds for every part (None if it never was);
- ``mean_lift_time_s``: mean time from the start to set-down, over the lifts completed in
  successful episodes (one lift per moving crane);
- ``lift_time_ratio``: mean over those lifts of lift time / ``lower_bound_time`` (each axis at its
  limits, no obstacles; see ``liftpath.crane.motion``);
- ``corridor_time_ratio``: the same against ``corridor_bound_time`` (the lift's three vertical
  approaches through the environment's corridors counted too);
- ``pick_leg_ratio`` / ``place_leg_ratio``: the same lifts' two legs apart, each against its
  own half of ``lower_bound_time`` (start to the pick-up, ``move_time(start, pick)``; the pick-up
  to the set-down, ``move_time(pick, place)``): where a policy's lift time goes;
- ``long_way_rate``: the fraction of those lifts whose loaded slew turned through more than half a
  turn, where the short way round is never longer: the module went the long way round (or
  swung to and fro as far). A parked crane (C2) can make it the only way; elsewhere it is time
  lost;
- ``success_by_crane``: per crane, the success rate of the episodes in which it has a lift (None
  for a crane that has none), so that a network that learned one crane's lifts and not the
  other's shows;
- ``shield_interventions``: steps in which the anti-collision shield (``liftpath.shield``)
  changed a command (0 without one), out of ``steps``, the steps of every episode.
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace

import chex
import jax
import jax.numpy as jnp
import numpy as np

from liftpath.crane.kinematics import wrap_angle
from liftpath.crane.motion import corridor_bound_time, move_time
from liftpath.env.core import DualCraneEnv, initial_state
from liftpath.env.types import EnvParams, EnvState, unpack_task

Policy = Callable[[object, chex.Array, EnvState], chex.Array]
"""(policy parameters, obs (B, n, OBS_SIZE), state (B, ...)) -> actions (B, n, 3)"""


def episode_runner(env: DualCraneEnv, policy: Policy, n_episodes: int) -> Callable:
    """A jitted ``run(policy_params, env_params) -> per-episode arrays`` (compiled once).

    Episode i runs task i mod pool size, without noise, until every episode has ended.
    """
    n = env.n_cranes
    step = jax.vmap(env.step_no_reset, in_axes=(0, 0, None))

    def run(theta: object, params: EnvParams) -> dict:
        tasks = jnp.arange(n_episodes) % params.task_table.shape[0]
        state = jax.vmap(lambda i: initial_state(params, i))(tasks)
        obs = params.tasks.start_obs[tasks]
        present = jax.vmap(lambda r: unpack_task(r, n).present)(state.task_row)
        b = n_episodes
        init = {
            "over": jnp.zeros((b,), bool),
            "success": jnp.zeros((b,), bool),
            "collision": jnp.zeros((b,), bool),
            "length": jnp.zeros((b,), jnp.int32),
            "attached_at": jnp.full((b, n), -1, jnp.int32),
            "released_at": jnp.full((b, n), -1, jnp.int32),
            "loaded_slew": jnp.zeros((b, n)),
            "min_external": jnp.full((b,), jnp.inf),
            "min_external_outside": jnp.full((b,), jnp.inf),
            "min_internal": jnp.full((b,), jnp.inf),
            "interventions": jnp.zeros((b,), jnp.int32),
        }

        def body(carry: tuple) -> tuple:
            state, obs, acc, i = carry
            action = policy(theta, obs, state)
            obs2, state2, _, term, trunc, info = step(state, action, params)
            live = ~acc["over"]
            ext = jnp.min(jnp.where(present, info["external_clearance"], jnp.inf), -1)
            outside = present & ~info["in_corridor"]
            ext_out = jnp.min(jnp.where(outside, info["external_clearance"], jnp.inf), -1)
            internal = jnp.min(info["internal_clearance"].reshape(b, -1), -1)
            internal = jnp.where(jnp.all(present, -1), internal, jnp.inf)
            ended = live & (term | trunc)
            acc = {
                "over": acc["over"] | term | trunc,
                "success": acc["success"] | (ended & info["success"]),
                "collision": acc["collision"] | (live & info["collision"]),
                "length": jnp.where(ended, state2.t, acc["length"]),
                "attached_at": jnp.where(
                    live[:, None] & info["attached"], state2.t[:, None], acc["attached_at"]
                ),
                "released_at": jnp.where(
                    live[:, None] & info["released"], state2.t[:, None], acc["released_at"]
                ),
                "loaded_slew": acc["loaded_slew"]
                + jnp.where(live[:, None] & state.loaded, _slewed(state, state2), 0.0),
                "min_external": jnp.where(
                    live, jnp.minimum(acc["min_external"], ext), acc["min_external"]
                ),
                "min_external_outside": jnp.where(
                    live,
                    jnp.minimum(acc["min_external_outside"], ext_out),
                    acc["min_external_outside"],
                ),
                "min_internal": jnp.where(
                    live, jnp.minimum(acc["min_internal"], internal), acc["min_internal"]
                ),
                "interventions": acc["interventions"] + (live & _intervened(info)),
            }

            def keep(old: chex.Array, new: chex.Array) -> chex.Array:
                shape = (-1,) + (1,) * (old.ndim - 1)
                return jnp.where(live.reshape(shape), new, old)

            return jax.tree_util.tree_map(keep, state, state2), keep(obs, obs2), acc, i + 1

        def going(carry: tuple) -> chex.Array:
            return ~jnp.all(carry[2]["over"]) & (carry[3] < params.max_steps)

        _, _, acc, _ = jax.lax.while_loop(going, body, (state, obs, init, jnp.int32(0)))
        return acc | {"task": tasks}

    return jax.jit(run)


def _slewed(before: EnvState, after: EnvState) -> chex.Array:
    """(B, n) how far [rad] each crane slewed in a step, whichever way (across ±π too)."""
    return jnp.abs(wrap_angle(after.q[..., 0] - before.q[..., 0]))


def _intervened(info: dict) -> chex.Array:
    """(B,) whether the shield changed any crane's command in this step (never without one)."""
    if "shield_intervened" not in info:
        return jnp.zeros(info["collision"].shape, bool)
    return jnp.any(info["shield_intervened"], -1)


def run_episodes(
    env: DualCraneEnv, params: EnvParams, policy: Policy, theta: object, n_episodes: int
) -> dict[str, np.ndarray]:
    """Run ``n_episodes`` of ``policy`` with parameters ``theta``; per-episode arrays."""
    out = episode_runner(env, policy, n_episodes)(theta, params)
    return {k: np.asarray(v) for k, v in out.items()}


def summarise(params: EnvParams, episodes: dict[str, np.ndarray]) -> dict[str, float]:
    """The metrics of a set of episodes (see the module docstring)."""
    t = params.tasks
    active = np.asarray(t.active)[episodes["task"]]  # (E, n)
    start, pick, place = (np.asarray(x)[episodes["task"]] for x in (t.start_q, t.pick_q, t.place_q))
    v_max, a_max = np.asarray(params.cranes.v_max), np.asarray(params.cranes.a_max)
    hook = np.stack(
        [np.asarray(params.cranes.q_min)[:, 2], np.asarray(params.cranes.q_max)[:, 2]], 1
    )
    radius, height = (float(x) for x in np.asarray(params.rules)[2:4])
    times, ratios, corridor_ratios, long_way, legs = [], [], [], [], []
    dt = float(params.dt)
    for e in np.flatnonzero(episodes["success"]):
        for k in np.flatnonzero(active[e]):
            lift = float(episodes["released_at"][e, k]) * dt
            ends = start[e, k], pick[e, k], place[e, k]
            limits = (v_max[k], a_max[k])
            halves = move_time(limits, ends[0], ends[1]), move_time(limits, ends[1], ends[2])
            bound = sum(halves)  # lower_bound_time
            picked = float(episodes["attached_at"][e, k]) * dt
            legs.append((picked / max(halves[0], dt), (lift - picked) / max(halves[1], dt)))
            crane = SimpleNamespace(max_speed=v_max[k], max_accel=a_max[k], hook_range=hook[k])
            corridor = corridor_bound_time(crane, *ends, height, radius)
            times.append(lift)
            ratios.append(lift / bound if bound > 0 else float("nan"))
            corridor_ratios.append(lift / corridor if corridor > 0 else float("nan"))
            long_way.append(episodes["loaded_slew"][e, k] > np.pi)
    n_ep = len(episodes["success"])

    def least(x: np.ndarray) -> float | None:
        m = float(np.min(x))
        return None if not np.isfinite(m) else m

    by_crane = [
        float(np.mean(episodes["success"][active[:, k]])) if active[:, k].any() else None
        for k in range(active.shape[1])
    ]
    return {
        "episodes": n_ep,
        "success_rate": float(np.mean(episodes["success"])),
        "collision_rate": float(np.mean(episodes["collision"])),
        "min_external_clearance_m": least(episodes["min_external"]),
        "min_external_clearance_outside_m": least(episodes["min_external_outside"]),
        "min_internal_clearance_m": least(episodes["min_internal"]),
        "mean_lift_time_s": float(np.mean(times)) if times else None,
        "lift_time_ratio": float(np.mean(ratios)) if ratios else None,
        "corridor_time_ratio": float(np.mean(corridor_ratios)) if corridor_ratios else None,
        "pick_leg_ratio": float(np.mean([x[0] for x in legs])) if legs else None,
        "place_leg_ratio": float(np.mean([x[1] for x in legs])) if legs else None,
        "long_way_rate": float(np.mean(long_way)) if long_way else None,
        "success_by_crane": by_crane,
        "shield_interventions": int(np.sum(episodes["interventions"])),
        "steps": int(np.sum(episodes["length"])),
    }


def evaluate(
    env: DualCraneEnv, params: EnvParams, policy: Policy, theta: object, n_episodes: int
) -> dict[str, float]:
    """Run and summarise ``n_episodes`` held-out episodes."""
    return summarise(params, run_episodes(env, params, policy, theta, n_episodes))


def network_policy(theta: tuple[dict, dict], obs: chex.Array, state: EnvState) -> chex.Array:
    """The deterministic policy of trained networks; ``theta`` = (nets, observation stats)."""
    from liftpath.policy.networks import deterministic_action

    return deterministic_action(theta[0], theta[1], obs)


def random_policy(theta: chex.PRNGKey, obs: chex.Array, state: EnvState) -> chex.Array:
    """Uniform random commands in [-1, 1], drawn afresh every step; ``theta`` = a PRNG key."""
    key = jax.random.fold_in(theta, jnp.max(state.t))
    return jax.random.uniform(key, (*obs.shape[:-1], 3), minval=-1.0, maxval=1.0)


def operator_policy(theta: dict, obs: chex.Array, state: EnvState) -> chex.Array:
    """The scripted operator with its rules for the other crane (``liftpath.operator.rules``:
    the residual network's prior, without a learned correction); ``theta`` = its crane limits
    (``prior_constants``)."""
    from liftpath.operator.rules import scripted_prior

    crane_obs = jnp.moveaxis(obs, -2, 0)
    return jnp.moveaxis(jax.vmap(scripted_prior)(theta, crane_obs), 0, -2)


BASELINES = ("scripted", "operator")
"""the scripted policies by name: baselines and demonstrators, never learned"""


def baseline(name: str, params: EnvParams) -> tuple[Policy, object, str]:
    """A scripted policy by name (``BASELINES``): the policy, its theta and where it lives."""
    from liftpath.operator.rules import prior_constants

    if name == "scripted":
        return scripted_policy, params, "liftpath.operator.scripted"
    return operator_policy, prior_constants(params.cranes), "liftpath.operator.rules"


def scripted_policy(theta: EnvParams, obs: chex.Array, state: EnvState) -> chex.Array:
    """The scripted three-phase operator (``liftpath.operator.scripted``); ``theta``: the env
    params."""
    from liftpath.operator.scripted import scripted_action

    return jax.vmap(lambda s: scripted_action(theta, s))(state)
