"""The whole curriculum, end to end: `liftpath train --stage all --config configs/default.yaml`.

Times the command (compilation, task pools, evaluations, checkpoints and plots included), reads
each stage's summary and writes the ``## Training`` section of BENCHMARKS.md. With ``--bundle``
the final policies are copied into the package (``src/liftpath/policies/``).
Run: python benchmarks/train_curriculum.py [--config FILE] [--out DIR] [--bundle]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from record import record

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--config", default="configs/default.yaml")
    parser.add_argument("--out", default="runs/benchmark")
    parser.add_argument("--bundle", action="store_true")
    args = parser.parse_args()
    out = ROOT / args.out
    shutil.rmtree(out, ignore_errors=True)
    liftpath = Path(sys.executable).parent / "liftpath"
    command = [str(liftpath), "train", "--stage", "all", "--config", args.config, "-o", str(out)]
    t0 = time.perf_counter()
    subprocess.run(command, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    load = os.getloadavg()[0]
    lines = [
        f"`{' '.join(['liftpath', *command[1:-2]])}`: **{wall / 60:.1f} min** wall time end to "
        f"end (process start, task pools, compilation, training, held-out checks, checkpoints, "
        f"plots); load average {load:.1f} at the end (the 2 cores are shared).",
        "",
        "| stage | passed | wall s (training, compiling) | env steps | steps/s (in updates) "
        "| held-out success | collision | least external m | least internal m | lift time s "
        "| / bound |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for stage in ("c1", "c2", "c3"):
        path = out / stage / "summary.json"
        if not path.exists():
            continue
        s = json.loads(path.read_text())
        h = s["held_out"]

        def num(x, digits=2):
            return "-" if x is None else f"{x:.{digits}f}"

        lines.append(
            f"| {stage.upper()} | {'yes' if s['passed'] else 'no'} | {s['wall_s']:.0f} "
            f"({s['train_s']:.0f}, {s['compile_s']:.0f}) | {s['env_steps']:,} "
            f"| {s['steps_per_second']:,.0f} ({s['train_steps_per_second']:,.0f}) "
            f"| {h['success_rate']:.1%} "
            f"| {h['collision_rate']:.1%} | {num(h['min_external_clearance_m'])} "
            f"| {num(h['min_internal_clearance_m'])} | {num(h['mean_lift_time_s'], 1)} "
            f"| {num(h['lift_time_ratio'])} |"
        )
        print(lines[-1], flush=True)
    lines += [
        "",
        f"Held out: {h['episodes']} random lifts per stage from another seed than the training "
        "lifts. Stage wall time counts its task pools, compilation, training and checks; the "
        "total also counts process start.",
    ]
    record("Training", lines)
    if args.bundle:
        target = ROOT / "src" / "liftpath" / "policies"
        target.mkdir(exist_ok=True)
        for name in ("policy.npz", "policy.json"):
            shutil.copy(out / "policy" / name, target / name)
        print(f"bundled {out / 'policy'} -> {target}")


if __name__ == "__main__":
    main()
