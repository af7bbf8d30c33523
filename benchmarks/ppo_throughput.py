"""PPO training throughput: liftpath's jitted PPO (C1 and C3) beside Stable-Baselines3's.

liftpath: the command a user runs, ``liftpath train --stage S --max-env-steps N``, with the plain
network from scratch and PPO's throughput settings (``THROUGHPUT``: the batch and minibatches of
``configs/residual.yaml``; the default curriculum takes 8x the gradient steps per sample for
learning's sake), each run in a process of its own. Its ``summary.json`` gives env steps per second
inside the update calls (``train_s``) and end to end (``wall_s``: task pools, compilation, held-out
checks, checkpoints and plots included). C1 runs twice with one compilation-cache folder, empty at
first (a first run, then one that finds its compiled programs on disk); C3, and both stages on one
device (``JAX_NUM_CPU_DEVICES=1``: no data parallelism, XLA splitting each kernel over the cores),
run without the cache. Stable-Baselines3: its PPO (PyTorch, CPU) on liftpath's Gymnasium environment
``liftpath/TowerCrane-v0`` in C1 (``sb3_reference.py``), with the same network sizes, rollout length
and epochs, for a fixed number of env steps; only ``model.learn`` is timed.

Needs the ``compare`` extra for the Stable-Baselines3 row:
    pip install -c constraints.txt -e '.[compare]'
Run: python benchmarks/ppo_throughput.py [--steps 3000000] [--sb3-steps 8192] [--no-record]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from liftpath.learn.config import config_from_dict
from record import record

THROUGHPUT = {"ppo": {"num_envs": 4096, "num_steps": 16, "update_epochs": 2, "num_minibatches": 4}}
"""the plain network with PPO's throughput settings: 65,536 steps an update, 8 gradient steps"""
PLAIN = config_from_dict(THROUGHPUT)
RUNS = (  # (row name, stage, environment, cache)
    ("C1, first run", "c1", {}, "cache"),
    ("C1, cached", "c1", {}, "cache"),
    ("C3", "c3", {}, "off"),
    ("C1, one device", "c1", {"JAX_NUM_CPU_DEVICES": "1"}, "off"),
    ("C3, one device", "c3", {"JAX_NUM_CPU_DEVICES": "1"}, "off"),
)


def cli_runs(env_steps: int) -> dict[str, dict]:
    """``liftpath train --stage S --max-env-steps N`` with the plain network, each of ``RUNS``
    in its own process: each run's ``summary.json``."""
    out = {}
    with tempfile.TemporaryDirectory() as folder:
        config = Path(folder) / "throughput.json"
        config.write_text(json.dumps(THROUGHPUT))
        for i, (name, stage, env, cache) in enumerate(RUNS):
            cached = str(Path(folder) / "cache") if cache == "cache" else "off"
            run = Path(folder) / f"run{i}"
            command = [sys.executable, "-m", "liftpath", "train", "--stage", stage]
            command += ["--max-env-steps", str(env_steps), "--config", str(config), "-o", str(run)]
            environment = os.environ | env | {"LIFTPATH_COMPILATION_CACHE": cached}
            subprocess.run(command, env=environment, check=True, capture_output=True)
            out[name] = json.loads((run / stage / "summary.json").read_text())
            print(f"{name}: {out[name]['train_steps_per_second']:,.0f} steps/s", flush=True)
    return out


def sb3_row(env_steps: int, ppo: object) -> dict | None:
    """Stable-Baselines3 with liftpath's network and rollout shape; None if not installed."""
    from sb3_reference import sb3_ppo_steps_per_second

    num_envs = 8
    minibatch = num_envs * ppo.num_steps // ppo.num_minibatches
    try:
        return sb3_ppo_steps_per_second(
            env_steps, num_envs, ppo.num_steps, ppo.hidden, ppo.update_epochs, minibatch
        )
    except ImportError as e:
        print(f"Stable-Baselines3 row skipped: {e}")
        return None


def table(rows: dict, sb3: dict | None, ppo: object) -> list[str]:
    base = sb3["steps_per_second"] if sb3 else None
    lines = [
        "| learner | stage | devices | env steps | update calls: steps/s | end to end: steps/s "
        "| wall s (compile, checks) | x Stable-Baselines3 (update calls) "
        "| held-out success / collisions at the end |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, s in rows.items():
        ratio = f"{s['train_steps_per_second'] / base:,.0f}x" if base else "-"
        held = s["held_out"]
        lines.append(
            f"| liftpath PPO | {name} | {s['devices']} | {s['env_steps']:,} "
            f"| {s['train_steps_per_second']:,.0f} | {s['steps_per_second']:,.0f} "
            f"| {s['wall_s']:.1f} ({s['compile_s']:.1f}, {s['eval_s']:.1f}) | {ratio} "
            f"| {held['success_rate']:.1%} / {held['collision_rate']:.1%} |"
        )
    if sb3:
        lines.append(
            f"| Stable-Baselines3 {sb3['sb3_version']} PPO (torch {sb3['torch_version']}) | C1 "
            f"| - | {sb3['env_steps']:,} | {sb3['steps_per_second']:,.0f} | - "
            f"| {sb3['wall_s']:.1f} | 1x | - |"
        )
    lines += [
        "",
        f"Both learners: actor and critic tanh MLPs {list(ppo.hidden)}, {ppo.num_steps} steps "
        f"per environment per rollout, {ppo.update_epochs} epochs. liftpath: "
        f"{ppo.num_envs:,} environments, {ppo.num_minibatches} minibatches, the default "
        "curriculum's stage (the plain network from scratch) with these throughput settings "
        "(`liftpath train --stage S --max-env-steps N`; the default curriculum takes 4 epochs "
        "of 16 minibatches of 2,048 x 32 steps), each run a process of its own: C1 "
        "twice with one compilation-cache folder, empty at first, the other rows without the "
        "cache; devices: how many the environments were split over (one a core, or "
        "`JAX_NUM_CPU_DEVICES=1`); update calls = env steps / `train_s`, end to end = env "
        "steps / `wall_s` (task pools, "
        "compilation, held-out checks, checkpoints, plots). Stable-Baselines3: 8 environments in "
        f"a DummyVecEnv, minibatches of {8 * ppo.num_steps // ppo.num_minibatches}, only "
        "`model.learn` timed (environments built and compiled before).",
    ]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3_000_000, help="env steps per stage")
    parser.add_argument("--sb3-steps", type=int, default=8192)
    parser.add_argument("--no-record", action="store_true", help="do not write BENCHMARKS.md")
    a = parser.parse_args()
    ppo = PLAIN.ppo
    rows = cli_runs(a.steps)
    sb3 = sb3_row(a.sb3_steps, ppo)
    lines = table(rows, sb3, ppo)
    print("\n".join(lines))
    print(json.dumps({"liftpath": rows, "sb3": sb3}, indent=2, default=str))
    if not a.no_record:
        load = os.getloadavg()[0]
        record("Training throughput", [*lines, "", f"Load average at the end: {load:.2f}."])


if __name__ == "__main__":
    main()
