"""Clearance engine throughput: box-pair distances and full scene queries per second.

Box pairs: random VA-OBB pairs through the jitted kernel, in batches.
Scene queries: both cranes of the case study (every obstacle, every part, external and internal
clearance with nearest-obstacle ids), vmapped over batches of random configurations.
Run: python benchmarks/clearance.py [--quick]
"""

from __future__ import annotations

import sys

import jax
import jax.numpy as jnp
import numpy as np

from liftpath.geometry.kernels import box_distance
from liftpath.scene import Scene, clearance
from liftpath.site.casestudy import case_study
from liftpath.sweep import capped_clearance, sweep_plan, sweep_tables
from record import median_seconds, record


def random_boxes(rng: np.random.Generator, n: int) -> jnp.ndarray:
    centre = rng.uniform(-8, 8, (n, 3))
    half = rng.uniform(0.05, 5, (n, 3))
    yaw = rng.uniform(-np.pi, np.pi, (n, 1))
    return jnp.asarray(np.concatenate([centre, half, yaw], 1), jnp.float32)


def box_pairs_per_second(n: int) -> float:
    rng = np.random.default_rng(0)
    a, b = random_boxes(rng, n), random_boxes(rng, n)
    kernel = jax.jit(box_distance)
    kernel(a, b).block_until_ready()
    return n / median_seconds(lambda: kernel(a, b).block_until_ready())


def scene_queries_per_second(scene: Scene, batch: int) -> float:
    rng = np.random.default_rng(1)
    lo, hi = np.array([-np.pi, 3.0, 4.0]), np.array([np.pi, 40.0, 30.0])
    q = jnp.asarray(rng.uniform(lo, hi, (batch, 2, 3)), jnp.float32)
    loaded = jnp.asarray(rng.random((batch, 2)) < 0.5)
    query = jax.jit(jax.vmap(clearance, in_axes=(None, 0, 0)))

    def run() -> None:
        jax.block_until_ready(query(scene.arrays, q, loaded))

    run()
    return batch / median_seconds(run)


def capped_queries_per_second(site: object, scene: Scene, batch: int) -> float:
    """The environment's query: the same scene through the sweep tables, exact below 5 m."""
    arrays = scene.arrays
    tables = sweep_tables(site.cranes, site.obstacles, (8.0, 3.6, 3.0))
    plan = sweep_plan(site.cranes, (8.0, 3.6, 3.0), np.zeros((1, 7)))
    far = jnp.array([[1e5, 1e5, 1e5, 0.1, 0.1, 0.1, 0.0]] * 2)
    present, nowhere = jnp.ones(2, bool), jnp.zeros(2, bool)

    def one(q: jax.Array, loaded: jax.Array) -> object:
        return capped_clearance(
            tables,
            plan,
            arrays.cranes,
            arrays.rules,
            q,
            loaded,
            present,
            arrays.load_size,
            arrays.corridors,
            far,
            nowhere,
            jnp.zeros((0, 7)),
        )

    rng = np.random.default_rng(1)
    lo, hi = np.array([-np.pi, 3.0, 4.0]), np.array([np.pi, 40.0, 30.0])
    q = jnp.asarray(rng.uniform(lo, hi, (batch, 2, 3)), jnp.float32)
    loaded = jnp.asarray(rng.random((batch, 2)) < 0.5)
    query = jax.jit(jax.vmap(one))

    def run() -> None:
        jax.block_until_ready(query(q, loaded))

    run()
    return batch / median_seconds(run)


def main() -> None:
    quick = "--quick" in sys.argv
    site = case_study()
    scene = Scene.from_site(site)
    n_obstacles = len(scene.obstacle_ids)
    lines = ["| measure | batch | per second |", "|---|---:|---:|"]
    for n in (10_000,) if quick else (10_000, 1_000_000):
        rate = box_pairs_per_second(n)
        lines.append(f"| box-pair distances | {n:,} | {rate:,.0f} |")
        print(lines[-1], flush=True)
    for batch in (1, 256) if quick else (1, 256, 4096):
        rate = scene_queries_per_second(scene, batch)
        label = f"case-study scene queries (2 cranes, {n_obstacles} obstacles)"
        lines.append(f"| {label} | {batch:,} | {rate:,.0f} |")
        print(lines[-1], flush=True)
        capped = capped_queries_per_second(site, scene, batch)
        lines.append(
            f"| the same through the sweep tables (exact below 5 m) | {batch:,} | "
            f"{capped:,.0f} ({capped / rate:.1f}x) |"
        )
        print(lines[-1], flush=True)
    pairs = 2 * 6 * n_obstacles + 2 * 3 + 49
    lines += [
        "",
        f"One scene query evaluates {pairs} box pairs (6 moving parts x {n_obstacles} "
        "obstacles per crane, 3 hanging parts against the own mast, 7 x 7 between cranes).",
    ]
    if not quick:
        record("Clearance engine", lines)


if __name__ == "__main__":
    main()
