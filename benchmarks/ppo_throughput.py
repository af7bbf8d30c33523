"""PPO training throughput: liftpath's jitted PPO (C1 and C3) beside Stable-Baselines3's.

liftpath: the curriculum runner itself (``liftpath train --stage S --max-env-steps N``, the
default config with the plain network, ``residual: false``, from scratch), one stage at a time
in a temporary run folder, in a process with no compilation cache on disk (a first run); its
``summary.json`` gives env steps per second inside the update calls (``train_s``) and end to end
(``wall_s``: task pools, compilation, held-out checks, checkpoints and plots included).
Stable-Baselines3: its PPO (PyTorch, CPU) on liftpath's Gymnasium environment
``liftpath/TowerCrane-v0`` in C1 (``sb3_reference.py``), with the same network sizes, rollout
length and epochs, for a fixed number of env steps; only ``model.learn`` is timed.
Then the command a user runs, ``liftpath train --stage c1 --max-env-steps N`` (plain network),
twice in a row with an empty compilation-cache folder: a first run, and a second that finds its
compiled programs on disk.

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

from liftpath.learn.config import config_from_dict, with_step_budget
from liftpath.learn.runner import Curriculum
from record import record

PLAIN = config_from_dict({"ppo": {"residual": False}})


def liftpath_stage(stage: str, env_steps: int) -> dict:
    """One stage of the default curriculum, plain network, from scratch, ``env_steps`` long."""
    config = with_step_budget(PLAIN, env_steps)
    with tempfile.TemporaryDirectory() as folder:
        return Curriculum(config, folder, [stage]).run()[stage]


def cli_runs(env_steps: int, runs: int = 2) -> list[dict]:
    """``liftpath train --stage c1`` with the plain network, ``runs`` times with one compilation
    cache folder, empty at first; each run's ``summary.json``."""
    out = []
    with tempfile.TemporaryDirectory() as folder:
        config = Path(folder) / "plain.yaml"
        config.write_text("ppo: {residual: false}\n")
        env = os.environ | {"LIFTPATH_COMPILATION_CACHE": str(Path(folder) / "cache")}
        for i in range(runs):
            run = Path(folder) / f"run{i}"
            command = [sys.executable, "-m", "liftpath", "train", "--stage", "c1"]
            command += ["--max-env-steps", str(env_steps), "--config", str(config), "-o", str(run)]
            subprocess.run(command, env=env, check=True, capture_output=True)
            out.append(json.loads((run / "c1" / "summary.json").read_text()))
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
        "| learner | stage | env steps | update calls: steps/s | end to end: steps/s "
        "| wall s (compile, checks) | x Stable-Baselines3 (update calls) "
        "| held-out success / collisions at the end |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, s in rows.items():
        ratio = f"{s['train_steps_per_second'] / base:,.0f}x" if base else "-"
        held = s["held_out"]
        lines.append(
            f"| liftpath PPO | {name} | {s['env_steps']:,} "
            f"| {s['train_steps_per_second']:,.0f} | {s['steps_per_second']:,.0f} "
            f"| {s['wall_s']:.1f} ({s['compile_s']:.1f}, {s['eval_s']:.1f}) | {ratio} "
            f"| {held['success_rate']:.1%} / {held['collision_rate']:.1%} |"
        )
    if sb3:
        lines.append(
            f"| Stable-Baselines3 {sb3['sb3_version']} PPO (torch {sb3['torch_version']}) | C1 "
            f"| {sb3['env_steps']:,} | {sb3['steps_per_second']:,.0f} | - "
            f"| {sb3['wall_s']:.1f} | 1x | - |"
        )
    lines += [
        "",
        f"Both learners: actor and critic tanh MLPs {list(ppo.hidden)}, {ppo.num_steps} steps "
        f"per environment per rollout, {ppo.update_epochs} epochs. liftpath: "
        f"{ppo.num_envs:,} environments, {ppo.num_minibatches} minibatches, the default "
        "curriculum's stage with the plain network from scratch (`liftpath train --stage S "
        "--max-env-steps N` with `ppo: {residual: false}`): C1 and C3 in this process with no "
        "compilation cache, then the command itself twice with one cache folder, empty at first; "
        "update calls = env steps / `train_s`, end to end = env steps / `wall_s` (task pools, "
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
    rows = {stage.upper(): liftpath_stage(stage, a.steps) for stage in ("c1", "c3")}
    first, second = cli_runs(a.steps)
    rows |= {"C1, `liftpath train`, first run": first, "C1, `liftpath train`, cached": second}
    sb3 = sb3_row(a.sb3_steps, ppo)
    lines = table(rows, sb3, ppo)
    print("\n".join(lines))
    print(json.dumps({"liftpath": rows, "sb3": sb3}, indent=2, default=str))
    if not a.no_record:
        load = os.getloadavg()[0]
        record("Training throughput", [*lines, "", f"Load average at the end: {load:.2f}."])


if __name__ == "__main__":
    main()
