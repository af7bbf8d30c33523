"""A genetic algorithm over waypoint encodings.

An individual is ``ga_waypoints`` free waypoints (slew, trolley, hook depth) between the leg's two
ends; its path is the straight segments through them, the slew the short way round between
consecutive waypoints. Fitness (lower is better), with ``ga_weights`` = (w_t, w_e, w_c, w_s):

    w_t · time + w_e · energy + w_c · clearance penalty + w_s · smoothness  (+ 10⁴ if unsafe)

- time [s]: the synchronised trapezoidal duration of the path (``timing.time_path``);
- energy [MJ]: work to raise the hook and load (m g per metre raised) plus the kinetic energy
  given to the load at each segment's peak hook speed (stopped again at each waypoint);
- clearance penalty [m]: how far the path's least rule margin falls below 3 m;
- smoothness [rad]: the sum of turning angles between consecutive segments (in q scaled to
  seconds at top speed);
- unsafe: the motion certificate fails anywhere along the path.

Every generation is evaluated with one batched clearance query. Selection is by tournaments of
three, crossover a blend (BLX-0.5) with probability ``ga_crossover``, mutation Gaussian with
``ga_mutation_sigma`` of each axis's range, and the best two survive unchanged. The initial
population holds the straight line, the classic three-phase lift (hoist up, travel, lower) and
random perturbations of both. It stops after ``ga_generations``, after ``ga_patience``
generations without a 1 % better best once a safe path is found, or when the budget ends.
Individuals are checked with samples ``ga_delta_m`` apart (a stricter certificate than the
planners' ``delta_m``, and faster).
"""

from __future__ import annotations

import math

import numpy as np

from liftpath.plan.certificate import corridor_risk, densify, displacement, reach_radius
from liftpath.plan.lift import LegProblem
from liftpath.plan.timing import sync_time, unwrap_path

G = 9.81
UNSAFE = 1.0e4
SOFT_MARGIN = 3.0


def _paths(problem: LegProblem, genes: np.ndarray) -> list[np.ndarray]:
    return [
        unwrap_path(np.concatenate([problem.q_from[None], g, problem.q_to[None]])) for g in genes
    ]


def evaluate(problem: LegProblem, genes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fitness (P,) and safety (P,) of a population of genes (P, K, 3)."""
    checker, k = problem.checker, problem.k
    cfg = problem.config
    loaded = bool(checker.loaded[k])
    r = reach_radius(checker.scene, k, loaded)
    paths = _paths(problem, genes)
    samples = [densify(p, r, cfg.ga_delta_m)[0] for p in paths]
    sizes = [len(s) for s in samples]
    margin = problem.margins(np.concatenate(samples))
    crane = problem.crane
    v, a = np.asarray(crane.max_speed, float), np.asarray(crane.max_accel, float)
    mass = float(checker.scene.site.module(checker.scene.lift_modules[k]).mass) if loaded else 0.0
    mass += 1000.0  # hook block and rigging
    w_t, w_e, w_c, w_s = cfg.ga_weights
    fitness, safe = np.zeros(len(genes)), np.zeros(len(genes), bool)
    start = 0
    for i, (path, q) in enumerate(zip(paths, samples, strict=True)):
        m = margin[start : start + sizes[i]]
        start += sizes[i]
        d = displacement(r, np.diff(q, axis=0))
        if loaded:
            d = d + corridor_risk(checker.scene, k, q)
        ok = bool(np.all(m >= 0) and np.all(0.5 * (m[:-1] + m[1:] - d) >= 0))
        steps = np.diff(path, axis=0)
        duration = sum(sync_time(s, v, a) for s in steps)
        raised = float(np.clip(-steps[:, 2], 0, None).sum())
        peak = []
        for s in steps:
            d_abs = np.abs(s)
            moving = d_abs > 1e-9
            if not moving.any():
                peak.append(0.0)
                continue
            sigma = float(np.min(v[moving] / d_abs[moving]))
            alpha = float(np.min(a[moving] / d_abs[moving]))
            ds = min(sigma, math.sqrt(alpha))  # peak of s' on a trapezoid over s in [0, 1]
            speed = ds * math.hypot(abs(s[0]) * float(path[:, 1].max()), s[1], s[2])
            peak.append(speed)
        energy = (mass * G * raised + 0.5 * mass * float(np.sum(np.square(peak)))) / 1e6
        scaled = steps / v
        norms = np.linalg.norm(scaled, axis=1)
        turn = 0.0
        for u, w, nu, nw in zip(scaled[:-1], scaled[1:], norms[:-1], norms[1:], strict=True):
            if nu > 1e-9 and nw > 1e-9:
                turn += math.acos(float(np.clip(np.dot(u, w) / (nu * nw), -1, 1)))
        penalty = max(0.0, SOFT_MARGIN - float(m.min()))
        fitness[i] = w_t * duration + w_e * energy + w_c * penalty + w_s * turn
        fitness[i] += 0.0 if ok else UNSAFE
        safe[i] = ok
    return fitness, safe


def _seeds(problem: LegProblem, n_way: int) -> np.ndarray:
    a, b = problem.unwrapped_ends()
    s = np.linspace(0, 1, n_way + 2)[1:-1, None]
    straight = a + s * (b - a)
    h_top = problem.crane.hook_range[0]
    up = np.array([a[0], a[1], h_top])
    down = np.array([b[0], b[1], h_top])
    legs = np.stack([up, down])
    three = np.concatenate([legs[:1], up + s[: max(n_way - 2, 0)] * (down - up), legs[1:]])[:n_way]
    return np.stack([straight, three])


def _clip(problem: LegProblem, genes: np.ndarray) -> np.ndarray:
    lo, hi = problem.bounds()[1:, 0], problem.bounds()[1:, 1]
    genes[..., 1:] = np.clip(genes[..., 1:], lo, hi)
    return genes


def plan_ga(problem: LegProblem) -> np.ndarray | None:
    """The fittest safe path (k, 3) found within the budget, or None."""
    cfg = problem.config
    rng = np.random.default_rng(cfg.seed)
    n_way, n_pop = cfg.ga_waypoints, cfg.ga_population
    span = problem.bounds()[:, 1] - problem.bounds()[:, 0]
    sigma = cfg.ga_mutation_sigma * span
    seeds = _seeds(problem, n_way)
    pop = np.concatenate(
        [
            seeds,
            seeds[rng.integers(0, len(seeds), n_pop - len(seeds))]
            + rng.normal(0, 1, (n_pop - len(seeds), n_way, 3)) * sigma,
        ]
    )
    pop = _clip(problem, pop)
    fitness, safe = evaluate(problem, pop)
    best, stalled = float(fitness.min()), 0
    for _ in range(cfg.ga_generations):
        if problem.time_left() <= 0 or stalled >= cfg.ga_patience:
            break
        order = np.argsort(fitness)
        children = [pop[order[0]], pop[order[1]]]  # elitism
        while len(children) < n_pop:
            p1, p2 = (pop[_tournament(rng, fitness)] for _ in range(2))
            child = p1.copy()
            if rng.random() < cfg.ga_crossover:  # BLX-0.5
                lo, hi = np.minimum(p1, p2), np.maximum(p1, p2)
                ext = 0.5 * (hi - lo)
                child = rng.uniform(lo - ext, hi + ext)
            mask = rng.random(child.shape) < 1.0 / n_way
            child = child + mask * rng.normal(0, 1, child.shape) * sigma
            children.append(child)
        pop = _clip(problem, np.stack(children))
        fitness, safe = evaluate(problem, pop)
        stale = safe.any() and fitness.min() > best - 0.01 * abs(best)
        stalled = stalled + 1 if stale else 0  # patience starts with the first safe path
        best = min(best, float(fitness.min()))
    if not safe.any():
        return None
    best = int(np.argmin(np.where(safe, fitness, np.inf)))
    return _paths(problem, pop[best : best + 1])[0]


def _tournament(rng: np.random.Generator, fitness: np.ndarray, size: int = 3) -> int:
    idx = rng.integers(0, len(fitness), size)
    return int(idx[np.argmin(fitness[idx])])
