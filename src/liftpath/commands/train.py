"""The ``liftpath train`` and ``liftpath evaluate`` commands."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from liftpath.errors import LiftpathError


class _Bar:
    """A rich progress bar fed by the runner's reports."""

    def __init__(self, console: Console) -> None:
        self.console = console
        self.progress = Progress(
            TextColumn("[bold]{task.fields[stage]}"),
            BarColumn(),
            TextColumn("{task.completed:>11,.0f} steps"),
            TextColumn("{task.fields[train_sps]:>8,.0f}/s training"),
            TextColumn("{task.fields[sps]:>8,.0f}/s overall"),
            TextColumn("return {task.fields[ret]:>8.1f}"),
            TextColumn("success {task.fields[succ]}"),
            TextColumn("collision {task.fields[coll]}"),
            TimeElapsedColumn(),
            console=console,
        )
        self.tasks: dict[str, int] = {}

    def __call__(self, event: dict) -> None:
        stage = event["stage"]
        if event["event"] == "note":
            self.console.print(event["text"], highlight=False)
            return
        if event["event"] == "stage_end":
            s = event["summary"]
            h = s["held_out"]
            verdict = "passed" if s["passed"] else "NOT passed"
            self.console.print(
                f"{stage}: {verdict} in {s['wall_s']:.0f} s, {s['env_steps']:,} steps "
                f"({s['steps_per_second']:,.0f}/s overall, {s['train_steps_per_second']:,.0f}/s "
                f"in {s['train_s']:.0f} s of training; {s['compile_s']:.0f} s compiling, "
                f"{s['eval_s']:.0f} s of held-out checks); held out: success "
                f"{h['success_rate']:.1%}, collision {h['collision_rate']:.1%}",
                highlight=False,
            )
            return
        if stage not in self.tasks:
            self.tasks[stage] = self.progress.add_task(
                "",
                total=event["max_steps"],
                stage=stage,
                sps=0,
                train_sps=0,
                ret=0.0,
                succ="-",
                coll="-",
            )
        ev, train = event["held_out"], event["train"]

        def rate(held: str, trained: str) -> str:
            text = f"{train[trained]:.0%}" if train[trained] == train[trained] else "-"
            return text + (f" (held out {ev[held]:.0%})" if ev else "")

        self.progress.update(
            self.tasks[stage],
            completed=event["steps"],
            sps=event["sps"],
            train_sps=event["train_sps"],
            ret=train["return"] if train["return"] == train["return"] else 0.0,
            succ=rate("success", "success"),
            coll=rate("collision", "collision"),
        )


def train_command(
    stage: Annotated[str, typer.Option("--stage", help="c1, c2, c3 or all")] = "all",
    config: Annotated[
        Path | None, typer.Option("--config", help="curriculum config (YAML or JSON)")
    ] = None,
    out: Annotated[Path, typer.Option("-o", "--out", help="run folder")] = Path("runs/train"),
    resume: Annotated[
        Path | None, typer.Option("--resume", help="continue the run in this folder")
    ] = None,
    init: Annotated[
        str | None,
        typer.Option("--init", help="start from this policy folder (or 'bundled')"),
    ] = None,
    max_env_steps: Annotated[
        int | None,
        typer.Option(
            "--max-env-steps",
            min=1,
            help="train every stage exactly this many env steps (its budget and minimum)",
        ),
    ] = None,
) -> None:
    """Train crane policies through the curriculum C1 -> C2 -> C3 (PPO, jitted)."""
    from liftpath.learn.config import load_config, with_step_budget
    from liftpath.learn.runner import Curriculum, stages_for
    from liftpath.policy.io import load_policy

    console = Console(stderr=True)
    bar = _Bar(console)
    if resume is not None:
        if config is not None or max_env_steps is not None:
            raise LiftpathError(
                "--resume continues a run with its own config; drop --config and --max-env-steps"
            )
        run = Curriculum.resume(resume, bar)
        run.check_resume()
    else:
        start = None
        if init is not None:
            nets, stats, _ = load_policy(init)
            start = (nets, stats)
        settings = load_config(config)
        if max_env_steps is not None:
            settings = with_step_budget(settings, max_env_steps)
        run = Curriculum(settings, out, stages_for(stage), start, bar)
    with bar.progress:
        results = run.run(resume=resume is not None)
    folder = resume if resume is not None else out
    console.print(f"policies, curves and summaries in {folder}", highlight=False)
    sys.stdout.write(json.dumps(results, indent=2) + "\n")


def evaluate_command(
    policy: Annotated[
        str,
        typer.Option(
            "--policy", help="policy folder, 'bundled', 'scripted', 'operator' or 'random'"
        ),
    ] = "bundled",
    stage: Annotated[str, typer.Option("--stage", help="c1, c2 or c3")] = "c3",
    episodes: Annotated[int, typer.Option("--episodes", min=1, help="held-out episodes")] = 1000,
    seed: Annotated[int, typer.Option("--seed", help="seed of the random lifts")] = 1,
    site: Annotated[
        Path | None, typer.Option("--site", help="site file (case study if unset)")
    ] = None,
    tasks: Annotated[str, typer.Option("--tasks", help="random or casestudy")] = "random",
    set_neighbours: Annotated[
        float,
        typer.Option(
            "--set-neighbours",
            min=0.0,
            max=1.0,
            help="share of the random lifts with modules already set beside their places",
        ),
    ] = 0.0,
    shield: Annotated[
        bool, typer.Option("--shield", help="guard every command with the anti-collision shield")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
) -> None:
    """Evaluate policies on random lifts: success, collisions, least clearances, lift time."""
    import jax

    from liftpath.env.factory import make, resolve_site
    from liftpath.learn.evaluate import BASELINES, baseline, evaluate, network_policy, random_policy
    from liftpath.policy.io import load_policy
    from liftpath.shield import shielded

    if stage not in ("c1", "c2", "c3"):
        raise LiftpathError(f"--stage: unknown stage {stage!r} (c1, c2 or c3)")
    the_site = resolve_site(None if site is None else str(site))
    env, params = make(
        site=the_site,
        stage=stage,
        tasks=tasks,
        n_tasks=episodes,
        seed=seed,
        neighbours=set_neighbours,
    )
    if shield:
        env = shielded(env, the_site, float(params.dt))
    if policy in BASELINES:
        fn, theta, _ = baseline(policy, params)
        result = evaluate(env, params, fn, theta, episodes)
    elif policy == "random":
        result = evaluate(env, params, random_policy, jax.random.PRNGKey(seed), episodes)
    else:
        nets, stats, _ = load_policy(policy)
        result = evaluate(env, params, network_policy, (nets, stats), episodes)
    setting = {"policy": policy, "stage": stage, "seed": seed, "shield": shield}
    result = setting | {"set_neighbours": set_neighbours} | result
    if as_json:
        sys.stdout.write(json.dumps(result, indent=2) + "\n")
        return
    guarded = ", shielded" if shield else ""
    table = Table(
        title=f"{policy} policy{guarded}, stage {stage}, {episodes} episodes (seed {seed})"
    )
    table.add_column("measure")
    table.add_column("value", justify="right")
    rows = [
        ("success rate", _pct(result["success_rate"])),
        ("collision rate", _pct(result["collision_rate"])),
        ("least external clearance [m]", _num(result["min_external_clearance_m"])),
        ("  outside the approach corridors", _num(result["min_external_clearance_outside_m"])),
        ("least internal clearance [m]", _num(result["min_internal_clearance_m"])),
        ("mean lift time [s]", _num(result["mean_lift_time_s"], 1)),
        ("lift time / time-optimal bound", _num(result["lift_time_ratio"])),
        ("  / the bound with its corridors", _num(result["corridor_time_ratio"])),
        ("  the pick-up leg / its bound", _num(result["pick_leg_ratio"])),
        ("  the set-down leg / its bound", _num(result["place_leg_ratio"])),
        ("loaded slews the long way round", _pct(result["long_way_rate"])),
    ]
    if shield:
        rows.append(("steps the shield changed", f"{result['shield_interventions']:,}"))
    for label, value in rows:
        table.add_row(escape(label), value)  # "[m]" is a unit, not markup
    Console().print(table)


def export_onnx_command(
    policy: Annotated[
        str, typer.Option("--policy", help="policy folder (liftpath train), or 'bundled'")
    ] = "bundled",
    out: Annotated[Path, typer.Option("-o", "--out", help="folder for the ONNX files")] = Path(
        "onnx"
    ),
) -> None:
    """Export a policy to ONNX: TowerCrane1.onnx, TowerCrane2.onnx and the sidecar onnx.json."""
    from liftpath.policy.onnx import SIDECAR, export_onnx

    sidecar = export_onnx(policy, out)
    files = ", ".join(str(out / f) for f in (*sidecar["files"].values(), SIDECAR))
    check = sidecar["check"]
    typer.echo(
        f"wrote {files} from {policy}; onnxruntime matches JAX within "
        f"{check['max_abs_diff']:.1e} on {check['observations']:,} observations"
    )


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{x:.1%}"


def _num(x: float | None, digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f}"
