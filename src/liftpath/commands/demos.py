"""``liftpath demos record`` and ``liftpath demos info``: liftpath-demos/1 datasets."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from liftpath.errors import LiftpathError

demos_app = typer.Typer(
    help="Demonstrations for behavioural cloning and GAIL (liftpath-demos/1 files).",
    no_args_is_help=True,
)


@demos_app.command("record")
def record_command(
    source: Annotated[str, typer.Option("--source", help="scripted, operator, policy or planner")],
    output: Annotated[Path, typer.Option("-o", "--output", help="dataset file to write (.npz)")],
    stage: Annotated[str, typer.Option("--stage", help="c1, c2 or c3")] = "c1",
    episodes: Annotated[int, typer.Option("--episodes", help="random lifts to run")] = 64,
    policy: Annotated[
        str | None, typer.Option("--policy", help="policy source: a policy folder or 'bundled'")
    ] = None,
    site: Annotated[
        Path | None, typer.Option("--site", help="site file (case study if unset)")
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="seed of the random lifts")] = 0,
    noise: Annotated[
        float, typer.Option("--noise", help="std of noise on the executed actions (labels clean)")
    ] = 0.0,
    max_steps: Annotated[int, typer.Option("--max-steps", help="time limit [steps]")] = 500,
    method: Annotated[str, typer.Option("--method", help="planner source: the planner")] = "astar",
    budget: Annotated[float, typer.Option("--budget", help="planner: budget per lift [s]")] = 5.0,
    keep_failed: Annotated[
        bool, typer.Option("--keep-failed", help="keep unsuccessful episodes too")
    ] = False,
) -> None:
    """Record demonstrations: the scripted operator, a trained policy or a classical planner."""
    from liftpath.evaluate.run import plan_or_none
    from liftpath.learn.demos import save_demos
    from liftpath.learn.record import SOURCES, record

    if source not in SOURCES:
        raise LiftpathError(f"--source: unknown source {source!r} (scripted, policy or planner)")
    if stage not in ("c1", "c2", "c3"):
        raise LiftpathError(f"--stage: unknown stage {stage!r} (c1, c2 or c3)")
    if source == "policy" and policy is None:
        raise LiftpathError("--source policy needs --policy DIR|bundled")
    if source == "planner" and not budget > 0:
        raise LiftpathError(f"--budget: must be positive, got {budget:g}")
    console = Console(stderr=True)
    progress = Progress(
        TextColumn(f"[bold]{source} {stage}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("episodes"),
        TimeElapsedColumn(),
        console=console,
    )
    with progress:
        task = progress.add_task("", total=episodes)
        demos = record(
            source,
            stage,
            episodes,
            site=None if site is None else str(site),
            policy=policy,
            noise=noise,
            seed=seed,
            max_steps=max_steps,
            keep_failed=keep_failed,
            method=method,
            budget_s=budget,
            planner=plan_or_none,
            progress=lambda n: progress.advance(task, n),
        )
    save_demos(output, demos)
    c = demos.meta["counts"]
    console.print(
        f"wrote {output}: {c['episodes']} episodes of {episodes} kept "
        f"(success {demos.meta['success_rate']:.0%}), {c['rows']:,} rows",
        highlight=False,
    )


@demos_app.command("info")
def info_command(file: Annotated[Path, typer.Argument(help="a liftpath-demos/1 file")]) -> None:
    """Check a dataset and describe it: site, stage, source, layout, counts per crane."""
    from liftpath.learn.demos import describe, load_demos

    demos = load_demos(file)
    table = Table(title=str(file))
    table.add_column("field")
    table.add_column("value")
    for row in describe(demos):
        table.add_row(*row)
    Console().print(table)
