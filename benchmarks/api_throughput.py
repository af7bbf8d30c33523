"""Throughput of the standard-API wrappers beside the jitted core they wrap.

Random actions, the case study's random lifts, one process:
- Gymnasium ``gymnasium.make("liftpath/TowerCrane-v0", stage="c1")``: steps per second of
  ``step`` calls (resets included when episodes end);
- PettingZoo ``liftpath.env.parallel_env(stage="c3")``: steps per second (both cranes a step);
- ``TowerCraneVectorEnv(1024)`` in C1: environment steps per second, beside the core itself on
  the same batch (``env.step`` vmapped in a jitted ``lax.scan``, observations kept);
- Stable-Baselines3 PPO (the ``compare`` extra): env steps per second of ``model.learn`` through
  ``liftpath.env.sb3.LiftpathVecEnv`` beside its figure through ``DummyVecEnv`` copies of the
  Gymnasium environment (``sb3_reference.py``), the same networks and rollout shape.
The Gymnasium and PettingZoo rows are measured three times: in this process; in a child process
pinned to one CPU core (where XLA's CPU runtime never wakes a second core to run a step's
independent kernels side by side); and in a child process with JAX's asynchronous dispatch off
(``jax.config.update("jax_cpu_enable_async_dispatch", False)`` before JAX starts: each call
runs in the calling thread, not handed to another).
Run: python benchmarks/api_throughput.py [--no-record] (also part of env_throughput.py)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import gymnasium
import jax
import numpy as np

import liftpath  # noqa: F401  (registers liftpath/TowerCrane-v0)
import liftpath.env as lenv
from liftpath.env.gym import TowerCraneVectorEnv
from liftpath.errors import LiftpathError
from record import median_seconds, record

VECTOR_BATCH = 1024
SB3_SHAPE = {"num_steps": 16, "hidden": (64, 64), "epochs": 2}


def single_env_rate(steps: int = 5000) -> float:
    env = gymnasium.make("liftpath/TowerCrane-v0", stage="c1")
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 3)).astype(np.float32)
    env.reset(seed=0)
    env.step(actions[0])  # compiles

    def run() -> None:
        env.reset(seed=0)
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()

    return steps / median_seconds(run, 3)


def parallel_env_rate(steps: int = 5000) -> float:
    env = lenv.parallel_env(stage="c3")
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 2, 3)).astype(np.float32)
    env.reset(seed=0)

    def run() -> None:
        env.reset(seed=0)
        for a in actions:
            env.step(dict(zip(env.agents, a, strict=False)))
            if not env.agents:
                env.reset()

    run()  # compiles
    return steps / median_seconds(run, 3)


def vector_env_rate(steps: int = 200) -> float:
    venv = TowerCraneVectorEnv(VECTOR_BATCH, stage="c1")
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, VECTOR_BATCH, 3))
    actions = actions.astype(np.float32)
    venv.reset(seed=0)
    venv.step(actions[0])  # compiles

    def run() -> None:
        for a in actions:
            venv.step(a)

    return VECTOR_BATCH * steps / median_seconds(run, 3)


def core_rate(steps: int = 200) -> float:
    """The core on the vector env's batch: what the wrapper could reach at most."""
    env, params = lenv.make(stage="c1")
    step = jax.vmap(env.step, in_axes=(0, 0, 0, None))

    def rollout(key: jax.Array) -> jax.Array:
        _, state = jax.vmap(env.reset, in_axes=(0, None))(
            jax.random.split(key, VECTOR_BATCH), params
        )

        def body(carry: tuple, _: None) -> tuple:
            state, key = carry
            key, k_act, k_step = jax.random.split(key, 3)
            action = jax.random.uniform(k_act, (VECTOR_BATCH, env.n_cranes, 3), minval=-1)
            obs, state, reward, *_ = step(jax.random.split(k_step, VECTOR_BATCH), state, action,
                                          params)  # fmt: skip
            return (state, key), (obs.sum() + reward.sum())  # the observations are kept

        return jax.lax.scan(body, (state, key), None, length=steps)[1].sum()

    run = jax.jit(rollout)
    key = jax.random.PRNGKey(0)
    run(key).block_until_ready()
    return VECTOR_BATCH * steps / median_seconds(lambda: run(key).block_until_ready(), 3)


def sb3_rates(env_steps: int = 8192, num_envs: int = 8) -> dict | None:
    """Stable-Baselines3 PPO's env steps/s through the adapter and through DummyVecEnv."""
    try:
        from liftpath.env.sb3 import LiftpathVecEnv
        from sb3_reference import make_vec_env, sb3_ppo_steps_per_second
    except LiftpathError as e:  # the compare extra is not installed
        print(f"Stable-Baselines3 rows skipped: {e}")
        return None

    def adapter(n: int) -> object:
        venv = LiftpathVecEnv(n, stage="c1")
        venv.seed(0)
        venv.reset()
        venv.step(np.zeros((n, 3), np.float32))  # compiles
        return venv

    minibatch = num_envs * SB3_SHAPE["num_steps"] // 4
    shape = (SB3_SHAPE["num_steps"], SB3_SHAPE["hidden"], SB3_SHAPE["epochs"], minibatch)
    wide = 256
    return {
        "dummy": sb3_ppo_steps_per_second(env_steps, num_envs, *shape, make=make_vec_env),
        "adapter": sb3_ppo_steps_per_second(env_steps, num_envs, *shape, make=adapter),
        "adapter_wide": sb3_ppo_steps_per_second(
            8 * env_steps, wide, *shape[:3], wide * SB3_SHAPE["num_steps"] // 4, make=adapter
        ),
        "wide": wide,
        "num_envs": num_envs,
    }


def child_rates(prefix: tuple[str, ...] = (), flags: tuple[str, ...] = ()) -> dict:
    """The single-env rates of a child process, started with ``prefix`` and given ``flags``."""
    command = [*prefix, sys.executable, __file__, "--single-env-json", *flags]
    out = subprocess.run(command, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.splitlines()[-1])


def one_core_rates() -> dict:
    """The single-env rates of a child process pinned to one core."""
    return child_rates(("taskset", "-c", str(min(os.sched_getaffinity(0)))))


def synchronous_rates() -> dict:
    """The single-env rates of a child process whose JAX runs each call in the calling thread
    (``jax_cpu_enable_async_dispatch`` off before JAX starts), all cores free."""
    return child_rates(flags=("--synchronous",))


def single_env_rates() -> dict:
    return {"gymnasium": single_env_rate(), "pettingzoo": parallel_env_rate()}


def rows() -> tuple[list[str], dict]:
    t0 = time.perf_counter()
    figures = {**single_env_rates(), "vector": vector_env_rate(), "core": core_rate()}
    one_core, synchronous = one_core_rates(), synchronous_rates()
    sb3 = sb3_rates()
    ratio = figures["vector"] / figures["core"]
    ref = sb3["dummy"] if sb3 else None
    versions = f"{ref['sb3_version']}, torch {ref['torch_version']}" if ref else "not installed"
    lines = [
        "| interface | stage | steps per second | against |",
        "|---|---|---:|---|",
        f"| Gymnasium `liftpath/TowerCrane-v0` (one env) | C1 | {figures['gymnasium']:,.0f} | "
        "target 10,000 |",
        f"| PettingZoo `parallel_env` (both cranes a step) | C3 | {figures['pettingzoo']:,.0f} | "
        "target 5,000 |",
        f"| Gymnasium, the process pinned to one core | C1 | {one_core['gymnasium']:,.0f} | "
        f"{one_core['gymnasium'] / figures['gymnasium']:.1f}x unpinned |",
        f"| PettingZoo, the process pinned to one core | C3 | {one_core['pettingzoo']:,.0f} | "
        f"{one_core['pettingzoo'] / figures['pettingzoo']:.1f}x unpinned |",
        f"| Gymnasium, `jax_cpu_enable_async_dispatch` off | C1 | "
        f"{synchronous['gymnasium']:,.0f} | {synchronous['gymnasium'] / figures['gymnasium']:.1f}x "
        "the default |",
        f"| PettingZoo, `jax_cpu_enable_async_dispatch` off | C3 | "
        f"{synchronous['pettingzoo']:,.0f} | "
        f"{synchronous['pettingzoo'] / figures['pettingzoo']:.1f}x the default |",
        f"| `TowerCraneVectorEnv({VECTOR_BATCH})` | C1 | {figures['vector']:,.0f} | "
        f"{ratio:.0%} of the core (target 70 %) |",
        f"| the core: `env.step` vmapped, jitted scan, observations kept ({VECTOR_BATCH} envs) "
        f"| C1 | {figures['core']:,.0f} | - |",
    ]
    if sb3:
        n, w = sb3["num_envs"], sb3["wide"]
        base = sb3["dummy"]["steps_per_second"]
        for name, key in ((f"DummyVecEnv of {n} Gymnasium envs", "dummy"),
                          (f"`LiftpathVecEnv({n})`", "adapter"),
                          (f"`LiftpathVecEnv({w})`", "adapter_wide")):  # fmt: skip
            rate = sb3[key]["steps_per_second"]
            lines.append(
                f"| Stable-Baselines3 PPO `learn`, {name} | C1 | {rate:,.0f} | "
                f"{rate / base:.1f}x DummyVecEnv |"
            )
    lines += [
        "",
        "Random actions; the Gymnasium and PettingZoo rows time 5,000 `step` calls (and the "
        "resets of episodes that end), the vector rows 200 steps of the batch; medians of 3. "
        f"Stable-Baselines3 ({versions})"
        f": PPO with actor and critic tanh MLPs {list(SB3_SHAPE['hidden'])}, "
        f"{SB3_SHAPE['num_steps']} steps per environment per rollout, {SB3_SHAPE['epochs']} "
        "epochs, minibatches of a quarter of the rollout; only `model.learn` timed. "
        f"Measured in {time.perf_counter() - t0:.0f} s.",
    ]
    figures_out = {"figures": figures, "one_core": one_core, "synchronous": synchronous}
    return lines, figures_out | {"sb3": sb3}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-record", action="store_true", help="do not write BENCHMARKS.md")
    parser.add_argument("--single-env-json", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--synchronous", action="store_true", help=argparse.SUPPRESS)
    a = parser.parse_args()
    if a.synchronous:
        jax.config.update("jax_cpu_enable_async_dispatch", False)
    if a.single_env_json:  # the child of one_core_rates and synchronous_rates
        print(json.dumps(single_env_rates()))
        return
    lines, _ = rows()
    print("\n".join(lines))
    if not a.no_record:
        record("Standard-API throughput", lines)


if __name__ == "__main__":
    main()
