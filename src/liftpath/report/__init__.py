"""The case-study report: figures, a summary table and one self-contained HTML page for a plan.

``build_report(site, plan)`` renders everything in memory (the clearance engine re-checks the plan
at every time stamp); ``write_report(report, folder)`` writes it (``liftpath.report.build``).
Importing this package is cheap: matplotlib and the clearance engine load only when a report is
built.

>>> site = case_study()
>>> write_report(build_report(site, scripted_plan(site)), "out/report")
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pathlib import Path

    from liftpath.liftplan import LiftPlan
    from liftpath.report.build import Report
    from liftpath.site.model import Site


def build_report(site: Site, plan: LiftPlan, source: str = "") -> Report:
    """Every figure, the summary and the page of a plan's report, rendered in memory."""
    from liftpath.report.build import build_report as build

    return build(site, plan, source)


def write_report(report: Report, folder: str | Path) -> Path:
    """Write a rendered report into ``folder`` (``index.html`` last); returns the index's path."""
    from liftpath.report.build import write_report as write

    return write(report, folder)


__all__ = ["build_report", "write_report"]
