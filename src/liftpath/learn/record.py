"""Recording demonstrations (``liftpath-demos/1``) from three sources.

- ``scripted``: the scripted operator (``liftpath.operator.scripted``);
- ``operator``: the scripted operator with its rules for the other crane
  (``liftpath.operator.rules``, the residual network's prior);
- ``policy``: a trained policy's deterministic action (a policy folder, or ``bundled``);
- ``planner``: a classical planner (``astar`` by default) plans each random lift; the plan's
  q(t) is then driven through the environment by a tracking controller, so that every recorded
  observation is the environment's and every action is what was executed (see ``track_plan``).

Scripted and policy episodes run in one jitted, vmapped rollout. With ``noise`` > 0 the executed
action is the demonstrator's plus Gaussian noise of that standard deviation (clipped to [-1, 1];
fading out within ``liftpath.operator.rules.GATE_M`` of the target, as the policies' exploration
does, so that the docking stays exact) while the recorded label stays the demonstrator's action
(noise injection, Laskey et al. 2017, "DART"): the dataset then also shows how to recover from
small mistakes, which is what a cloned policy needs. Only successful episodes are kept unless
``keep_failed``.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import chex
import jax
import jax.numpy as jnp
import numpy as np

from liftpath.env.core import DualCraneEnv, initial_state
from liftpath.env.factory import make, resolve_site
from liftpath.env.types import EnvParams, unpack_task
from liftpath.errors import LiftpathError
from liftpath.learn.demos import ARRAYS, SOURCES, Demos, make_demos
from liftpath.learn.evaluate import BASELINES, Policy, baseline, network_policy
from liftpath.liftplan import LiftPlan
from liftpath.operator.rules import gate, prior_constants
from liftpath.operator.track import TRACK_GAIN, track_plan
from liftpath.site.model import Site

__all__ = ["SOURCES", "record", "record_planner", "record_rollouts", "rollout_demos"]
Progress = Callable[[int], None]
"""called with the number of episodes just finished"""
Planner = Callable[[Site, tuple[str, ...], str, float, int], LiftPlan | None]
"""plans the lifts of modules on a site with a method, a budget [s] and a seed (None: it failed)"""
BATCH = 128
"""episodes per jitted rollout"""


# ROLLOUTS OF A POLICY OR THE SCRIPTED OPERATOR


@functools.lru_cache(maxsize=8)
def _recorder(env: DualCraneEnv, policy: Policy, n_episodes: int, length: int) -> Callable:
    """A jitted ``run(theta, params, first_task, noise, key)`` -> per-step arrays (T, E, ...)."""
    n = env.n_cranes
    step = jax.vmap(env.step_no_reset, in_axes=(0, 0, None))

    def run(
        theta: object, params: EnvParams, first: chex.Array, noise: chex.Array, key: chex.PRNGKey
    ) -> dict:
        tasks = (first + jnp.arange(n_episodes)) % params.task_table.shape[0]
        state = jax.vmap(lambda i: initial_state(params, i))(tasks)
        obs = params.tasks.start_obs[tasks]
        active = jax.vmap(lambda r: unpack_task(r, n).active)(state.task_row)

        limits = prior_constants(params.cranes)

        def body(carry: tuple, k: chex.PRNGKey) -> tuple:
            state, obs, over, success = carry
            label = policy(theta, obs, state)
            fade = jax.vmap(gate, in_axes=(0, 1), out_axes=1)(limits, obs)[..., None]
            shake = noise * fade * jax.random.normal(k, label.shape)
            executed = jnp.clip(label + shake, -1.0, 1.0)
            obs2, state2, reward, term, trunc, info = step(state, executed, params)
            working = active & ~state.done & ~over[:, None]
            row = {"obs": obs, "action": label, "working": working, "reward": reward}
            success = success | (~over & info["success"])
            keep = ~over
            state = jax.tree_util.tree_map(
                lambda a, b: jnp.where(keep.reshape((-1,) + (1,) * (a.ndim - 1)), b, a),
                state,
                state2,
            )
            obs = jnp.where(keep[:, None, None], obs2, obs)
            return (state, obs, over | term | trunc, success), row

        zeros = jnp.zeros((n_episodes,), bool)
        (_, _, _, success), rows = jax.lax.scan(
            body, (state, obs, zeros, zeros), jax.random.split(key, length)
        )
        return rows | {"success": success}

    return jax.jit(run)


def _rows_of(rows: dict, keep: np.ndarray, first_episode: int) -> dict[str, np.ndarray]:
    """Rows of the kept episodes from per-step arrays (T, E, n, ...): by episode, crane, time."""
    out = {k: [] for k in ARRAYS}
    working = np.asarray(rows["working"])
    episode = first_episode
    for e in np.flatnonzero(keep):
        for k in range(working.shape[2]):
            t = np.flatnonzero(working[:, e, k])
            if not t.size:
                continue
            out["obs"].append(np.asarray(rows["obs"])[t, e, k])
            out["action"].append(np.asarray(rows["action"])[t, e, k])
            out["reward"].append(np.asarray(rows["reward"])[t, e, k])
            out["crane"].append(np.full(t.size, k, np.int8))
            out["episode"].append(np.full(t.size, episode, np.int32))
            out["done"].append(np.arange(t.size) == t.size - 1)
        episode += 1
    return out


def _concat(parts: list[dict]) -> dict[str, np.ndarray]:
    """The parts' rows in one array each; empty arrays of the demos' shapes if none was kept."""
    return {
        k: np.concatenate([a for p in parts for a in p[k]])
        if any(p[k] for p in parts)
        else np.zeros((0, *shape), dtype)
        for k, (shape, dtype) in ARRAYS.items()
    }


def record_rollouts(
    env: DualCraneEnv,
    params: EnvParams,
    policy: Policy,
    theta: object,
    episodes: int,
    noise: float = 0.0,
    seed: int = 0,
    keep_failed: bool = False,
    progress: Progress | None = None,
) -> tuple[dict[str, np.ndarray], dict]:
    """Run ``episodes`` episodes (task i for episode i); the rows and what the run did."""
    length = int(params.max_steps)
    key = jax.random.PRNGKey(seed)
    parts, kept, successes = [], 0, 0
    for first in range(0, episodes, BATCH):
        size = min(BATCH, episodes - first)
        run = _recorder(env, policy, size, length)
        key, k = jax.random.split(key)
        rows = jax.device_get(run(theta, params, jnp.int32(first), jnp.float32(noise), k))
        success = np.asarray(rows["success"])
        keep = np.ones_like(success) if keep_failed else success
        parts.append(_rows_of(rows, keep, kept))
        kept += int(keep.sum())
        successes += int(success.sum())
        if progress is not None:
            progress(size)
    return _concat(parts), {"attempted": episodes, "success_rate": successes / max(episodes, 1)}


def rollout_demos(
    env: DualCraneEnv,
    params: EnvParams,
    policy: Policy,
    theta: object,
    episodes: int,
    meta: dict,
    noise: float = 0.0,
    seed: int = 0,
    progress: Progress | None = None,
) -> Demos:
    """A dataset of the successful ones of ``episodes`` episodes of a policy; ``meta`` names the
    site, stage, source and its detail."""
    rows, info = record_rollouts(env, params, policy, theta, episodes, noise, seed, False, progress)
    meta = meta | {"noise": float(noise), "seed": seed, "max_steps": int(params.max_steps)}
    return make_demos(rows, meta | info)


def record(
    source: str,
    stage: str,
    episodes: int,
    site: str | None = None,
    policy: str | None = None,
    noise: float = 0.0,
    seed: int = 0,
    max_steps: int = 500,
    keep_failed: bool = False,
    method: str = "astar",
    budget_s: float = 5.0,
    planner: Planner | None = None,
    progress: Progress | None = None,
) -> Demos:
    """A dataset of ``episodes`` random lifts of ``stage`` from one source (see the module);
    ``planner`` plans the lifts of ``source="planner"`` (see ``record_planner``)."""
    if episodes < 1:
        raise LiftpathError(f"--episodes: must be at least 1, got {episodes}")
    if not noise >= 0:
        raise LiftpathError(f"--noise: must be 0 or more, got {noise}")
    if source == "planner":
        if planner is None:
            raise LiftpathError("--source planner needs a planner (liftpath.evaluate.run)")
        return record_planner(
            stage, episodes, site, planner, method, budget_s, seed, max_steps, keep_failed, progress
        )
    env, params = make(site=site, stage=stage, n_tasks=episodes, seed=seed, max_steps=max_steps)
    if source in BASELINES:
        fn, theta, detail = baseline(source, params)
    elif source == "policy":
        from liftpath.policy.io import load_policy

        if policy is None:
            raise LiftpathError("--source policy needs --policy DIR|bundled")
        nets, stats, _ = load_policy(policy)
        fn, theta, detail = network_policy, (nets, stats), str(policy)
    else:
        raise LiftpathError(
            f"--source: unknown source {source!r} (scripted, operator, policy or planner)"
        )
    rows, info = record_rollouts(
        env, params, fn, theta, episodes, noise, seed, keep_failed, progress
    )
    meta = {
        "site": site or "casestudy",
        "stage": stage,
        "source": source,
        "source_detail": detail,
        "noise": float(noise),
        "seed": seed,
        "max_steps": max_steps,
        **info,
    }
    return make_demos(rows, meta)


# PLANS OF THE CLASSICAL PLANNERS


def task_modules(site: object, pool: object, i: int) -> list[str | None]:
    """The module each crane lifts in task i of a pool (None: no lift), found by its pick point."""
    from liftpath.site.reach import hook_point_for

    out: list[str | None] = []
    for k, crane in enumerate(site.cranes):
        if not bool(pool.active[i, k]):
            out.append(None)
            continue
        pick = np.asarray(pool.pick_hook[i, k], float)
        place = np.asarray(pool.place_hook[i, k], float)
        found = [
            m.id
            for m in site.modules
            if m.crane == crane.id
            and np.allclose(hook_point_for(crane, m, m.pick), pick, atol=1e-3)
            and np.allclose(hook_point_for(crane, m, m.place), place, atol=1e-3)
        ]
        out.append(found[0] if found else None)
    return out


def planning_site(site: object, pool: object, i: int, stage: str) -> tuple[object, tuple]:
    """The site as the planner sees task i: every crane on site starts at the task's start, C1
    keeps only the lifting crane; and the modules to lift."""
    modules = task_modules(site, pool, i)
    starts = np.asarray(pool.start_q[i], float)
    cranes = tuple(
        dataclasses.replace(c, start=tuple(float(x) for x in starts[k]))
        for k, c in enumerate(site.cranes)
    )
    lifting = tuple(m for m in modules if m is not None)
    if stage == "c1":
        k = next(j for j, m in enumerate(modules) if m is not None)
        cranes = (cranes[k],)
    kept = tuple(m for m in site.modules if any(m.crane == c.id for c in cranes))
    return dataclasses.replace(site, cranes=cranes, modules=kept, current_lifts=lifting), lifting


def record_planner(
    stage: str,
    episodes: int,
    site_file: str | None,
    planner: Planner,
    method: str = "astar",
    budget_s: float = 5.0,
    seed: int = 0,
    max_steps: int = 500,
    keep_failed: bool = False,
    progress: Progress | None = None,
) -> Demos:
    """Plan ``episodes`` random lifts with a classical planner and drive each plan through the
    environment (``track_plan``); lifts the planner cannot plan are skipped and counted.

    ``planner(site, modules, method, budget_s, seed)`` plans the lifts
    (``liftpath.evaluate.run.plan_or_none``; the learner does not import the planners)."""
    site = resolve_site(site_file)
    env, params = make(site=site, stage=stage, n_tasks=episodes, seed=seed, max_steps=max_steps)
    parts, kept, successes, unplanned = [], 0, 0, 0
    for i in range(episodes):
        planning, lifting = planning_site(site, params.tasks, i, stage)
        plan = planner(planning, lifting, method, budget_s, seed + i)
        if plan is None:
            unplanned += 1
        else:
            rows, success = track_plan(env, params, i, plan, site)
            successes += success
            keep = np.array([success or keep_failed])
            parts.append(_rows_of(rows, keep, kept))
            kept += int(keep[0])
        if progress is not None:
            progress(1)
    meta = {
        "site": site_file or "casestudy",
        "stage": stage,
        "source": "planner",
        "source_detail": f"{method}, budget {budget_s:g} s per lift, tracked through the "
        f"environment (gain {TRACK_GAIN})",
        "noise": 0.0,
        "seed": seed,
        "max_steps": max_steps,
        "attempted": episodes,
        "unplanned": unplanned,
        "success_rate": successes / episodes,
    }
    return make_demos(_concat(parts), meta)
