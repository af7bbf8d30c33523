"""Held-out checks: how fast ``liftpath.learn.evaluate`` runs a stage's held-out lifts.

Every training stage runs one such check every ``eval_every_steps`` (default 1 M env steps),
and ``liftpath evaluate`` is the same code path. Measured: the bundled policy on 512 random C3
lifts of the case study (the default ``eval_episodes``), one jitted batched rollout to the end of
the last episode, then ``summarise``; the median of 5 runs after one that compiles.

Run: python benchmarks/held_out.py [--no-record]
"""

from __future__ import annotations

import sys

import jax

import liftpath.env as lenv
from liftpath.learn.evaluate import episode_runner, network_policy, summarise
from liftpath.policy.io import load_policy
from record import machine, median_seconds, record

EPISODES = 512


def main() -> None:
    env, params = lenv.make(stage="c3", n_tasks=EPISODES, seed=1)
    nets, stats, _ = load_policy("bundled")
    run = episode_runner(env, network_policy, EPISODES)
    theta = (nets, stats)

    def check() -> dict:
        return summarise(params, jax.device_get(run(theta, params)))

    figures = check()  # compiles
    seconds = median_seconds(check, repeats=5)
    steps = figures["steps"]
    lines = [
        "| stage | episodes | env steps | median s | episodes/s | env steps/s | success |",
        "|---|---:|---:|---:|---:|---:|---:|",
        f"| C3 | {EPISODES} | {steps:,} | {seconds:.2f} | {EPISODES / seconds:,.0f} | "
        f"{steps / seconds:,.0f} | {figures['success_rate']:.1%} |",
    ]
    print(machine())
    print("\n".join(lines))
    if "--no-record" not in sys.argv:
        record("Held-out checks", lines)


if __name__ == "__main__":
    main()
