"""Arguments that several commands share, and the loading that goes with them."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

PlanArg = Annotated[
    Path | None,
    typer.Argument(
        metavar="PLAN",
        help="lift plan (liftpath-plan/1 JSON); the scripted demonstration if left out",
        show_default=False,
    ),
]
PlanSiteOption = Annotated[
    Path | None,
    typer.Option("--site", help="site file the plan is for; the embedded case study if left out"),
]


def site_and_plan(plan_file: Path | None, site_file: Path | None) -> tuple[object, object, str]:
    """(site, plan, source label) for a command's PLAN and ``--site``; one-line errors."""
    from liftpath.errors import LiftpathError
    from liftpath.liftplan import check_plan_fits_site, load_plan, scripted_plan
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
    return site, plan, source
