"""The anti-collision shield: what it prevents, what it costs a policy, what it costs in speed.

Three measurements on the case study, stage C3 (both cranes moving), through the code path of
``liftpath evaluate`` (``liftpath.learn.evaluate``) and of the environment benchmark:

- uniform random commands, 10,000 episodes, without and with the shield: episodes that breach a
  clearance rule (the shield must leave none), least clearances, steps it changed;
- the bundled policy, 1,000 held-out episodes, without and with it: success, collisions, lift time;
- dual-crane steps per second of the environment without and with it (random actions, 4,096
  environments, a jitted scan), and with it checking every option exactly at every step
  (``ShieldConfig.quick`` false), and their ratios, the three timed in turn.

Run: python benchmarks/shield.py [--quick | --throughput] (``--throughput``: the last alone,
printed, not recorded)
"""

from __future__ import annotations

import dataclasses
import statistics
import sys
import time

import jax

import liftpath.env as lenv
from env_throughput import STEPS, rollout_fn
from liftpath.env.factory import resolve_site
from liftpath.learn.evaluate import network_policy, random_policy, run_episodes, summarise
from liftpath.policy.io import load_policy
from liftpath.shield import QUERIED_STEPS, shielded
from liftpath.site.model import Site
from record import record


def episodes(env, params, policy, theta, n: int) -> dict:
    return summarise(params, run_episodes(env, params, policy, theta, n))


def row(name: str, shield: bool, m: dict) -> str:
    def num(x: float | None) -> str:
        return "-" if x is None else f"{x:.2f}"

    breached = round(m["collision_rate"] * m["episodes"])
    return (
        f"| {name} | {'yes' if shield else 'no'} | {m['episodes']:,} | {m['success_rate']:.1%} | "
        f"{breached:,} ({m['collision_rate']:.1%}) | {num(m['min_external_clearance_outside_m'])} "
        f"| {num(m['min_internal_clearance_m'])} | {num(m['mean_lift_time_s'])} | "
        f"{m['shield_interventions']:,} of {m['steps']:,} |"
    )


REPEATS = 3


def alternated_rates(envs: tuple, params: lenv.EnvParams, batch: int) -> list[float]:
    """Median steps/s of each environment's jitted random rollout, one run of each in turn,
    ``REPEATS`` times: the machine's drift falls on all of them alike."""
    key = jax.random.PRNGKey(0)
    runs = [jax.jit(rollout_fn(e, params, batch)) for e in envs]
    for run in runs:
        run(key).block_until_ready()  # compiles
    times = [[] for _ in runs]
    for _ in range(REPEATS):
        for run, spent in zip(runs, times, strict=True):
            t0 = time.perf_counter()
            run(key).block_until_ready()
            spent.append(time.perf_counter() - t0)
    return [batch * STEPS / statistics.median(spent) for spent in times]


def main() -> None:
    quick = "--quick" in sys.argv
    n_random, n_policy = (512, 256) if quick else (10_000, 1_000)
    site = resolve_site(None)
    if "--throughput" in sys.argv:  # the throughput alone, printed, not recorded
        print(throughput(site)[-1])
        return
    lines = [
        "| commands | shield | episodes | success | episodes breaching a rule | least external "
        "clearance outside the corridors [m] | least internal clearance [m] | mean lift time "
        "[s] | steps the shield changed |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    env, params = lenv.make(site=site, stage="c3", n_tasks=n_random, seed=11)
    guarded = shielded(env, site)
    key = jax.random.PRNGKey(0)
    for shield, e in ((False, env), (True, guarded)):
        m = episodes(e, params, random_policy, key, n_random)
        lines.append(row("uniform random", shield, m))
        print(lines[-1], flush=True)
    env, params = lenv.make(site=site, stage="c3", n_tasks=n_policy, seed=1)
    nets, stats, _ = load_policy("bundled")
    for shield, e in ((False, env), (True, shielded(env, site))):
        m = episodes(e, params, network_policy, (nets, stats), n_policy)
        lines.append(row("bundled (the plain network PPO learned)", shield, m))
        print(lines[-1], flush=True)
    lines += throughput(site)
    print("\n".join(lines[-2:]))
    if not quick:
        record("Anti-collision shield", lines)


def throughput(site: Site) -> list[str]:
    """The lines on the shielded environment's throughput against the bare one's."""
    env, params = lenv.make(site=site, stage="c3", n_tasks=256, seed=0)
    guarded = shielded(env, site)
    exact = dataclasses.replace(guarded, guard=dataclasses.replace(guarded.guard, quick=False))
    rates = alternated_rates((env, guarded, exact), params, 4096)
    plain, guarded_rate, exact_rate = rates
    return [
        "",
        f"Throughput, stage C3, 4,096 environments, random actions (medians of {REPEATS} runs "
        f"each, the three taken in turn): {plain:,.0f} dual-crane "
        f"steps/s without the shield, {guarded_rate:,.0f} with it "
        f"({guarded_rate / plain:.1%} of the environment's own), {exact_rate:,.0f} with every "
        f"option checked exactly at every step (`quick: false`, {exact_rate / plain:.1%}; the "
        f"same commands): the quick checks pay {guarded_rate / exact_rate:.1f}x. An exact "
        f"check predicts {guarded.guard.horizon} control steps of two simulations (every "
        "crane as commanded, then braking; every crane braking), with one clearance query of "
        "the first and two of the cranes alone, each crane's envelope beside the other braking; "
        "the quick checks bound the envelope from the clearances last measured, then query its "
        f"first {' and '.join(map(str, QUERIED_STEPS))} steps and bound the rest, before they "
        "check it whole.",
    ]


if __name__ == "__main__":
    main()
