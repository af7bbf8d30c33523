"""Render a report in memory, then write it: the PNGs and ``summary.json`` first, each atomically,
and ``index.html`` last, so that a folder with an index holds a whole report."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from liftpath.errors import LiftpathError
from liftpath.files import atomic_write
from liftpath.liftplan import LiftPlan, check_plan_fits_site, plan_clearance, plan_spans, plan_times
from liftpath.report.html import FigureSpec, report_page
from liftpath.report.metrics import Summary, corridor_timeline, summarize
from liftpath.site.model import Site

FIGURES = (
    FigureSpec(
        "paths.png",
        "Lifting paths (Figure 11)",
        "The hook path of each crane in 3D and in plan: strong from pick to set-down, dashed while "
        "the hook is empty. Triangles mark the hook at each module's pick point, squares at its "
        "place point, circles the hook at the start; thick vertical lines are the masts and the "
        "dotted circles the jib reach. Buildings, core, installed modules and trucks are drawn as "
        "translucent boxes.",
    ),
    FigureSpec(
        "configuration.png",
        "Configuration over time (Figure 12)",
        "Slew angle (counter-clockwise from east, unwrapped), trolley radius and hook depth below "
        "the jib (drawn downwards) of each crane. Dashed vertical lines: pick; dash-dotted: "
        "set-down.",
    ),
    FigureSpec(
        "actions.png",
        "Action outputs over time (Figure 13)",
        "The commands A_J (slew), A_T (trolley) and A_H (hoist, positive lowers the hook) of each "
        "crane, as fractions of each drive's top speed in [-1, 1], each held over its time step.",
    ),
    FigureSpec(
        "clearance.png",
        "Clearances over time",
        "External clearance of each crane (its load, hook, rope, trolley and jibs against the site "
        "and its own mast) against the 0.6 m rule, strong from pick to set-down; green bands mark "
        "where the load hangs inside its pick or set-down corridor, where it may meet its "
        "neighbours. Below, the internal clearance between the two cranes against the 2 m rule. "
        "The least value of each lift is labelled with the parts that come closest.",
    ),
)


SHIELD_CAPTION = (
    " Cyan bands: the steps at which the anti-collision shield changed the crane's command "
    "(slowed it, braked it or backed it off)."
)
"""added to the captions of the time figures of a plan made with the shield"""


def figure_specs(shielded: bool) -> tuple[FigureSpec, ...]:
    """The figures' specs; a shielded plan's time figures say what their cyan bands are."""
    if not shielded:
        return FIGURES
    return tuple(
        dataclasses.replace(spec, caption=spec.caption + SHIELD_CAPTION)
        if spec.file in ("configuration.png", "actions.png")
        else spec
        for spec in FIGURES
    )


def gantt_spec(storey: dict) -> FigureSpec:
    """The storey's Gantt chart, its caption carrying the storey's figures."""
    ratio = storey["makespan_ratio"]
    cranes = "; ".join(
        f"{crane}: {c['lifts']} lifts, busy {c['busy_s']:.0f} s, waiting {c['waiting_s']:.0f} s, "
        f"idle {c['idle_s']:.0f} s, lower bound {c['lower_bound_s']:.0f} s"
        for crane, c in storey["cranes"].items()
    )
    return FigureSpec(
        "gantt.png",
        "The storey's lifts",
        f"{storey['modules']} modules in {storey['makespan_s']:.1f} s, "
        f"{'-' if ratio is None else f'{ratio:.2f}x'} the makespan's lower bound of "
        f"{storey['makespan_lower_bound_s']:.1f} s (per crane the sum of its lifts' lower bounds, "
        f"each from its last set-down, the larger of the cranes'). {cranes}. Light bars: the "
        "crane on its way to the pick; strong bars: carrying the module, labelled, to its "
        "set-down; grey: waiting for the other crane to pass.",
    )


@dataclass(frozen=True)
class Report:
    """A rendered report: file name -> bytes, the summary, and the page."""

    files: dict[str, bytes]
    summary: Summary


def build_report(site: Site, plan: LiftPlan, source: str = "") -> Report:
    """Check the plan against the site, re-check its clearances, compute the summary and render
    every figure and the page, all in memory."""
    from liftpath.report import plots

    check_plan_fits_site(site, plan)
    timeline = plan_clearance(site, plan)
    corridor = np.concatenate(
        [
            corridor_timeline(scene, span, plan_times(span))
            for scene, span in plan_spans(site, plan)
        ],
        -1,
    )
    summary = summarize(site, plan, timeline, corridor)
    figures = {
        "paths.png": plots.paths_figure(site, plan),
        "configuration.png": plots.configuration_figure(site, plan),
        "actions.png": plots.actions_figure(site, plan),
        "clearance.png": plots.clearance_figure(site, plan, timeline, corridor),
    }
    specs = figure_specs(summary.shielded)
    if summary.storey is not None:
        figures["gantt.png"] = plots.gantt_figure(site, plan)
        specs = (gantt_spec(summary.storey), *specs)
    images = {name: plots.png(fig) for name, fig in figures.items()}
    page = report_page(summary, [(spec, images[spec.file]) for spec in specs], source)
    files = dict(images)
    files["summary.json"] = (json.dumps(summary.to_dict(), indent=2) + "\n").encode()
    files["index.html"] = page.encode()
    return Report(files=files, summary=summary)


def write_report(report: Report, folder: str | Path) -> Path:
    """Write the report's files into ``folder``, each atomically, ``index.html`` last."""
    folder = Path(folder)
    order = sorted(report.files, key=lambda name: name == "index.html")
    try:
        for name in order:
            atomic_write(folder / name, report.files[name])
    except OSError as e:
        raise LiftpathError(f"{folder}: cannot write the report: {e.strerror or e}") from None
    return folder / "index.html"
