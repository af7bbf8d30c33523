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

import numpy as np

from liftpath.crane.motion import wrap
from liftpath.plan.certificate import corridor_risk, displacement, reach_radius
from liftpath.plan.lift import LegProblem

G = 9.81
UNSAFE = 1.0e4
SOFT_MARGIN = 3.0


def _paths(problem: LegProblem, genes: np.ndarray) -> np.ndarray:
    """(P, K + 2, 3) every individual's path, its ends included, each slew step the short way."""
    ends = (
        np.broadcast_to(problem.q_from, (len(genes), 1, 3)),
        np.broadcast_to(problem.q_to, (len(genes), 1, 3)),
    )
    paths = np.concatenate([ends[0], genes, ends[1]], 1).astype(float)
    slew = wrap(np.diff(paths[..., 0], axis=1))
    paths[:, 1:, 0] = paths[:, :1, 0] + np.cumsum(slew, 1)
    return paths


def _samples(paths: np.ndarray, r: float, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """Every path's samples at most ``delta`` apart in displacement bound (as ``densify``), one
    population after the other (S, 3), and where each individual's begin (P,)."""
    steps = np.diff(paths, axis=1)
    n = np.maximum(1, np.ceil(displacement(r, steps) / delta)).astype(int)
    # a zero step before each path puts its first waypoint among the samples
    steps = np.concatenate([np.zeros_like(steps[:, :1]), steps], 1).reshape(-1, 3)
    n = np.concatenate([np.ones((len(paths), 1), int), n], 1).ravel()
    origin = np.concatenate([paths[:, :1], paths[:, :-1]], 1).reshape(-1, 3)
    step = np.repeat(np.arange(n.size), n)
    within = np.arange(step.size) - np.repeat(np.cumsum(n) - n, n) + 1
    q = origin[step] + (within / n[step])[:, None] * steps[step]
    sizes = n.reshape(len(paths), -1).sum(1)
    return q, np.cumsum(sizes) - sizes


def _per_step(limit: np.ndarray, d: np.ndarray, moving: np.ndarray) -> np.ndarray:
    """(P, S) the tightest ``limit / d`` over each step's moving axes (inf where none moves)."""
    return np.min(np.where(moving, limit / np.where(moving, d, 1.0), np.inf), -1)


def _durations(steps: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(P,) each path's synchronised rest-to-rest time (``timing.sync_time`` of every step)."""
    d = np.abs(steps)
    sigma, alpha = (_per_step(x, d, d > 1e-12) for x in (v, a))
    moving = np.isfinite(sigma)
    sigma, alpha = np.where(moving, sigma, 1.0), np.where(moving, alpha, 1.0)
    triangle = sigma * sigma / alpha >= 1.0
    t = np.where(triangle, 2.0 * np.sqrt(1.0 / alpha), 1.0 / sigma + sigma / alpha)
    return np.sum(np.where(moving, t, 0.0), -1)


def _peak_speeds(paths: np.ndarray, steps: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(P, S) the load's peak speed on each step's trapezoid [m/s]."""
    d = np.abs(steps)
    moving = d > 1e-9
    sigma, alpha = (_per_step(x, d, moving) for x in (v, a))
    ds = np.where(moving.any(-1), np.minimum(sigma, np.sqrt(alpha)), 0.0)  # peak of s' on [0, 1]
    reach = paths[..., 1].max(1, keepdims=True)
    return ds * np.sqrt((d[..., 0] * reach) ** 2 + d[..., 1] ** 2 + d[..., 2] ** 2)


def _turning(steps: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(P,) the sum of turning angles between consecutive steps, in q scaled to seconds."""
    scaled = steps / v
    norms = np.linalg.norm(scaled, axis=-1)
    u, w, nu, nw = scaled[:, :-1], scaled[:, 1:], norms[:, :-1], norms[:, 1:]
    both = (nu > 1e-9) & (nw > 1e-9)
    cos = np.sum(u * w, -1) / np.where(both, nu * nw, 1.0)
    return np.sum(np.where(both, np.arccos(np.clip(cos, -1, 1)), 0.0), -1)


def evaluate(problem: LegProblem, genes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fitness (P,) and safety (P,) of a population of genes (P, K, 3), in one clearance query
    of every individual's samples."""
    checker, k = problem.checker, problem.k
    cfg = problem.config
    loaded = bool(checker.loaded[k])
    r = reach_radius(checker.scene, k, loaded)
    paths = _paths(problem, genes)
    q, begins = _samples(paths, r, cfg.ga_delta_m)
    margin = problem.margins(q)
    d = displacement(r, np.diff(q, axis=0))
    if loaded:
        d = d + corridor_risk(checker.scene, k, q)
    step_ok = np.append(0.5 * (margin[:-1] + margin[1:] - d) >= 0, True)
    step_ok[begins[1:] - 1] = True  # from one individual's last sample to the next one's first
    safe = np.logical_and.reduceat((margin >= 0) & step_ok, begins)
    least = np.minimum.reduceat(margin, begins)

    crane = problem.crane
    v, a = np.asarray(crane.max_speed, float), np.asarray(crane.max_accel, float)
    mass = float(checker.scene.site.module(checker.scene.lift_modules[k]).mass) if loaded else 0.0
    mass += 1000.0  # hook block and rigging
    steps = np.diff(paths, axis=1)
    raised = np.clip(-steps[..., 2], 0, None).sum(1)
    peak = _peak_speeds(paths, steps, v, a)
    energy = (mass * G * raised + 0.5 * mass * np.sum(peak**2, 1)) / 1e6
    penalty = np.maximum(0.0, SOFT_MARGIN - least)
    w_t, w_e, w_c, w_s = cfg.ga_weights
    fitness = (
        w_t * _durations(steps, v, a) + w_e * energy + w_c * penalty + w_s * _turning(steps, v)
    )
    return fitness + np.where(safe, 0.0, UNSAFE), safe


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
