"""``liftpath report``: the case-study report of a lift plan, written to a folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from liftpath.commands.args import PlanArg, PlanSiteOption, site_and_plan


def report(
    plan_file: PlanArg = None,
    output: Annotated[
        Path, typer.Option("-o", "--output", help="folder to write the report into")
    ] = Path("out/report"),
    site_file: PlanSiteOption = None,
) -> None:
    """Write a report of a lift plan: paths in 3D, configuration, actions and clearances over
    time (PNGs), a summary table, and one self-contained HTML page that holds them all."""
    from liftpath.errors import LiftpathError
    from liftpath.report import build_report, write_report

    site, plan, source = site_and_plan(plan_file, site_file)
    if output.exists() and not output.is_dir():
        raise LiftpathError(f"-o {output}: not a folder")
    rendered = build_report(site, plan, source)
    index = write_report(rendered, output)
    verdict = "both rules hold" if rendered.summary.passes else "a clearance rule is broken"
    typer.echo(f"wrote {index} and {len(rendered.files) - 1} more files ({verdict})")
