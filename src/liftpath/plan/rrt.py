"""RRT*, RRT-Connect and Informed RRT* through OMPL's Python bindings (the ``ompl`` package).

The state space is SO(2) x R²: the slew is a real angle on the circle (OMPL's SO2 space
interpolates and measures the short way round, so a path may turn through ±π freely and the
certificate unwraps each step the same way), trolley and hook depth are bounded reals. The
subspace weights make the space's distance a travel time at top speed (slew weighted 1/ω_max).
A state is valid when the clearance engine finds every rule kept; a motion is valid only when the
motion certificate (``certify_path``) says so, one batched query per edge. RRT* and Informed RRT*
are anytime: after their first path they improve it for ``rrt_improve_s`` (within the leg's
budget; the smoothing afterwards does the rest); RRT-Connect stops at its first.
"""

from __future__ import annotations

import numpy as np

from liftpath.plan.lift import LegProblem

PLANNERS = ("rrtstar", "rrtconnect", "informed")
RANGE_S = 10.0
"""longest edge the planners grow, in the space's distance (seconds of travel at top speed)"""


def seeded_ompl(seed: int) -> tuple[object, object, object]:
    """OMPL's modules, its random numbers seeded with ``seed``: every planner and sampler made
    after this draws from that seed's sequence, so a plan repeats with its seed."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)  # reseeding after the first draw logs an error, harmlessly
    ou.RNG.setSeed(seed % (2**31 - 1) + 1)  # OMPL ignores the seed 0
    return ob, og, ou


def plan_rrt(problem: LegProblem) -> np.ndarray | None:
    """A path (k, 3) from problem.q_from to problem.q_to with ``config.rrt_planner``."""
    ob, og, _ = seeded_ompl(problem.config.seed)
    name = problem.config.rrt_planner
    if name not in PLANNERS:
        raise ValueError(f"rrt_planner: {name!r} is not one of {', '.join(PLANNERS)}")
    if name == "informed":  # OMPL's informed sampler needs a real vector space
        space, to_q, state = _real_space(ob, problem)
    else:
        space, to_q, state = _circle_space(ob, problem)
    setup = og.SimpleSetup(space)
    si = setup.getSpaceInformation()

    def valid(s: object) -> bool:
        return bool(problem.margins(to_q(s)[None])[0] >= 0)

    class Certified(ob.MotionValidator):
        def checkMotion(self, s1: object, s2: object, *rest: object) -> bool:  # noqa: N802
            return problem.certify(np.stack([to_q(s1), to_q(s2)])).ok

    setup.setStateValidityChecker(valid)
    validator = Certified(si)
    si.setMotionValidator(validator)

    start, goal = state(problem.q_from), state(problem.q_to)
    setup.setStartAndGoalStates(start, goal)
    planner = {"rrtstar": og.RRTstar, "rrtconnect": og.RRTConnect, "informed": og.InformedRRTstar}
    algorithm = planner[name](si)
    algorithm.setRange(RANGE_S)
    setup.setPlanner(algorithm)
    objective = ob.PathLengthOptimizationObjective(si)
    setup.setOptimizationObjective(objective)
    budget = problem.time_left()
    if budget <= 0:
        return None
    objective.setCostThreshold(ob.Cost(float("inf")))  # the first path satisfies: stop there
    setup.solve(budget)
    improve = min(problem.config.rrt_improve_s, problem.time_left())
    if setup.haveExactSolutionPath() and name != "rrtconnect" and improve > 0:
        objective.setCostThreshold(ob.Cost(0.0))  # then the tree grows on, for shorter paths
        setup.solve(improve)
    if not setup.haveExactSolutionPath():
        return None
    path = setup.getSolutionPath()
    q = np.array([to_q(path.getState(i)) for i in range(path.getStateCount())])
    q[0], q[-1] = problem.q_from, problem.q_to
    return q


def trolley_hook_space(ob: object, crane: object) -> object:
    """OMPL's R² of (trolley radius, hook depth), bounded by the crane's ranges."""
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    for i, (lo, hi) in enumerate((crane.trolley_range, crane.hook_range)):
        bounds.setLow(i, float(lo))
        bounds.setHigh(i, float(hi))
    space.setBounds(bounds)
    return space


def _circle_space(ob: object, problem: LegProblem) -> tuple[object, object, object]:
    """SO(2) x R², weighted so that distance is travel time at top speed."""
    crane = problem.crane
    space = ob.CompoundStateSpace()
    space.addSubspace(ob.SO2StateSpace(), 1.0 / crane.max_speed[0])
    space.addSubspace(trolley_hook_space(ob, crane), 1.0 / max(crane.max_speed[1:]))

    def to_q(s: object) -> np.ndarray:
        return np.array([s[0].value, s[1][0], s[1][1]])

    def state(q: np.ndarray) -> object:
        s = space.allocState()
        s[0].value = float((q[0] + np.pi) % (2 * np.pi) - np.pi)
        s[1][0], s[1][1] = float(q[1]), float(q[2])
        return s

    return space, to_q, state


def _real_space(ob: object, problem: LegProblem) -> tuple[object, object, object]:
    """R³ with the slew unrolled explicitly: one full turn either way of the start, scaled to
    metres at top speed (u = φ v_trolley / ω), the goal the short way round from the start."""
    crane = problem.crane
    scale = max(crane.max_speed[1], crane.max_speed[2]) / crane.max_speed[0]
    phi0 = float(problem.q_from[0])
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i, (lo, hi) in enumerate(
        ((phi0 - 2 * np.pi, phi0 + 2 * np.pi), crane.trolley_range, crane.hook_range)
    ):
        scale_i = scale if i == 0 else 1.0
        bounds.setLow(i, float(lo) * scale_i)
        bounds.setHigh(i, float(hi) * scale_i)
    space.setBounds(bounds)

    def to_q(s: object) -> np.ndarray:
        return np.array([s[0] / scale, s[1], s[2]])

    def state(q: np.ndarray) -> object:
        phi = phi0 + float((q[0] - phi0 + np.pi) % (2 * np.pi) - np.pi)
        s = space.allocState()
        s[0], s[1], s[2] = phi * scale, float(q[1]), float(q[2])
        return s

    return space, to_q, state
