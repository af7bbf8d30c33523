"""``liftpath report``: the case-study report of a lift plan, written to a folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def report(
    plan_file: Annotated[
        Path | None,
        typer.Argument(
            metavar="PLAN",
            help="lift plan (liftpath-plan/1 JSON); the scripted demonstration if left out",
            show_default=False,
        ),
    ] = None,
    output: Annotated[
        Path, typer.Option("-o", "--output", help="folder to write the report into")
    ] = Path("out/report"),
    site_file: Annotated[
        Path | None,
        typer.Option(
            "--site", help="site file the plan is for; the embedded case study if left out"
        ),
    ] = None,
) -> None:
    """Write a report of a lift plan: paths in 3D, configuration, actions and clearances over
    time (PNGs), a summary table, and one self-contained HTML page that holds them all."""
    from liftpath.errors import LiftpathError
    from liftpath.liftplan import check_plan_fits_site, load_plan, scripted_plan
    from liftpath.report import build_report, write_report
    from liftpath.site import load_site
    from liftpath.site.casestudy import case_study

    site = case_study() if site_file is None else load_site(site_file)
    plan = scripted_plan(site) if plan_file is None else load_plan(plan_file)
    source = "scripted demonstration" if plan_file is None else plan_file.name
    try:
        check_plan_fits_site(site, plan)
    except LiftpathError as e:
        where = plan_file if plan_file is not None else "plan"
        hint = "" if site_file is not None else " (give its site with --site)"
        raise LiftpathError(f"{where}: {e}{hint}") from None
    if output.exists() and not output.is_dir():
        raise LiftpathError(f"-o {output}: not a folder")
    rendered = build_report(site, plan, source)
    index = write_report(rendered, output)
    verdict = "both rules hold" if rendered.summary.passes else "a clearance rule is broken"
    typer.echo(f"wrote {index} and {len(rendered.files) - 1} more files ({verdict})")
