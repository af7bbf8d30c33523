"""The report's figures, one function each, drawn with matplotlib's Agg renderer (no display).

- ``paths_figure``: the lifting paths of the hooks in 3D and in plan (the paper's Figure 11)
- ``configuration_figure``: slew, trolley and hook depth over time per crane (Figure 12)
- ``actions_figure``: the slew, trolley and hoist commands over time per crane (Figure 13)
- ``clearance_figure``: external clearance per crane against the 0.6 m rule and internal
  clearance against the 2 m rule, over time

Every crane has one colour in every figure (the viewer's); pick and set-down events are vertical
lines, pick dashed and set-down dash-dotted. Where a plan was made with the anti-collision shield
(its tracks carry ``shielded`` flags), cyan bands in the configuration and action figures mark the
steps at which the shield changed the crane's command. ``png`` turns a figure into PNG bytes.
"""

from __future__ import annotations

import io
import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon
from matplotlib.ticker import FuncFormatter, NullFormatter
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from liftpath.liftplan import ClearanceTimeline, CraneTrack, LiftPlan, lifted_modules
from liftpath.report.metrics import hook_points, lift_span, storey_cycles
from liftpath.site.model import Module, Obstacle, Pose, Site
from liftpath.site.reach import hook_point_for

CRANE_COLOURS = ("#e09a00", "#d2451b", "#1e88e5", "#8e24aa")
"""the viewer's crane colours (TC1 amber, slightly darker on white paper, TC2 orange-red, ...)"""
KIND_COLOURS = {
    "building": "#cbc4b6",
    "module": "#a9c8e8",
    "core": "#8e9296",
    "truck": "#e39a4f",
    "site_object": "#8db27a",
}
EVENT_STYLE = {"pick": "--", "release": "-."}
EVENT_LABEL = {"pick": "pick", "release": "set-down"}
RULE_COLOUR = "#c62828"
CORRIDOR_COLOUR = "#c8e6c9"
SHIELD_COLOUR = "#b2ebf2"
"""the bands of shield interventions: a light tint of the viewer's shield cyan (#00acc1)"""
SHIELD_LABEL = "shield intervened"
DPI = 110


def crane_colour(site: Site, crane_id: str) -> str:
    """The crane's colour, by its place in the site."""
    return CRANE_COLOURS[site.crane_index(crane_id) % len(CRANE_COLOURS)]


def png(fig: Figure) -> bytes:
    """The figure as PNG bytes."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI, metadata={"Software": None})
    return buffer.getvalue()


def _title(track: CraneTrack) -> str:
    modules = lifted_modules(track)
    if len(modules) > 1:
        return f"{track.crane}: {len(modules)} modules, {modules[0]} first"
    return f"{track.crane}: module {track.module}" if track.module else f"{track.crane} (no lift)"


def _events(ax: object, track: CraneTrack, colour: str = "#37474f", label: bool = True) -> None:
    for e in track.events:
        ax.axvline(e.t, color=colour, ls=EVENT_STYLE[e.kind], lw=1.1, alpha=0.9, zorder=1)
        if label:
            ax.annotate(
                EVENT_LABEL[e.kind],
                (e.t, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(3, -3),
                textcoords="offset points",
                va="top",
                fontsize=8,
                color=colour,
            )


def _event_legend(colour: str = "#37474f") -> list[Line2D]:
    return [
        Line2D([], [], color=colour, ls=EVENT_STYLE[k], lw=1.1, label=EVENT_LABEL[k])
        for k in EVENT_STYLE
    ]


def shield_steps(track: CraneTrack) -> np.ndarray:
    """(T,) true at the stamps that start a step whose command the shield changed (the plan flags
    the stamp that ends it); all false where no shield ran."""
    if track.shielded is None:
        return np.zeros(len(track.t), bool)
    return np.r_[np.asarray(track.shielded, bool)[1:], False]


def _shield_bands(ax: object, track: CraneTrack) -> None:
    """Shade the steps at which the shield changed the crane's command."""
    _shade(ax, track.t, shield_steps(track), SHIELD_COLOUR, SHIELD_LABEL)


def _time_legend(track: CraneTrack) -> list[Line2D | Patch]:
    """The events, and the shield's bands where the track has any."""
    shield = [Patch(color=SHIELD_COLOUR, label=SHIELD_LABEL)] if shield_steps(track).any() else []
    return [*_event_legend(), *shield]


# FIGURE 11: LIFTING PATHS


def _corners(o: Obstacle) -> np.ndarray:
    """The 8 corners (8, 3) of an obstacle box: bottom four, then top four."""
    hx, hy, hz = 0.5 * np.asarray(o.size)
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    local = np.array([(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)])
    xy = local @ np.array([[c, s], [-s, c]]) + np.asarray(o.center[:2])
    z0, z1 = o.center[2] - hz, o.center[2] + hz
    return np.vstack([np.c_[xy, np.full(4, z0)], np.c_[xy, np.full(4, z1)]])


def _box_faces(o: Obstacle) -> list[np.ndarray]:
    p = _corners(o)
    sides = [[i, (i + 1) % 4, (i + 1) % 4 + 4, i + 4] for i in range(4)]
    return [p[[0, 1, 2, 3]], p[[4, 5, 6, 7]], *(p[f] for f in sides)]


def _module_outline(ax3: object, ax2: object, module: Module, pose: Pose, colour: str) -> None:
    """The module's box at a pose, outlined in the crane's colour in 3D and in plan."""
    x, y, z = pose.position
    box = Obstacle(
        id=module.id,
        kind="module",
        center=(x, y, z + 0.5 * module.size[2]),
        size=module.size,  # length along the pose's yaw
        yaw=pose.yaw,
    )
    p = _corners(box)
    for ring in (p[[0, 1, 2, 3, 0]], p[[4, 5, 6, 7, 4]]):
        ax3.plot(*ring.T, color=colour, lw=1.3)
    for i in range(4):
        ax3.plot(*p[[i, i + 4]].T, color=colour, lw=1.3)
    ax2.add_patch(Polygon(p[:4, :2], closed=True, fill=False, ec=colour, lw=1.6, zorder=4))


def _lift_points(site: Site, track: CraneTrack) -> tuple[np.ndarray, np.ndarray] | None:
    if track.module is None:
        return None
    crane, module = site.crane(track.crane), site.module(track.module)
    return (
        hook_point_for(crane, module, module.pick),
        hook_point_for(crane, module, module.place),
    )


def _path_segments(track: CraneTrack, hooks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The hook path split into loaded (pick to set-down) and empty parts, NaN between runs."""
    loaded = np.asarray(track.loaded, bool)
    # a step is loaded if it starts loaded; include the end point of each loaded run
    on = loaded | np.r_[False, loaded[:-1]]
    off = ~loaded | np.r_[False, ~loaded[:-1]]
    return np.where(on[:, None], hooks, np.nan), np.where(off[:, None], hooks, np.nan)


def paths_figure(site: Site, plan: LiftPlan) -> Figure:
    """The hook paths of every crane in 3D (left) and in plan (right), with the site's obstacles,
    each crane's mast and jib reach, and the pick and place points of each module."""
    fig = Figure(figsize=(14, 6.2), layout="constrained")
    grid = fig.add_gridspec(1, 2, width_ratios=(1.45, 1), wspace=0.08)
    ax3 = fig.add_subplot(grid[0], projection="3d")
    ax2 = fig.add_subplot(grid[1])
    fig.suptitle(f"Lifting paths of the hooks ({plan.method} plan)", fontsize=13)

    faces, colours = [], []
    for o in site.obstacles:
        for f in _box_faces(o):
            faces.append(f)
            colours.append(KIND_COLOURS.get(o.kind, "#bdbdbd"))
        ax2.add_patch(
            Polygon(
                _corners(o)[:4, :2],
                closed=True,
                facecolor=KIND_COLOURS.get(o.kind, "#bdbdbd"),
                edgecolor="#5f6368",
                lw=0.4,
                alpha=0.7,
                zorder=1,
            )
        )
    ax3.add_collection3d(
        Poly3DCollection(
            faces, facecolors=colours, edgecolors="#6d7278", linewidths=0.25, alpha=0.3
        )
    )
    lows = [_corners(o).min(0) for o in site.obstacles]
    highs = [_corners(o).max(0) for o in site.obstacles]

    handles: list[Line2D] = []
    for track in plan.cranes:
        crane = site.crane(track.crane)
        colour = crane_colour(site, track.crane)
        hooks = hook_points(crane, track)
        loaded, empty = _path_segments(track, hooks)
        bx, by = crane.base
        ax3.plot([bx, bx], [by, by], [0, crane.jib_height], color=colour, lw=4, alpha=0.8)
        ax3.plot(*empty.T, color=colour, lw=1.0, ls=(0, (3, 2)), alpha=0.9)
        ax3.plot(*loaded.T, color=colour, lw=2.6)
        ax2.plot(*empty[:, :2].T, color=colour, lw=1.0, ls=(0, (3, 2)), zorder=3)
        ax2.plot(*loaded[:, :2].T, color=colour, lw=2.6, zorder=3)
        ax2.add_patch(Circle((bx, by), 1.2, color=colour, zorder=4))
        ax2.add_patch(
            Circle((bx, by), crane.jib_length, fill=False, ec=colour, ls=":", lw=1.0, zorder=2)
        )
        ax2.annotate(
            f"{crane.id} mast",
            (bx, by),
            xytext=(6, -12),
            textcoords="offset points",
            fontsize=9,
            color=colour,
            weight="bold",
        )
        ax3.text(bx, by, crane.jib_height + 2, crane.id, color=colour, weight="bold")
        start = hooks[0]
        ax3.scatter(*start, color=colour, marker="o", s=30, edgecolor="black", depthshade=False)
        ax2.scatter(*start[:2], color=colour, marker="o", s=30, edgecolor="black", zorder=5)
        lows.append(hooks.min(0))
        highs.append(np.r_[hooks.max(0)[:2], crane.jib_height + 4])
        points = _lift_points(site, track)
        if track.module is not None:
            module = site.module(track.module)
            for pose in (module.pick, module.place):
                _module_outline(ax3, ax2, module, pose, colour)
        if points is not None:
            for point, marker, name in ((points[0], "^", "pick"), (points[1], "s", "place")):
                ax3.scatter(
                    *point, color=colour, marker=marker, s=70, edgecolor="black", depthshade=False
                )
                ax2.scatter(
                    *point[:2], color=colour, marker=marker, s=70, edgecolor="black", zorder=5
                )
                ax2.annotate(
                    f"{name} {track.module}",
                    point[:2],
                    xytext=(7, 5),
                    textcoords="offset points",
                    fontsize=8.5,
                    color="black",
                    zorder=6,
                )
        handles.append(Line2D([], [], color=colour, lw=2.6, label=f"{_title(track)}, loaded"))
        handles.append(
            Line2D([], [], color=colour, lw=1.0, ls=(0, (3, 2)), label=f"{track.crane}, empty hook")
        )
    marker = {"color": "white", "markeredgecolor": "black", "ls": ""}
    handles += [
        Line2D([], [], marker="o", ms=6, label="hook at start", **marker),
        Line2D([], [], marker="^", ms=8, label="pick point (hook)", **marker),
        Line2D([], [], marker="s", ms=7, label="place point (hook)", **marker),
    ]
    lo, hi = np.min(lows, 0), np.max(highs, 0)
    lo[2] = 0.0
    ax3.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(0, hi[2]))
    ax3.set_box_aspect(tuple(hi - lo), zoom=1.2)
    ax3.view_init(elev=24, azim=-62)
    ax3.set_xlabel("x east [m]")
    ax3.set_ylabel("y north [m]")
    ax3.set_zlabel("z [m]")
    ax3.text2D(0.5, 0.9, "3D view (site objects translucent)", transform=ax3.transAxes, ha="center")
    ax2.set_aspect("equal")
    ax2.set(xlim=(lo[0] - 2, hi[0] + 2), ylim=(lo[1] - 2, hi[1] + 2))
    ax2.set_xlabel("x east [m]")
    ax2.set_ylabel("y north [m]")
    ax2.set_title("Plan view (dotted circles: jib reach)", fontsize=10)
    ax2.grid(True, lw=0.3, alpha=0.5)
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=9, frameon=False)
    fig.get_layout_engine().set(rect=(0, 0.09, 1, 0.91))
    return fig


# FIGURE 12: CONFIGURATION OVER TIME

_Q_ROWS = (("slew φ [°]", 0), ("trolley radius r [m]", 1), ("hook depth h [m]", 2))
_A_ROWS = (("slew A_J [-]", 0), ("trolley A_T [-]", 1), ("hoist A_H [-]\n(+ lowers the hook)", 2))


def _time_grid(plan: LiftPlan, title: str, rows: int = 3) -> tuple[Figure, np.ndarray]:
    n = len(plan.cranes)
    fig = Figure(figsize=(6.4 * n, 2.2 * rows + 1.0), layout="constrained")
    axes = fig.subplots(rows, n, sharex=True, squeeze=False)
    fig.suptitle(title, fontsize=13)
    return fig, axes


def configuration_figure(site: Site, plan: LiftPlan) -> Figure:
    """Slew [°], trolley radius [m] and hook depth [m] over time, one column per crane, with the
    pick and set-down marked and the steps the shield changed shaded."""
    fig, axes = _time_grid(plan, "Configuration of each crane over time")
    for col, track in enumerate(plan.cranes):
        colour = crane_colour(site, track.crane)
        slew = np.degrees(np.unwrap(track.q[:, 0]))
        values = (slew, track.q[:, 1], track.q[:, 2])
        for row, (label, axis) in enumerate(_Q_ROWS):
            ax = axes[row, col]
            _shield_bands(ax, track)
            ax.plot(track.t, values[axis], color=colour, lw=1.8)
            _events(ax, track, label=row == 0)
            ax.set_ylabel(label)
            ax.grid(True, lw=0.3, alpha=0.6)
        axes[2, col].invert_yaxis()  # deeper hook lower on the page
        axes[2, col].set_ylabel("hook depth h [m]\n(below jib, down)")
        axes[0, col].set_title(_title(track), color=colour, weight="bold")
        axes[-1, col].set_xlabel("time [s]")
        axes[0, col].legend(handles=_time_legend(track), loc="lower right", fontsize=8)
    return fig


# FIGURE 13: ACTIONS OVER TIME


def actions_figure(site: Site, plan: LiftPlan) -> Figure:
    """The commands A_J (slew), A_T (trolley), A_H (hoist) in [-1, 1] over time, one column per
    crane; each is held over its time step, shaded where the shield changed it."""
    fig, axes = _time_grid(plan, "Action outputs of each crane over time (fraction of top speed)")
    for col, track in enumerate(plan.cranes):
        colour = crane_colour(site, track.crane)
        for row, (label, axis) in enumerate(_A_ROWS):
            ax = axes[row, col]
            _shield_bands(ax, track)
            ax.axhline(0, color="#9e9e9e", lw=0.6)
            ax.step(track.t, track.action[:, axis], where="post", color=colour, lw=1.5)
            _events(ax, track, label=row == 0)
            ax.set_ylim(-1.12, 1.12)
            ax.set_yticks([-1, -0.5, 0, 0.5, 1])
            ax.set_ylabel(label)
            ax.grid(True, lw=0.3, alpha=0.6)
        axes[0, col].set_title(_title(track), color=colour, weight="bold")
        axes[-1, col].set_xlabel("time [s]")
        axes[0, col].legend(handles=_time_legend(track), loc="lower right", fontsize=8)
    return fig


# CLEARANCES OVER TIME

_LOG_TICKS = (0.001, 0.01, 0.1, 0.6, 2, 5, 10, 20, 50, 100)


def _shade(ax: object, t: np.ndarray, mask: np.ndarray, colour: str, label: str) -> None:
    """Shade the spans where ``mask`` holds (each stamp stands for the step that follows it)."""
    edges = np.diff(np.r_[0, mask.astype(int), 0])
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    t_next = np.r_[t[1:], t[-1]]
    for k, (a, b) in enumerate(zip(starts, ends, strict=True)):
        ax.axvspan(t[a], t_next[b], color=colour, lw=0, zorder=0, label=label if k == 0 else None)


def _clearance_axis(ax: object, d: np.ndarray, rule: float) -> None:
    """A log scale (clearances matter most where small), symlog if a clearance is not positive
    (a penetration), with plain-number ticks that include the rule."""
    low = float(np.min(d))
    if low > 0:
        ax.set_yscale("log")
        bottom = min(low, rule) / 2
    else:
        ax.set_yscale("symlog", linthresh=0.01)
        bottom = low * 1.5 - 0.01
    top = max(float(np.max(d)), rule) * 1.6
    ax.set_ylim(bottom, top)
    ax.set_yticks([v for v in _LOG_TICKS if bottom <= v <= top] + ([0] if low <= 0 else []))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _label_least(ax: object, t: float, d: float, text: str) -> None:
    lo, hi = ax.get_xlim()
    right = t > lo + 0.6 * (hi - lo)  # label to the left of points on the right
    ax.annotate(
        text,
        (t, d),
        xytext=(-14 if right else 14, 22),
        textcoords="offset points",
        ha="right" if right else "left",
        fontsize=8.5,
        arrowprops={"arrowstyle": "->", "lw": 0.8},
        bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "#9e9e9e", "lw": 0.5},
        zorder=6,
    )


def _rule_line(ax: object, value: float, what: str) -> None:
    ax.axhline(value, color=RULE_COLOUR, lw=1.6, zorder=3, label=f"rule: {what} {value:g} m")
    ax.annotate(
        f"{value:g} m",
        (1.0, value),
        xycoords=("axes fraction", "data"),
        xytext=(-4, 3),
        textcoords="offset points",
        ha="right",
        fontsize=8.5,
        color=RULE_COLOUR,
        weight="bold",
    )


def clearance_figure(
    site: Site, plan: LiftPlan, timeline: ClearanceTimeline, corridor: np.ndarray
) -> Figure:
    """External clearance of each crane (its load, hook, rope and jibs against the site) against
    the minimum-clearance rule, and internal clearance of each pair against the separation rule,
    on log scales. The lift (pick to set-down) is drawn strong, the rest faint; ``corridor``
    (n, T) marks where a load hangs inside its pick or set-down corridor, where it may meet its
    neighbours; the least clearance outside the corridors is labelled."""
    tl = timeline
    n_ext, n_int = len(plan.cranes), len(tl.pairs)
    fig = Figure(figsize=(13.5, 2.9 * (n_ext + n_int) + 0.8), layout="constrained")
    axes = fig.subplots(n_ext + n_int, 1, sharex=True, squeeze=False)[:, 0]
    fig.suptitle("Clearances over time (clearance engine, every time stamp)", fontsize=13)
    limit = tl.min_clearance_m
    for ax, track in zip(axes, plan.cranes, strict=False):
        k = tl.crane_ids.index(track.crane)
        colour = crane_colour(site, track.crane)
        d = tl.external[k]
        span = lift_span(track)
        inside = (tl.t >= span[0] - 1e-9) & (tl.t <= span[1] + 1e-9) if span else tl.t < 0
        _shade(
            ax, tl.t, corridor[k], CORRIDOR_COLOUR, "load in a pick/set-down\ncorridor (may touch)"
        )
        ax.plot(tl.t, d, color=colour, lw=1.0, alpha=0.5, label="external clearance")
        ax.plot(tl.t, np.where(inside, d, np.nan), color=colour, lw=2.2, label="… pick to set-down")
        _rule_line(ax, limit, "min. clearance")
        bad = ~tl.external_ok[k]
        if bad.any():
            ax.scatter(tl.t[bad], d[bad], color=RULE_COLOUR, s=14, zorder=5, label="rule broken")
        _events(ax, track)
        free = inside & ~corridor[k]
        if free.any():
            i = np.flatnonzero(free)[int(np.argmin(d[free]))]
            _label_least(
                ax,
                tl.t[i],
                d[i],
                f"least outside the corridors {d[i]:.2f} m\n"
                f"({tl.external_part[k][i]} / {tl.nearest[k][i]})",
            )
        _clearance_axis(ax, d, limit)
        ax.set_ylabel("external clearance [m]")
        ax.set_title(f"External clearance, {_title(track)}", color=colour, weight="bold")
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.legend(
            handles=[*ax.get_legend_handles_labels()[0], *_event_legend()],
            fontsize=8.5,
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
        )
    sep = tl.min_crane_separation_m
    for p, pair in enumerate(tl.pairs):
        ax = axes[n_ext + p]
        d = tl.internal[p]
        ax.plot(tl.t, d, color="#37474f", lw=2.0, label="internal clearance")
        _rule_line(ax, sep, "separation")
        bad = ~tl.internal_ok[p]
        if bad.any():
            ax.scatter(tl.t[bad], d[bad], color=RULE_COLOUR, s=14, zorder=5, label="rule broken")
        for track in plan.cranes:
            if track.crane in pair:
                _events(ax, track, colour=crane_colour(site, track.crane), label=False)
        i = int(np.argmin(d))
        _label_least(
            ax, tl.t[i], d[i], f"least {d[i]:.2f} m ({' / '.join(tl.internal_parts[p][i])})"
        )
        _clearance_axis(ax, d, sep)
        ax.set_ylabel("internal clearance [m]")
        ax.set_title(f"Internal clearance, {pair[0]} / {pair[1]}", weight="bold")
        ax.grid(True, lw=0.3, alpha=0.6)
        events = [
            Line2D([], [], color=crane_colour(site, c), ls=EVENT_STYLE[kind], label=f"{c} {word}")
            for c in pair
            if any(t.crane == c for t in plan.cranes)
            for kind, word in EVENT_LABEL.items()
        ]
        ax.legend(
            handles=[*ax.get_legend_handles_labels()[0], *events],
            fontsize=8.5,
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
        )
    axes[-1].set_xlabel("time [s]")
    return fig


WAIT_COLOUR = "#b0bec5"


def gantt_figure(site: Site, plan: LiftPlan) -> Figure:
    """A storey's Gantt chart: one row per crane, each lift a bar from setting off to the pick
    (light) and from the pick to the set-down (strong, labelled with the module), waits grey."""
    cycles = {track.crane: storey_cycles(site, track) for track in plan.cranes}
    fig = Figure(figsize=(12.8, 1.2 + 0.9 * len(cycles)), layout="constrained")
    ax = fig.subplots()
    for row, (crane, own) in enumerate(cycles.items()):
        colour = crane_colour(site, crane)
        for c in own:
            bars = [
                ((c.free_s, c.start_s - c.free_s), WAIT_COLOUR, None),
                ((c.start_s, c.pick_s - c.start_s), colour, 0.35),
                ((c.pick_s, c.release_s - c.pick_s), colour, 1.0),
            ]
            for (x, width), face, alpha in bars:
                if width > 1e-6:
                    ax.broken_barh([(x, width)], (row - 0.35, 0.7), color=face, alpha=alpha)
            ax.text(
                0.5 * (c.pick_s + c.release_s),
                row,
                c.module,
                ha="center",
                va="center",
                fontsize=7,
                rotation=90 if c.release_s - c.pick_s < 40 else 0,
            )
    ax.set_yticks(range(len(cycles)), list(cycles))
    ax.invert_yaxis()
    ax.set_xlabel("time [s]")
    ax.set_xlim(0.0, max([c[-1].release_s for c in cycles.values() if c] + [1.0]))
    ax.grid(axis="x", alpha=0.3)
    ax.legend(
        handles=[
            Patch(color="#78909c", alpha=0.35, label="to the pick"),
            Patch(color="#78909c", label="carrying the module to its set-down"),
            Patch(color=WAIT_COLOUR, label="waiting for the other crane"),
        ],
        loc="upper center",
        bbox_to_anchor=(0.5, -0.25),
        ncols=3,
        frameon=False,
    )
    fig.suptitle(f"{plan.site}: the storey's lifts", fontsize=13)
    return fig
