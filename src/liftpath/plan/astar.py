"""A* on a discretised configuration space (slew wraps round, trolley and hook on a grid).

The grid's states are checked in one batch with the clearance engine; A* then searches the
26-connected grid with cost = cruise time of each step (axes in parallel at top speed) plus a
clearance penalty, ``astar_clearance_weight`` seconds per metre of margin missing below
``astar_clearance_soft_m``; the heuristic is the cruise time to the goal, which never
overestimates. The start and the goal join their nearest free grid states. The path found is then
certified segment by segment (lazy A*): an edge whose motion the certificate rejects is removed
and the search runs again, until a certified path is found or the budget ends.
"""

from __future__ import annotations

import heapq
import itertools
import time

import numpy as np

from liftpath.plan.lift import LegProblem


class Grid:
    def __init__(self, problem: LegProblem) -> None:
        res = problem.config.astar_resolution
        (r0, r1), (h0, h1) = problem.crane.trolley_range, problem.crane.hook_range
        self.n_phi = max(8, round(360.0 / res[0]))
        self.phi = -np.pi + np.arange(self.n_phi) * 2 * np.pi / self.n_phi
        self.r = np.linspace(r0, r1, max(2, int(np.ceil((r1 - r0) / res[1])) + 1))
        self.h = np.linspace(h0, h1, max(2, int(np.ceil((h1 - h0) / res[2])) + 1))
        self.shape = (self.n_phi, len(self.r), len(self.h))
        ii = np.stack(np.meshgrid(*[np.arange(s) for s in self.shape], indexing="ij"), -1)
        self.index = ii.reshape(-1, 3)
        self.q = np.stack(
            [self.phi[self.index[:, 0]], self.r[self.index[:, 1]], self.h[self.index[:, 2]]], -1
        )

    def flat(self, i: int, j: int, k: int) -> int:
        return (i * self.shape[1] + j) * self.shape[2] + k

    def nearest(self, q: np.ndarray, free: np.ndarray) -> int:
        """The free grid state nearest to q, in cruise time."""
        d = np.abs(self.q - q)
        d[:, 0] = np.minimum(d[:, 0], 2 * np.pi - d[:, 0])
        cost = np.where(free, np.max(d / self.v, 1), np.inf)
        return int(np.argmin(cost))


def plan_astar(problem: LegProblem) -> np.ndarray | None:
    """A path (k, 3) from problem.q_from to problem.q_to, or None within the budget."""
    cfg = problem.config
    grid = Grid(problem)
    grid.v = np.asarray(problem.crane.max_speed, float)
    margin = problem.margins(grid.q)
    free = margin >= 0
    if not free.any():
        return None
    penalty = cfg.astar_clearance_weight * np.maximum(0.0, cfg.astar_clearance_soft_m - margin)
    start, goal = grid.nearest(problem.q_from, free), grid.nearest(problem.q_to, free)
    offsets = [o for o in itertools.product((-1, 0, 1), repeat=3) if any(o)]
    step = np.array([grid.phi[1] - grid.phi[0], grid.r[1] - grid.r[0], grid.h[1] - grid.h[0]])
    step_cost = [float(np.max(np.abs(np.array(o)) * step / grid.v)) for o in offsets]
    goal_q = grid.q[goal]
    blocked: set[tuple[int, int]] = set()
    while problem.time_left() > 0:
        nodes = _search(
            grid,
            free,
            penalty,
            start,
            goal,
            goal_q,
            offsets,
            step_cost,
            blocked,
            problem.deadline,
            cfg.astar_weight,
        )
        if nodes is None:
            return None
        path = np.concatenate([problem.q_from[None], grid.q[nodes], problem.q_to[None]])
        cert = problem.certify(path)
        if cert.ok:
            return path
        s = cert.bad_segment
        if s <= 0 or s >= len(nodes):  # a connection to the start or goal failed
            end = start if s <= 0 else goal
            free = free.copy()
            free[end] = False
            if s <= 0:
                start = grid.nearest(problem.q_from, free)
            else:
                goal = grid.nearest(problem.q_to, free)
                goal_q = grid.q[goal]
            continue
        a, b = nodes[s - 1], nodes[s]
        blocked |= {(a, b), (b, a)}
    return None


def _search(
    grid: Grid,
    free: np.ndarray,
    penalty: np.ndarray,
    start: int,
    goal: int,
    goal_q: np.ndarray,
    offsets: list[tuple[int, int, int]],
    step_cost: list[float],
    blocked: set[tuple[int, int]],
    deadline: float,
    weight: float = 1.0,
) -> list[int] | None:
    n_phi, n_r, n_h = grid.shape

    d = np.abs(grid.q - goal_q)
    d[:, 0] = np.minimum(d[:, 0], 2 * np.pi - d[:, 0])
    hv = (weight * np.max(d / grid.v, 1)).tolist()
    free = free.tolist()
    penalty = penalty.tolist()
    index = grid.index.tolist()

    g = {start: 0.0}
    parent = {start: -1}
    heap = [(hv[start], start)]
    closed = set()
    count = 0
    while heap:
        _, node = heapq.heappop(heap)
        if node in closed:
            continue
        if node == goal:
            out = [node]
            while parent[out[-1]] >= 0:
                out.append(parent[out[-1]])
            return out[::-1]
        closed.add(node)
        count += 1
        if count % 512 == 0 and time.perf_counter() > deadline:
            return None
        i, j, k = index[node]
        for (di, dj, dk), c in zip(offsets, step_cost, strict=True):
            jj, kk = j + dj, k + dk
            if not (0 <= jj < n_r and 0 <= kk < n_h):
                continue
            nb = ((i + di) % n_phi * n_r + jj) * n_h + kk
            if not free[nb] or nb in closed or (node, nb) in blocked:
                continue
            cost = g[node] + c + penalty[nb] * c
            if cost < g.get(nb, np.inf):
                g[nb] = cost
                parent[nb] = node
                heapq.heappush(heap, (cost + hv[nb], nb))
    return None
