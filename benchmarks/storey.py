"""The whole storey: `liftpath plan-storey` on the case study's storey 7 (20 modules, 10 a crane).

Runs the command itself (planning, the final clearance timeline and the plan file; the
clearance queries' one-off compilation is outside its planning time) and records the makespan,
its lower bound, each crane's busy, waiting and idle time, the least clearances and the planning
time in BENCHMARKS.md.

Run: python benchmarks/storey.py [--method astar] [--budget 20] [--no-record]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from record import record


def _median_ratio(m: dict, bound: str = "lower_bound_s") -> float:
    ratios = [(x["release_s"] - x["start_s"]) / x[bound] for x in m["sequence"]]
    return sorted(ratios)[len(ratios) // 2]


def _waiting_share(m: dict) -> float:
    cranes = m["cranes"].values()
    return sum(c["waiting_s"] for c in cranes) / sum(c["busy_s"] + c["waiting_s"] for c in cranes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", default="astar")
    parser.add_argument("--budget", type=float, default=20.0)
    parser.add_argument("--no-record", action="store_true", help="do not write BENCHMARKS.md")
    a = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "storey.plan.json"
        command = [sys.executable, "-m", "liftpath", "plan-storey", "--storey", "7"]
        command += ["--method", a.method, "--budget", str(a.budget), "-o", str(out)]
        t0 = time.perf_counter()
        run = subprocess.run(command, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if run.returncode != 0:
            sys.exit(f"plan-storey failed: {run.stdout.strip()} {run.stderr.strip()[-400:]}")
        m = json.loads(out.read_text())["metrics"]
    lines = [
        f"Case study, storey 7: {m['modules']} modules, `--method {a.method}`, budget "
        f"{a.budget:g} s a lift (a ceiling), seed 0.",
        "",
        "| crane | lifts | busy s | waiting s | idle s | lower bound s | corridor bound s |",
        "|---|---:|---:|---:|---:|---:|---:|",
        *(
            f"| {crane} | {c['lifts']} | {c['busy_s']:.1f} | {c['waiting_s']:.1f} "
            f"| {c['idle_s']:.1f} | {c['lower_bound_s']:.1f} | {c['corridor_bound_s']:.1f} |"
            for crane, c in m["cranes"].items()
        ),
        "",
        f"Makespan {m['makespan_s']:.1f} s, {m['makespan_ratio']:.2f}x its lower bound of "
        f"{m['makespan_lower_bound_s']:.1f} s (per crane the sum of its lifts' lower bounds, the "
        f"larger of the two). Violations: {m['violations']}; least external clearance "
        f"{m['min_external_clearance_m']:.2f} m (set-downs included, where the corridor exemption "
        f"lets a module touch its neighbours), least internal {m['min_internal_clearance_m']:.2f} "
        f"m. Planning time {m['planning_time_s']:.1f} s (every lift, its waits and the final "
        f"clearance timeline); the command's wall time {wall:.1f} s (start-up and compilation "
        "included).",
        "",
        f"Each lift (setting off to its set-down) took {_median_ratio(m):.2f}x its own lower bound "
        "(the median of the 20). That bound has each axis at its limits in parallel with no "
        "obstacles: it lets the hook slew over the building while it rises out of the truck bay "
        "and sinks into the storey, where a module must in fact rise vertically out of its "
        "corridor, clear the storey's set modules and the building's edge before it slews over "
        "them, and come down vertically beside its neighbours; and it lets TC1 slew the short "
        "way over the core, which its loads go round. The corridor bound "
        "(`timing.corridor_bound_time`) counts each cycle's four vertical approaches (the empty "
        "hook out of the last set-down and down onto the module, the module off the truck and "
        "into its place), still with no obstacles: the makespan is "
        f"{m['makespan_corridor_ratio']:.2f}x its {m['makespan_corridor_bound_s']:.1f} s, each "
        f"lift {_median_ratio(m, 'corridor_bound_s'):.2f}x its own (the median). The makespan "
        "target of 1.3x the lower bound is not met; waits for the other crane are "
        f"{_waiting_share(m):.0%} of the cranes' time.",
    ]
    print("\n".join(lines))
    if not a.no_record:
        record("The whole storey", lines)


if __name__ == "__main__":
    main()
