"""Knowledge transfer measured: C2 and C3 trained with and without BC + GAIL, over several seeds.

For each network (``residual``: a residual on the scripted operator, ``configs/residual.yaml``;
``plain``: ``residual: false``, the default's network) the benchmark

1. trains C1 once (seed 0) with that network's transfer config (``configs/imitation.yaml``,
   ``configs/imitation-plain.yaml``; the plain network's C1 starts from scripted demonstrations)
   and records C1 demonstrations from the trained C1 policy;
2. per seed, trains C2 from that C1 policy twice: without imitation, and with BC + GAIL from the
   C1 demonstrations (``demos: [c1, c1]``);
3. per seed, records C2 demonstrations from the seed's C2 policy trained without imitation and
   trains C3 from that same policy twice: without imitation, and with crane 1's C1 and crane 2's
   C2 demonstrations (``demos: [c1, c2]``). Both arms of a stage start from the same weights.

It writes one learning-curve PNG per stage (held-out success rate against environment steps,
the mean over seeds and the range between the lowest and the highest) and a table of the
environment steps and wall time each run took to meet the stage's success criterion, into the
``## Imitation`` section of BENCHMARKS.md.

Run: python benchmarks/imitation.py [--networks residual,plain] [--seeds 3] [--budget 2000000]
     [--c1-budget 2000000] [--eval-episodes 128] [--updates-per-chunk 5] [--out runs/imitation]
     [--reuse NETWORKS] (read those networks' runs from OUT/results.json, measured earlier with
     the same flags)
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import time
from pathlib import Path

import numpy as np
import yaml

from liftpath.learn.config import DEFAULT_STAGES, config_from_dict
from liftpath.learn.demos import save_demos
from liftpath.learn.runner import Curriculum
from liftpath.policy import checkpoint
from liftpath.policy.io import load_policy
from record import BENCHMARKS_MD, record

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = {"residual": "configs/imitation.yaml", "plain": "configs/imitation-plain.yaml"}
ARMS = ("without", "with")
CURVE_KEYS = ("env_steps", "success", "collision")
CRITERIA = {s: (DEFAULT_STAGES[s].success, DEFAULT_STAGES[s].max_collision) for s in ("c2", "c3")}
"""per stage: success at least, collisions at most (the curriculum's own criteria)"""


def stage_config(base: dict, stage: str, seed: int, arm: str, demos: list[str] | None) -> object:
    """The curriculum config of one run: ``base`` with the seed and the stage's demos (none
    without imitation)."""
    data = copy.deepcopy(base)
    data["seed"] = seed
    stage_data = data["stages"][stage]
    stage_data.pop("demos", None)
    if arm == "with" and demos:
        stage_data["demos"] = demos
    return config_from_dict(data)


def run_stage(config: object, folder: Path, stage: str, init: tuple | None) -> dict:
    """Train one stage; its summary and its held-out checks (env steps, success and collision
    rates), the first of them of the policy it starts from (after BC pre-training where there
    is one: that uses no env steps)."""
    summary = Curriculum(config, folder, [stage], init).run()[stage]
    _, arrays = checkpoint.read(folder / "checkpoint.npz")
    extra = checkpoint.extras(arrays)
    summary["curve"] = {k: extra[f"evals/{k}"].tolist() for k in CURVE_KEYS}
    print(
        f"  {stage} {folder.name}: passed={summary['passed']} steps={summary['env_steps']:,} "
        f"wall={summary['wall_s']:.0f}s held-out success "
        f"{summary['held_out']['success_rate']:.1%}",
        flush=True,
    )
    return summary


def record_demos(config: object, stage: str, policy_folder: Path, path: Path) -> Path:
    """Record a stage's demonstrations from a trained policy, as the runner does."""
    from liftpath.learn.evaluate import network_policy
    from liftpath.learn.record import rollout_demos

    index = ("c1", "c2", "c3").index(stage)
    env, params = Curriculum(config, policy_folder, [stage])._env(
        stage, config.demo_seed + index, config.demo_episodes
    )
    nets, stats, _ = load_policy(policy_folder)
    meta = {"site": "casestudy", "stage": stage, "source": "policy", "source_detail": "benchmark"}
    demos = rollout_demos(
        env, params, network_policy, (nets, stats), config.demo_episodes, meta,
        config.demo_noise, config.demo_seed + index,
    )  # fmt: skip
    c = demos.meta["counts"]
    print(f"  {path}: {c['episodes']} successful episodes, {c['rows']:,} rows", flush=True)
    return save_demos(path, demos)


def base_config(network: str, args: argparse.Namespace) -> dict:
    data = yaml.safe_load((ROOT / CONFIGS[network]).read_text())
    data["eval_episodes"] = args.eval_episodes
    data["updates_per_chunk"] = args.updates_per_chunk
    data["checkpoint_every"] = 1000
    if args.demo_episodes is not None:
        data["demo_episodes"] = args.demo_episodes
    data["stages"]["c1"]["max_env_steps"] = args.c1_budget
    for stage in ("c2", "c3"):  # each run ends on the criterion, or trains the whole budget
        data["stages"][stage]["max_env_steps"] = args.budget
        data["stages"][stage]["min_env_steps"] = args.budget if args.train_full else 0
    return data


def policy_of(folder: Path) -> tuple:
    nets, stats, _ = load_policy(folder / "policy")
    return nets, stats


def measure_network(network: str, args: argparse.Namespace, out: Path) -> dict:
    """Every run of one network: {stage: {arm: [summary per seed]}}."""
    base = base_config(network, args)
    print(f"{network}: C1 (seed 0)", flush=True)
    c1 = out / network / "c1"
    c1_summary = run_stage(stage_config(base, "c1", 0, "with", base["stages"]["c1"].get("demos")),
                           c1, "c1", None)  # fmt: skip
    config = stage_config(base, "c2", 0, "with", None)
    c1_demos = record_demos(config, "c1", c1 / "policy", out / network / "c1_demos.npz")
    results = {"c1": c1_summary, "c2": {a: [] for a in ARMS}, "c3": {a: [] for a in ARMS}}
    for seed in range(args.seeds):
        for arm in ARMS:
            folder = out / network / f"c2-{arm}-seed{seed}"
            cfg = stage_config(base, "c2", seed, arm, [str(c1_demos)] * 2)
            results["c2"][arm].append(run_stage(cfg, folder, "c2", policy_of(c1)))
        c2_base = out / network / f"c2-without-seed{seed}"
        c2_demos = record_demos(
            config, "c2", c2_base / "policy", out / network / f"c2_demos_seed{seed}.npz"
        )
        for arm in ARMS:
            folder = out / network / f"c3-{arm}-seed{seed}"
            cfg = stage_config(base, "c3", seed, arm, [str(c1_demos), str(c2_demos)])
            results["c3"][arm].append(run_stage(cfg, folder, "c3", policy_of(c2_base)))
    return results


def curves_png(path: Path, stage: str, results: dict, criterion: float) -> Path:
    """Held-out success rate vs env steps: mean over seeds and the range, per network and arm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    networks = list(results)
    fig, axes = plt.subplots(
        1, len(networks), figsize=(6 * len(networks), 4), squeeze=False, constrained_layout=True
    )
    for ax, network in zip(axes[0], networks, strict=True):
        for arm, colour in zip(ARMS, ("tab:grey", "tab:blue"), strict=True):
            runs = results[network][stage][arm]
            steps = sorted({s for r in runs for s in r["curve"]["env_steps"]})
            if not steps:
                continue
            grid = np.array([_carried(r["curve"], steps) for r in runs])  # (seeds, points)
            label = "PPO" if arm == "without" else "PPO + BC + GAIL"
            ax.plot(steps, grid.mean(0), color=colour, label=f"{label} (mean of {len(runs)})")
            ax.fill_between(steps, grid.min(0), grid.max(0), color=colour, alpha=0.2)
        ax.axhline(criterion, color="k", ls=":", lw=1, label=f"criterion {criterion:.0%}")
        ax.set_title(f"{stage.upper()}, {network} network")
        ax.set_xlabel("environment steps")
        ax.set_ylabel("held-out success rate")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _carried(curve: dict, steps: list[int]) -> np.ndarray:
    """A run's success at each of ``steps``: the last check at or before it (a stage that met
    its criterion keeps its last figure)."""
    xs, ys = np.asarray(curve["env_steps"]), np.asarray(curve["success"])
    idx = np.searchsorted(xs, steps, side="right") - 1
    return np.where(idx >= 0, ys[np.clip(idx, 0, len(ys) - 1)], np.nan)


def first_met(curve: dict, stage: str) -> int | None:
    """Env steps of the first held-out check that met the stage's criterion (None: none did)."""
    success, collision = CRITERIA[stage]
    for steps, s, c in zip(*(curve[k] for k in CURVE_KEYS), strict=True):
        if s >= success and c <= collision:
            return int(steps)
    return None


def _median_of(values: list, of: int) -> str:
    """The median of the runs that got there, and how many did not."""
    if not values:
        return f"none of {of}"
    median = f"{statistics.median(values):,.0f}"
    return median if len(values) == of else f"{median} ({of - len(values)} of {of} never)"


def table(results: dict) -> list[str]:
    lines = [
        "| network | stage | training | criterion met | first check meeting it, env steps "
        "(median) | env steps to the stage's end (median) | wall s to the stage's end (median) "
        "| held-out success at the start (mean) | last check: success / collisions (mean) "
        "| handed on: success / collisions (mean) |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for network, by_stage in results.items():
        for stage in ("c2", "c3"):
            for arm in ARMS:
                runs = by_stage[stage][arm]
                met = [r for r in runs if r["passed"]]
                first = [f for r in runs if (f := first_met(r["curve"], stage)) is not None]
                steps = _median_of([r["env_steps"] for r in met], len(runs))
                wall = _median_of([r["wall_s"] for r in met], len(runs))
                final = statistics.mean(r["held_out"]["success_rate"] for r in runs)
                collisions = statistics.mean(r["held_out"]["collision_rate"] for r in runs)
                start = statistics.mean(r["curve"]["success"][0] for r in runs)
                last = [statistics.mean(r["curve"][k][-1] for r in runs) for k in CURVE_KEYS[1:]]
                name = "PPO" if arm == "without" else "PPO + BC + GAIL"
                lines.append(
                    f"| {network} | {stage.upper()} | {name} | {len(met)}/{len(runs)} "
                    f"| {_median_of(first, len(runs))} | {steps} | {wall} | {start:.1%} "
                    f"| {last[0]:.1%} / {last[1]:.1%} | {final:.1%} / {collisions:.1%} |"
                )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--networks", default="residual,plain")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--budget", type=int, default=2_000_000, help="C2 and C3 env steps")
    parser.add_argument("--c1-budget", type=int, default=2_000_000)
    parser.add_argument("--eval-episodes", type=int, default=128)
    parser.add_argument("--updates-per-chunk", type=int, default=5)
    parser.add_argument(
        "--demo-episodes", type=int, default=None, help="override the configs' demo_episodes"
    )
    parser.add_argument("--out", default="runs/imitation")
    parser.add_argument(
        "--reuse", default="", help="networks whose runs to read from OUT/results.json instead"
    )
    parser.add_argument(
        "--train-full",
        action="store_true",
        help="train every run's whole budget, so that the curves show where PPO goes after the "
        "criterion is met",
    )
    parser.add_argument("--no-record", action="store_true", help="leave BENCHMARKS.md alone")
    args = parser.parse_args()
    out = ROOT / args.out
    t0 = time.perf_counter()
    reuse = [n for n in args.reuse.split(",") if n]
    saved = json.loads((out / "results.json").read_text()) if reuse else {}
    results = {}
    for network in args.networks.split(","):
        if network in reuse:
            results[network] = saved[network]
            continue
        results[network] = measure_network(network, args, out)
        (out / "results.json").write_text(json.dumps(saved | results, indent=1))
    (out / "results.json").write_text(json.dumps(results, indent=1))
    wall = time.perf_counter() - t0
    figures = ROOT / "benchmarks" / "figures"
    pngs = [
        curves_png(figures / f"imitation_{stage}.png", stage, results, CRITERIA[stage][0])
        for stage in ("c2", "c3")
    ]
    lines = [
        f"Case study, random lifts; {args.seeds} seeds per arm; budget {args.budget:,} env steps "
        f"per stage (C1 {args.c1_budget:,}); held-out checks of {args.eval_episodes} lifts every "
        f"{args.updates_per_chunk} updates (16,384 steps each); criterion C2 "
        f"{CRITERIA['c2'][0]:.0%} success and at most {CRITERIA['c2'][1]:.0%} collisions, C3 "
        f"{CRITERIA['c3'][0]:.0%} and {CRITERIA['c3'][1]:.0%}. Both arms of a stage start from "
        "the same weights "
        "(C2: the C1 policy; C3: the seed's C2 policy trained without imitation). Env steps "
        "count PPO's rollouts only (BC pre-training uses none; recording the demonstrations is "
        "not counted)."
        + (" Every run trains its whole budget." if args.train_full else "")
        + " The first held-out check is of the starting policy (after BC "
        "pre-training where there is one); a stage trains at least one chunk of "
        f"{args.updates_per_chunk * 16_384:,} steps before it may end on its criterion, and it "
        "hands on the best policy its checks saw. Wall time counts compilation and held-out "
        "checks" + (f"; this run took {wall / 60:.0f} min." if len(reuse) < len(results) else "."),
        "",
        *(
            [
                f"The {', '.join(reuse)} rows come from an earlier run of this script with the "
                f"same flags (its results.json), the others from this one.",
                "",
            ]
            if reuse
            else []
        ),
        *table(results),
        "",
        *[f"![{p.stem}]({p.relative_to(BENCHMARKS_MD.parent)})" for p in pngs],
    ]
    for network in results:
        c1 = results[network]["c1"]
        lines.append(
            f"\n{network} C1 (the start of every C2 run): passed={c1['passed']}, "
            f"{c1['env_steps']:,} steps, held-out success {c1['held_out']['success_rate']:.1%}."
        )
    print("\n".join(lines))
    if not args.no_record:
        record("Imitation (BC + GAIL)", lines)


if __name__ == "__main__":
    main()
