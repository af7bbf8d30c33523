"""Bodies of ``liftpath plan`` and ``liftpath benchmark`` (registered in ``liftpath.cli``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated

import typer

from liftpath.errors import LiftpathError

SiteArg = Annotated[
    Path | None,
    typer.Argument(help="site file (JSON or YAML); the embedded case study if left out"),
]


def _site(path: Path | None) -> object:
    from liftpath.site import load_site
    from liftpath.site.casestudy import case_study

    return case_study() if path is None else load_site(path)


def resolve_modules(site: object, modules: list[str] | None) -> tuple[str, ...]:
    """The modules to lift: those named (one per crane at most) or the site's current lifts."""
    if not modules:
        if not site.current_lifts:
            raise LiftpathError("site: no current lifts; name one with --module ID")
        return tuple(site.current_lifts)
    cranes = {}
    for m in modules:
        try:
            module = site.module(m)
        except KeyError:
            raise LiftpathError(f"--module {m}: the site has no module {m!r}") from None
        if module.crane in cranes:
            raise LiftpathError(
                f"--module {m}: crane {module.crane} already lifts {cranes[module.crane]} "
                "(one lift per crane at a time)"
            )
        cranes[module.crane] = m
    return tuple(modules)


def plan_command(
    site_file: SiteArg = None,
    method: Annotated[str, typer.Option(help="astar, rrtstar, rrtconnect, informed, ga or rl")] = (
        "astar"
    ),
    module: Annotated[
        list[str] | None,
        typer.Option("--module", help="module to lift (repeatable); the site's current lifts"),
    ] = None,
    output: Annotated[Path, typer.Option("-o", "--output", help="plan file to write")] = Path(
        "plan.json"
    ),
    budget: Annotated[float, typer.Option(help="planning budget per lift [s]")] = 5.0,
    seed: Annotated[int, typer.Option(help="seed of the sampling planners and the GA")] = 0,
    policy: Annotated[
        str, typer.Option(help="rl only: a policy folder, 'bundled' or 'scripted'")
    ] = "bundled",
    shield: Annotated[
        bool,
        typer.Option(
            "--shield",
            help="rl: roll out through the anti-collision shield; other methods: track the plan "
            "through it and record where it intervened",
        ),
    ] = False,
) -> None:
    """Plan lifts with one method and write a liftpath-plan/1 lift plan (exit 1 if a lift fails)."""
    from liftpath.evaluate.run import run_method
    from liftpath.liftplan import save_plan
    from liftpath.plan.lift import PlanConfig

    if not budget > 0:
        raise LiftpathError(f"--budget: must be positive, got {budget:g}")
    site = _site(site_file)
    modules = resolve_modules(site, module)
    options = {"shield": shield}
    if method == "rl":
        from liftpath.plan.rl import load_policy

        options["policy"] = load_policy(policy, len(site.cranes))
    result = run_method(site, modules, method, PlanConfig(budget_s=budget, seed=seed), options)
    save_plan(result.plan, output)
    m = result.plan.metrics
    label = result.plan.method
    if result.ok:
        typer.echo(
            f"wrote {output}: {label} planned {', '.join(modules)} in "
            f"{m['planning_time_s']:.1f} s; the lift lasts {m['duration_s']:.1f} s; least "
            f"external clearance {m['min_external_clearance_m']:.2f} m (set-down included)"
            + (f"; the shield changed {m['shield_interventions']} steps" if shield else "")
        )
        return
    typer.echo(f"wrote {output}: {label} could not plan {', '.join(modules)}: {m['reason']}")
    raise typer.Exit(1)


def benchmark_command(
    site_file: SiteArg = None,
    methods: Annotated[str, typer.Option(help="comma-separated methods")] = "rl,astar,rrtstar,ga",
    lifts: Annotated[int, typer.Option(help="number of tasks (the current lifts first)")] = 5,
    seed: Annotated[int, typer.Option(help="seed of the random lifts and the planners")] = 0,
    budget: Annotated[float, typer.Option(help="planning budget per lift [s]")] = 5.0,
    policy: Annotated[
        str, typer.Option(help="rl: a policy folder, 'bundled', 'scripted' or 'auto'")
    ] = "auto",
    out: Annotated[Path, typer.Option("-o", "--out", help="folder for the tables")] = Path(
        "out/benchmark"
    ),
) -> None:
    """Run every method on the same lifts; write benchmark.md and benchmark.json."""
    from liftpath.evaluate.benchmark import markdown_table, run_benchmark, write_benchmark

    if not budget > 0:
        raise LiftpathError(f"--budget: must be positive, got {budget:g}")
    site = _site(site_file)
    names = [m.strip() for m in methods.split(",") if m.strip()]
    if not names:
        raise LiftpathError("--methods: name at least one method")
    result = run_benchmark(site, names, lifts, seed, budget, policy, log=typer.echo)
    json_path, md_path = write_benchmark(result, out)
    typer.echo("\n".join(markdown_table(result["rows"])))
    typer.echo(f"wrote {md_path} and {json_path}")


STOREY_METHODS = ("astar", "rrtstar", "ga", "rl")


def plan_storey_command(
    site_file: SiteArg = None,
    storey: Annotated[
        int | None, typer.Option(help="storey to plan; that of the site's current lifts")
    ] = None,
    method: Annotated[
        str, typer.Option(help="astar, rrtstar or ga (leg planners), or rl (a policy's rollouts)")
    ] = "astar",
    output: Annotated[Path, typer.Option("-o", "--output", help="plan file to write")] = Path(
        "storey.plan.json"
    ),
    budget: Annotated[
        float, typer.Option(help="planning budget per lift in seconds, a ceiling: most take less")
    ] = 20.0,
    seed: Annotated[int, typer.Option(help="seed of the sampling planners and the GA")] = 0,
    policy: Annotated[
        str, typer.Option(help="rl only: a policy folder, 'bundled' or 'scripted'")
    ] = "bundled",
) -> None:
    """Plan every module of a storey, both cranes at once and sequenced, into one liftpath-plan/1
    plan (exit 1 if a lift cannot be planned; nothing is written then)."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from liftpath.liftplan import save_plan
    from liftpath.plan.lift import PlanConfig
    from liftpath.plan.methods import leg_planner
    from liftpath.plan.rl import load_policy, policy_lifts
    from liftpath.plan.storey import check_places, plan_storey, planned_by, storey_modules

    if method not in STOREY_METHODS:
        raise LiftpathError(
            f"--method: plan-storey plans with {', '.join(STOREY_METHODS)}, not {method!r}"
        )
    if not budget > 0:
        raise LiftpathError(f"--budget: must be positive, got {budget:g}")
    site = _site(site_file)
    storey, modules = storey_modules(site, storey)
    check_places(site, modules)  # bad input fails before any planning
    if method == "rl":
        the_policy = load_policy(policy, len(site.cranes))
        lifts, label = policy_lifts(the_policy), getattr(the_policy, "label", "rl")
    else:
        lifts, label = planned_by(leg_planner(method)), method
    progress = Progress(
        TextColumn(f"[bold]storey {storey} · {method}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("lifts · {task.description}"),
        TimeElapsedColumn(),
        console=Console(stderr=True),
    )
    config = PlanConfig(budget_s=budget, seed=seed)
    with progress:
        task = progress.add_task("compiling", total=len(modules))
        out = plan_storey(
            site,
            storey,
            lifts,
            config,
            label,
            progress=lambda done, _, m: progress.update(task, completed=done, description=m),
        )
    if not out.ok:
        typer.echo(f"plan-storey: storey {storey} not planned: {out.reason}")
        raise typer.Exit(1)
    plan = dataclasses.replace(out.plan, metrics=out.plan.metrics | {"budget_s": budget})
    save_plan(plan, output)
    m = plan.metrics
    typer.echo(
        f"wrote {output}: {method} planned storey {storey}, {m['modules']} modules, in "
        f"{m['planning_time_s']:.1f} s; makespan {m['makespan_s']:.1f} s, "
        f"{m['makespan_ratio']:.2f}x its lower bound {m['makespan_lower_bound_s']:.1f} s "
        f"({m['makespan_corridor_ratio']:.2f}x the corridor bound "
        f"{m['makespan_corridor_bound_s']:.1f} s); "
        f"least clearances {m['min_external_clearance_m']:.2f} m (set-downs included) and "
        f"{m['min_internal_clearance_m']:.2f} m between the cranes; {m['violations']} violations"
    )
