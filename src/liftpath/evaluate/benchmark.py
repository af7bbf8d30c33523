"""The planner benchmark: every method on the same lifts, one table.

Tasks: the first is the site's current lifts, planned together (in the case study module 9578
with TC1 and 30330 with TC2 at the same time); the others are single lifts of modules drawn at
random (seeded) from the site's remaining modules, taking the cranes in turn, the other crane
standing at its start. The ``joint`` method plans two lifts at once, so it runs on the first task
only. Every method gets the same budget per lift; a task that is not planned
within it counts as a failure, and so does a plan whose clearance timeline breaks a rule.

Columns (means over the successful tasks): success rate; planning time (median, 95th percentile,
all tasks); lift time (per crane, start to release), its ratio to the time-optimal lower bound
(``lower_bound_time``, which ignores obstacles and corridors), the median ratio to the corridor
bound (``corridor_bound_time``: the same with the vertical approaches through the corridors, still
no obstacles) and the ratio to the best known time of the same lift (the least any method of the
run found); hook path length; energy; least external and
internal clearance from the clearance engine's timeline; smoothness (mean change of the commands
per second).
"""

from __future__ import annotations

import json
import statistics
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from liftpath.errors import LiftpathError
from liftpath.files import atomic_write


def benchmark_tasks(site: object, n: int, seed: int) -> list[tuple[str, ...]]:
    """n tasks: the current lifts together, then random single lifts."""
    if n < 1:
        raise LiftpathError(f"--lifts: must be at least 1, got {n}")
    tasks = [tuple(site.current_lifts)] if site.current_lifts else []
    rng = np.random.default_rng(seed)
    by_crane = [
        [m.id for m in site.modules if m.crane == c.id and m.id not in site.current_lifts]
        for c in site.cranes
    ]
    turn = 0
    while len(tasks) < n and any(by_crane):
        pool = by_crane[turn % len(by_crane)]
        turn += 1
        if pool:
            tasks.append((pool.pop(int(rng.integers(len(pool)))),))
    return tasks[:n]


@dataclass
class Row:
    method: str
    label: str
    runs: list[dict]


def _percentile(values: list[float], p: float) -> float:
    return float(np.percentile(values, p)) if values else float("nan")


def _lifts(row: Row) -> list[dict]:
    """The per-crane metrics of the row's successful tasks."""
    return [c for r in row.runs if r["ok"] for c in r["metrics"]["cranes"].values()]


def best_known(rows: list[Row]) -> dict[str, dict]:
    """Per module lifted: the least lift time any method found, and which."""
    best: dict[str, dict] = {}
    for row in rows:
        for c in _lifts(row):
            if c["completed"] and c["lift_time_s"] < best.get(c["module"], {}).get(
                "lift_time_s", 1e18
            ):
                best[c["module"]] = {"lift_time_s": c["lift_time_s"], "method": row.method}
    return best


def summarise(row: Row, best: dict[str, dict] | None = None) -> dict:
    """One table row as plain data (``best``: ``best_known`` of every row, for the ratio to it)."""
    ok = [r for r in row.runs if r["ok"]]
    per_crane = _lifts(row)
    best = best or {}
    times = [r["planning_time_s"] for r in row.runs]

    def mean(values: list[float | None]) -> float | None:
        values = [v for v in values if v is not None]
        return float(statistics.fmean(values)) if values else None

    def median(values: list[float | None]) -> float | None:
        values = [v for v in values if v is not None]
        return float(statistics.median(values)) if values else None

    return {
        "method": row.method,
        "label": row.label,
        "tasks": len(row.runs),
        "success_rate": len(ok) / len(row.runs) if row.runs else 0.0,
        "planning_time_median_s": statistics.median(times) if times else None,
        "planning_time_p95_s": _percentile(times, 95),
        "lift_time_s": mean([c["lift_time_s"] for c in per_crane]),
        "time_ratio": mean([c.get("time_ratio") for c in per_crane]),
        "time_ratio_median": median([c.get("time_ratio") for c in per_crane]),
        "corridor_ratio_median": median([c.get("corridor_ratio") for c in per_crane]),
        "best_known_ratio": mean(
            [
                c["lift_time_s"] / best[c["module"]]["lift_time_s"]
                for c in per_crane
                if c["module"] in best
            ]
        ),
        "path_length_m": mean([c["path_length_m"] for c in per_crane]),
        "energy_MJ": mean([c["energy_MJ"] for c in per_crane]),
        "min_external_clearance_m": min(
            (r["metrics"]["min_external_clearance_m"] for r in ok), default=None
        ),
        "min_internal_clearance_m": min(
            (
                r["metrics"]["min_internal_clearance_m"]
                for r in ok
                if r["metrics"]["min_internal_clearance_m"] is not None
            ),
            default=None,
        ),
        "smoothness_per_s": mean([c["smoothness_per_s"] for c in per_crane]),
        "failures": [f"{'+'.join(r['modules'])}: {r['reason']}" for r in row.runs if not r["ok"]],
    }


COLUMNS = [
    ("method", "label", "{}"),
    ("tasks", "tasks", "{}"),
    ("success", "success_rate", "{:.0%}"),
    ("plan time median s", "planning_time_median_s", "{:.2f}"),
    ("plan time p95 s", "planning_time_p95_s", "{:.2f}"),
    ("lift time s", "lift_time_s", "{:.1f}"),
    ("ratio to lower bound", "time_ratio", "{:.2f}"),
    ("median ratio", "time_ratio_median", "{:.2f}"),
    ("median ratio to corridor bound", "corridor_ratio_median", "{:.2f}"),
    ("ratio to best known", "best_known_ratio", "{:.2f}"),
    ("hook path m", "path_length_m", "{:.1f}"),
    ("energy MJ", "energy_MJ", "{:.2f}"),
    ("min ext. clearance m", "min_external_clearance_m", "{:.2f}"),
    ("min int. clearance m", "min_internal_clearance_m", "{:.2f}"),
    ("smoothness 1/s", "smoothness_per_s", "{:.3f}"),
]


def markdown_table(rows: list[dict]) -> list[str]:
    """The table as Markdown lines."""
    lines = [
        "| " + " | ".join(c[0] for c in COLUMNS) + " |",
        "|" + "|".join("---" for _ in COLUMNS) + "|",
    ]
    for r in rows:
        cells = [fmt.format(r[key]) if r[key] is not None else "–" for _, key, fmt in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def run_benchmark(
    site: object,
    methods: list[str],
    n_lifts: int,
    seed: int,
    budget_s: float,
    policy: str = "auto",
    log: object = print,
) -> dict:
    """Run every method on the same tasks; the result as plain data (rows and tasks)."""
    from liftpath.evaluate.run import run_method
    from liftpath.plan.lift import PlanConfig
    from liftpath.plan.methods import METHODS
    from liftpath.plan.rl import load_policy

    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise LiftpathError(f"--methods: unknown {unknown[0]!r} (one of {', '.join(METHODS)})")
    tasks = benchmark_tasks(site, n_lifts, seed)
    rows = []
    for method in methods:
        options, label = {}, method
        if method == "rl":
            try:
                spec = "bundled" if policy == "auto" else policy
                options["policy"] = load_policy(spec, len(site.cranes))
            except LiftpathError:
                if policy != "auto":
                    raise
                options["policy"] = load_policy("scripted", len(site.cranes))
            if getattr(options["policy"], "label", "rl") == "scripted":
                label = "rl slot: scripted operator (NOT RL)"
        runs = []
        for i, modules in enumerate(tasks):
            if method == "joint" and len(modules) != 2:
                continue  # the joint planner plans two cranes' lifts at once
            config = PlanConfig(budget_s=budget_s, seed=seed + i)
            result = run_method(site, modules, method, config, options)
            m = result.plan.metrics
            runs.append(
                {
                    "modules": list(modules),
                    "ok": result.ok,
                    "reason": m["reason"],
                    "planning_time_s": m["planning_time_s"],
                    "metrics": m,
                }
            )
            log(
                f"{label}: {'+'.join(modules)} {'ok' if result.ok else 'FAILED'} "
                f"({m['planning_time_s']:.1f} s){'' if result.ok else ': ' + m['reason']}"
            )
        rows.append(Row(method, label, runs))
    best = best_known(rows)
    return {
        "site": site.name,
        "seed": seed,
        "budget_s_per_lift": budget_s,
        "tasks": [list(t) for t in tasks],
        "best_known": best,
        "rows": [summarise(row, best) for row in rows],
    }


def write_benchmark(result: dict, out: Path) -> tuple[Path, Path]:
    """benchmark.json and benchmark.md in ``out``."""
    md = [
        f"# Planner benchmark: {result['site']}",
        "",
        f"seed {result['seed']}, budget {result['budget_s_per_lift']:g} s per lift, tasks: "
        + "; ".join("+".join(t) for t in result["tasks"]),
        "",
        *markdown_table(result["rows"]),
        "",
        "Best known lift times (the least any method found): "
        + "; ".join(
            f"{m} {b['lift_time_s']:.1f} s ({b['method']})"
            for m, b in result.get("best_known", {}).items()
        ),
        "",
    ]
    for r in result["rows"]:
        for f in r["failures"]:
            md.append(f"- {r['label']} failed {f}")
    json_path = atomic_write(Path(out) / "benchmark.json", json.dumps(result, indent=2) + "\n")
    md_path = atomic_write(Path(out) / "benchmark.md", "\n".join(md) + "\n")
    return json_path, md_path
