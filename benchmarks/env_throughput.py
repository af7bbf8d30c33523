"""Dual-crane environment throughput: steps per second at several batch sizes.

Stage C3 on the case study (both cranes moving, every obstacle, exact clearances below the cap),
random actions, automatic resets, the whole rollout jitted as one ``lax.scan``.
Run: python benchmarks/env_throughput.py [--quick]
"""

from __future__ import annotations

import sys

import jax
import numpy as np

import liftpath.env as lenv
from record import median_seconds, record

STEPS = 200


def rollout_fn(env: lenv.DualCraneEnv, params: lenv.EnvParams, batch: int):
    step = jax.vmap(env.step, in_axes=(0, 0, 0, None))

    def run(key: jax.Array) -> jax.Array:
        keys = jax.random.split(key, batch)
        _, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)

        def body(carry, _):
            state, key = carry
            key, k_act, k_step = jax.random.split(key, 3)
            action = jax.random.uniform(k_act, (batch, env.n_cranes, 3), minval=-1, maxval=1)
            _, state, reward, *_ = step(jax.random.split(k_step, batch), state, action, params)
            return (state, key), reward.sum()

        (_, _), rewards = jax.lax.scan(body, (state, key), None, length=STEPS)
        return rewards.sum()

    return jax.jit(run)


def main() -> None:
    quick = "--quick" in sys.argv
    env, params = lenv.make(stage="c3", n_tasks=256, seed=0)
    lines = ["| parallel environments | dual-crane steps per second |", "|---:|---:|"]
    best = 0.0
    for batch in (1, 256) if quick else (1, 256, 1024, 4096):
        run = rollout_fn(env, params, batch)
        key = jax.random.PRNGKey(0)
        run(key).block_until_ready()
        repeats = 3 if batch > 1 else 5
        seconds = median_seconds(lambda run=run, key=key: run(key).block_until_ready(), repeats)
        rate = batch * STEPS / seconds
        best = max(best, rate)
        lines.append(f"| {batch:,} | {rate:,.0f} |")
        print(lines[-1], flush=True)
    sweep = params.sweep
    m = sweep.obstacles.shape[-1] - 1  # the padding entry's index
    k_load, k_hook = (int(np.max(np.sum(np.asarray(t) < m, -1))) for t in (sweep.load, sweep.hook))
    lines += [
        "",
        f"Best: {best:,.0f} steps/s. Stage C3, case study ({m} obstacles; the load is measured "
        f"against at most {k_load} and the hook and rope against at most {k_hook}, the ones "
        f"their slew sector and trolley band can come within 5 m of, in lists padded to "
        f"{sweep.load.shape[-1]} and {sweep.hook.shape[-1]}), random actions, {STEPS}-step "
        "jitted scans.",
    ]
    if not quick:
        record("Environment throughput", lines)


if __name__ == "__main__":
    main()
