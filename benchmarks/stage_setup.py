"""A stage's set-up on a cold start: what a first ``liftpath train`` compiles before it trains.

Measured: C1's training lanes as the runner builds them (``stage_lanes``: random lifts, their
safety check, the parked crane's ways, each lane's first observations), then the first chunk's
moved starts of each lane (``along_the_way``: part-way and close starts, their first
observations). Nearly all of it is JAX tracing and XLA compilation: each copy of the clearance
engine in a program costs seconds. Every run is a fresh process without the persistent
compilation cache; the median of ``--repeats``. ``--against DIR`` times another checkout's
``src`` the same way, run by run alternately, for a ratio on the same machine.

Run: python benchmarks/stage_setup.py [--repeats 3] [--against DIR] [--no-record]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from record import machine, record

SRC = Path(__file__).resolve().parent.parent / "src"


def child() -> None:
    """One cold set-up in this process; prints its timings as JSON."""
    t0 = time.perf_counter()
    import jax

    from liftpath.learn.lanes import stage_lanes
    from liftpath.learn.starts import along_the_way

    t1 = time.perf_counter()
    lanes, pools = stage_lanes(None, "c1", 256, 0, False, 0.0)
    t2 = time.perf_counter()
    for lane, params in zip(lanes.lanes, pools.lanes, strict=True):
        moved = along_the_way(lane.env, params, 0.5, jax.random.PRNGKey(3), 0.25)
        jax.block_until_ready(moved.tasks.start_obs)
    t3 = time.perf_counter()
    print(json.dumps({"import": t1 - t0, "lanes": t2 - t1, "starts": t3 - t2}))


def timed(src: Path) -> dict:
    environment = os.environ | {"PYTHONPATH": str(src), "JAX_NUM_CPU_DEVICES": "2"}
    out = subprocess.run(
        [sys.executable, __file__, "--child"],
        env=environment,
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def row(name: str, runs: list[dict]) -> str:
    lanes = statistics.median(r["lanes"] for r in runs)
    starts = statistics.median(r["starts"] for r in runs)
    total = statistics.median(r["lanes"] + r["starts"] for r in runs)
    spread = ", ".join(f"{r['lanes'] + r['starts']:.1f}" for r in runs)
    return f"| {name} | {len(runs)} | {lanes:.1f} | {starts:.1f} | {total:.1f} | {spread} |"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--child", action="store_true")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--against", type=Path)
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args()
    if args.child:
        return child()
    sources = {"this checkout": SRC}
    if args.against:
        sources[f"`{args.against.name}`"] = args.against.resolve() / "src"
    runs: dict[str, list[dict]] = {name: [] for name in sources}
    for _ in range(args.repeats):
        for name, src in sources.items():
            runs[name].append(timed(src))
            print(f"{name}: {runs[name][-1]}", flush=True)
    lines = [
        "| code | runs | lanes s | moved starts s | set-up s (median) | each run s |",
        "|---|---:|---:|---:|---:|---:|",
        *(row(name, r) for name, r in runs.items()),
    ]
    print(machine())
    print("\n".join(lines))
    if not args.no_record:
        record("Stage set-up", lines)


if __name__ == "__main__":
    main()
