"""Planner benchmark on the case study: every method on the same lifts, recorded in BENCHMARKS.md.

    python benchmarks/planners.py [--lifts 8] [--seed 0] [--budget 5]

The ``rl`` row is the bundled policy (the plain network PPO learned, docs/training.md).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from liftpath.evaluate.benchmark import markdown_table, run_benchmark, write_benchmark
from liftpath.plan.rl import load_policy, rollout_plan
from liftpath.site.casestudy import case_study
from record import record


def rollout_ms(site: object, repeats: int = 5) -> float:
    """Median wall time [ms] of the bundled policy's dual lift rollout, after compilation."""
    policy = load_policy("bundled", len(site.cranes))
    lifts = tuple(site.current_lifts)
    return 1e3 * statistics.median(rollout_plan(site, lifts, policy)[3] for _ in range(repeats))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--lifts", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=float, default=5.0)
    parser.add_argument("--methods", default="rl,astar,rrtstar,ga,joint")
    args = parser.parse_args()
    t0 = time.perf_counter()
    load = os.getloadavg()[0]
    result = run_benchmark(
        case_study(), args.methods.split(","), args.lifts, args.seed, args.budget
    )
    wall = time.perf_counter() - t0
    rollout = rollout_ms(case_study())
    write_benchmark(result, "out/benchmark")
    table = markdown_table(result["rows"])
    print("\n".join(table))
    failures = [f"- {r['label']} failed {f}" for r in result["rows"] for f in r["failures"]]
    record(
        "Planners",
        [
            f"Case study, tasks: {'; '.join('+'.join(t) for t in result['tasks'])} (the first two "
            f"modules together, the others single lifts); budget {args.budget:g} s per lift; "
            f"seed {args.seed}; whole run {wall:.0f} s wall; load average {load:.1f} at the start "
            "(shared 2-core machine: planning times are noisy).",
            "",
            *table,
            "",
            *(failures or ["No failures."]),
            "",
            f"`--method rl` on the two current lifts at once (the bundled policy rolled out in "
            f"one jitted loop, after compilation): {rollout:.0f} ms, the median of five.",
            "",
            "Planning time excludes the one-off JIT compilation (the clearance queries; the rl "
            "row's rollout, which runs in one jitted loop) and includes the smoothing and "
            "time-optimal parameterisation of every classical plan (`plan/smooth.py`). The rl "
            "row is the bundled policy: the plain network PPO learned from scratch (25 ONNX nodes "
            "a crane; docs/training.md). Lift time runs from the crane's start to the "
            "release; the lower bound is `lower_bound_time` (each axis at its limits, no "
            "obstacles, no corridors), the corridor bound `corridor_bound_time` (the same with "
            "the lift's three vertical approaches through its corridors, still no obstacles); "
            "the best known time is the least any method of this run "
            "found for the same lift; ratios are per crane, and a crane that waits for the other "
            "counts its wait. joint runs on the two-crane task only. Min ext. clearance "
            "includes the pick-up and set-down, where the corridor "
            "exemption lets the module touch the truck deck and come within centimetres of its "
            "neighbours; in travel the planners keep the 0.6 m rule (their plans' metrics give "
            "the certified travel minimum per lift).",
        ],
    )


if __name__ == "__main__":
    main()
