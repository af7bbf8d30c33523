"""The report page: one self-contained HTML file, the summary table first, then the figures,
each embedded as a base64 PNG data URI. It loads nothing: no scripts, fonts or style sheets from
anywhere."""

from __future__ import annotations

import base64
from dataclasses import dataclass
from html import escape

from liftpath import __version__
from liftpath.report.metrics import CraneSummary, Summary


@dataclass(frozen=True)
class FigureSpec:
    """A figure of the report: its file name, title and caption."""

    file: str
    title: str
    caption: str


_CSS = """
body { font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: #1d2329;
       background: #f5f7f8; margin: 0; }
main { max-width: 1180px; margin: 0 auto; padding: 24px 28px 48px; background: #fff; }
h1 { font-size: 24px; margin: 0 0 4px; }
h2 { font-size: 18px; margin: 32px 0 8px; border-bottom: 1px solid #dde3e7; padding-bottom: 4px; }
.meta { color: #5b6670; margin: 0 0 16px; }
.verdict { display: inline-block; padding: 4px 12px; border-radius: 6px; font-weight: 600; }
.pass { background: #e8f5e9; color: #1b5e20; } .fail { background: #ffebee; color: #b71c1c; }
table { border-collapse: collapse; margin: 12px 0; min-width: 60%; }
th, td { padding: 5px 12px; border-bottom: 1px solid #e3e8eb; text-align: right; }
th:first-child, td:first-child { text-align: left; color: #37474f; }
thead th { border-bottom: 2px solid #b0bec5; }
.where { color: #5b6670; font-size: 12px; }
td.ok { color: #2e7d32; font-weight: 600; } td.bad { color: #c62828; font-weight: 600; }
.note { color: #5b6670; font-size: 13px; max-width: 900px; }
figure { margin: 16px 0 8px; }
figure img { max-width: 100%; height: auto; border: 1px solid #eceff1; }
figcaption { color: #37474f; font-size: 14px; margin-top: 6px; max-width: 1000px; }
"""


def _num(value: float | None, fmt: str) -> str:
    return "–" if value is None else format(value, fmt)


def _rule(violations: int, n: int) -> tuple[str, str]:
    if violations == 0:
        return "ok", f"holds at all {n} stamps"
    return "bad", f"broken at {violations} of {n} stamps"


def _rows(summary: Summary) -> list[tuple[str, list[tuple[str, str]]]]:
    cs = summary.cranes
    n = summary.n_stamps

    def row(label: str, get: object) -> tuple[str, list[tuple[str, str]]]:
        return label, [("", get(c)) for c in cs]

    def rule_row(label: str, attr: str) -> tuple[str, list[tuple[str, str]]]:
        return label, [_rule(getattr(c, attr), n) for c in cs]

    def least(value: float | None, where: str) -> str:
        if value is None:
            return "–"
        return f'{value:.3f}<br><span class="where">{escape(where)}</span>'

    def shielded(c: CraneSummary) -> str:
        if c.shielded_steps is None:
            return "–"
        return f"{c.shielded_steps} of {c.steps} steps"

    shield = [row("steps the shield changed the command", shielded)] if summary.shielded else []
    return [
        row("module", lambda c: escape(c.module or "–")),
        row("duration, start to set-down [s]", lambda c: f"{c.duration_s:.1f}"),
        row("time-optimal lower bound [s]", lambda c: _num(c.lower_bound_s, ".1f")),
        row("ratio to the lower bound", lambda c: _num(c.ratio, ".2f")),
        row("corridor bound [s]", lambda c: _num(c.corridor_bound_s, ".1f")),
        row("ratio to the corridor bound", lambda c: _num(c.corridor_ratio, ".2f")),
        row("hook path, whole track [m]", lambda c: f"{c.path_m:.1f}"),
        row("hook path, pick to set-down [m]", lambda c: f"{c.loaded_path_m:.1f}"),
        row("control effort Σ a² Δt [s]", lambda c: f"{c.control_effort_s:.1f}"),
        row("hoist work on the load [MJ]", lambda c: f"{c.hoist_work_mj:.2f}"),
        row(
            "least external clearance, pick to set-down [m]",
            lambda c: least(c.min_external_m, c.min_external_where),
        ),
        row(
            "… outside the pick and set-down corridors [m]",
            lambda c: least(c.min_external_outside_m, c.min_external_outside_where),
        ),
        row(
            "least internal clearance, pick to set-down [m]",
            lambda c: _num(c.min_internal_m, ".2f"),
        ),
        rule_row(
            f"external rule ({summary.min_clearance_m:g} m), whole plan", "external_violations"
        ),
        rule_row(
            f"internal rule ({summary.min_crane_separation_m:g} m), whole plan",
            "internal_violations",
        ),
        *shield,
    ]


def summary_table(summary: Summary) -> str:
    """The summary as an HTML table: one row per metric, one column per crane."""
    head = "".join(f"<th>{escape(c.crane)}</th>" for c in summary.cranes)
    body = []
    for label, cells in _rows(summary):
        tds = "".join(
            f'<td class="{cls}">{text}</td>' if cls else f"<td>{text}</td>" for cls, text in cells
        )
        body.append(f"<tr><td>{escape(label)}</td>{tds}</tr>")
    return (
        f'<table id="summary"><thead><tr><th>metric</th>{head}</tr></thead>'
        f"<tbody>{''.join(body)}</tbody></table>"
    )


def report_page(summary: Summary, figures: list[tuple[FigureSpec, bytes]], source: str = "") -> str:
    """The whole page: summary table first, then every figure inlined as a data URI."""
    verdict = (
        '<span class="verdict pass">both clearance rules hold at every time stamp</span>'
        if summary.passes
        else '<span class="verdict fail">a clearance rule is broken</span>'
    )
    parts = []
    for spec, data in figures:
        uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
        parts.append(
            f'<h2 id="{escape(spec.file)}">{escape(spec.title)}</h2>'
            f'<figure><img src="{uri}" alt="{escape(spec.title)}">'
            f"<figcaption>{escape(spec.caption)}</figcaption></figure>"
        )
    source_text = f" · from {escape(source)}" if source else ""
    shield_text = (
        ""
        if summary.shield_interventions is None
        else f'\n · <span id="shield-interventions">the anti-collision shield changed a command '
        f"at {summary.shield_interventions} steps</span>"
    )
    shield_note = (
        '\n<p class="note">The anti-collision shield guarded this plan: it changed a crane\'s '
        "command (slowed it, braked it or backed it off) at the steps counted above, shaded in "
        "the configuration and action figures.</p>"
        if summary.shielded
        else ""
    )
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>Lift report: {escape(summary.site)}</title>
<style>{_CSS}</style>
</head>
<body>
<main>
<h1>Lift report</h1>
<p class="meta">{escape(summary.site)}<br>method <b>{escape(summary.method)}</b>{source_text}
 · plan duration {summary.duration_s:.1f} s · {summary.n_stamps} time stamps checked
 · liftpath {escape(__version__)}{shield_text}</p>
<p>{verdict}</p>
<h2>Summary</h2>
{summary_table(summary)}
<p class="note">Duration runs from the crane's first time stamp to its set-down. The lower
bound is the fastest the lift could be with no obstacles: start to pick, then pick to place,
each axis at its speed and acceleration limits, the axes in parallel. Hook paths add the
straight distances between successive time stamps. Control effort sums the squared commands
(fractions of top speed) of the three drives over time: one drive at full speed for 10 s costs
10 s. Hoist work is the module's weight times every rise of the hook while it carries the module.
Clearances and rule verdicts come from the clearance engine, recomputed from the plan at every
time stamp; inside the pick and set-down corridors the load may meet its neighbours (the narrow,
documented exemption), so the least external clearance of a lift is usually found there. The
plan's own stored clearance timeline: {escape(summary.stored_timeline)}.</p>{shield_note}
{"".join(parts)}
</main>
</body>
</html>
"""
