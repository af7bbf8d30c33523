"""The ``liftpath`` command line.

Every command that meets bad input prints one line, ``liftpath: error: <what is wrong>``, on
standard error and exits with status 2.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from liftpath.commands import train as train_commands
from liftpath.commands.demos import demos_app
from liftpath.commands.ifc import site_from_ifc_command
from liftpath.commands.plan import benchmark_command, plan_command, plan_storey_command
from liftpath.commands.report import report as report_command
from liftpath.commands.view import view as view_command
from liftpath.errors import LiftpathError
from liftpath.files import atomic_write

app = typer.Typer(
    help="Plan the lifting paths of tower cranes that share a modular construction site.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
site_app = typer.Typer(help="Site files: write, check and describe them.", no_args_is_help=True)
app.add_typer(site_app, name="site")
site_app.command("from-ifc")(site_from_ifc_command)
app.command("view")(view_command)
app.command("report")(report_command)
app.command("plan")(plan_command)
app.command("plan-storey")(plan_storey_command)
app.command("benchmark")(benchmark_command)
app.command("train")(train_commands.train_command)
app.command("evaluate")(train_commands.evaluate_command)
app.command("export-onnx")(train_commands.export_onnx_command)
app.add_typer(demos_app, name="demos")
console = Console(width=max(Console().width, 120))

SiteArg = Annotated[
    Path | None,
    typer.Argument(help="site file (JSON or YAML); the embedded case study if left out"),
]


def load_site_or_default(path: Path | None) -> object:
    """A site file, or the embedded case study."""
    from liftpath.site import load_site
    from liftpath.site.casestudy import case_study

    return case_study() if path is None else load_site(path)


@site_app.command("schema")
def site_schema(
    output: Annotated[Path | None, typer.Option("-o", "--output", help="write here")] = None,
) -> None:
    """Print (or write) the JSON Schema of liftpath-site/1 files."""
    from liftpath.files import atomic_write
    from liftpath.site import SITE_SCHEMA

    text = json.dumps(SITE_SCHEMA, indent=2) + "\n"
    if output is None:
        sys.stdout.write(text)
    else:
        atomic_write(output, text)


@site_app.command("validate")
def site_validate(file: Annotated[Path, typer.Argument(help="site file to check")]) -> None:
    """Check a site file: schema, units, references, reach, load chart, crane stagger."""
    from liftpath.site import load_site

    site = load_site(file)
    console.print(
        f"{file}: ok: {site.name} ({len(site.cranes)} cranes, {len(site.obstacles)} obstacles, "
        f"{len(site.modules)} modules)",
        highlight=False,
    )


@site_app.command("casestudy")
def site_casestudy(
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help="site file to write (.yaml/.json)")
    ] = None,
    storey: Annotated[int, typer.Option(help="storey in progress (1-42)")] = 7,
    ifc: Annotated[Path | None, typer.Option("--ifc", help="IFC4 model to write")] = None,
) -> None:
    """Write the embedded case-study site (storey 7 in progress by default)."""
    from liftpath.site import save_site
    from liftpath.site.casestudy import STOREYS, case_study

    if not 1 <= storey <= STOREYS:
        raise LiftpathError(f"--storey: must be 1-{STOREYS}, got {storey}")
    if output is None and ifc is None:
        raise LiftpathError("give -o SITE, --ifc MODEL.ifc or both")
    site = case_study(storey)
    if output is not None:
        save_site(site, output)
        console.print(f"wrote {output}", highlight=False)
    if ifc is not None:
        from liftpath.site.ifc_export import write_site_ifc

        write_site_ifc(site, ifc)
        console.print(f"wrote {ifc}", highlight=False)


def parse_configuration(text: str, crane_ids: tuple[str, ...]) -> tuple[str, np.ndarray]:
    """``"TC1=30,20,10"`` (slew deg, trolley m, hook depth m) -> ("TC1", q in SI)."""
    name, sep, values = text.partition("=")
    parts = values.split(",")
    if not sep or len(parts) != 3:
        raise LiftpathError(f"--q {text!r}: expected CRANE=SLEW_DEG,TROLLEY_M,HOOK_M")
    if name not in crane_ids:
        raise LiftpathError(
            f"--q {text!r}: unknown crane {name!r} (cranes: {', '.join(crane_ids)})"
        )
    try:
        slew, trolley, hook = (float(p) for p in parts)
    except ValueError:
        raise LiftpathError(f"--q {text!r}: values must be numbers") from None
    if not all(math.isfinite(v) for v in (slew, trolley, hook)):
        raise LiftpathError(f"--q {text!r}: values must be finite")
    return name, np.array([math.radians(slew), trolley, hook])


def _check_in_ranges(site: object, q: np.ndarray) -> None:
    for crane, (_, r, h) in zip(site.cranes, q, strict=True):
        (r0, r1), (h0, h1) = crane.trolley_range, crane.hook_range
        if not r0 <= r <= r1:
            raise LiftpathError(f"--q {crane.id}: trolley {r:g} m is outside {r0:g}-{r1:g} m")
        if not h0 <= h <= h1:
            raise LiftpathError(f"--q {crane.id}: hook depth {h:g} m is outside {h0:g}-{h1:g} m")


def print_clearance(report: dict) -> None:
    """The clearance report as tables."""
    table = Table(title=f"External clearance (rule {report['rules']['min_clearance_m']} m)")
    for column in (
        "crane",
        "slew°",
        "trolley m",
        "hook m",
        "load",
        "clearance m",
        "nearest",
        "part",
        "rule",
    ):
        table.add_column(column)
    for c in report["cranes"]:
        q = c["q"]
        table.add_row(
            c["id"],
            f"{q['slew_deg']:.1f}",
            f"{q['trolley_m']:.2f}",
            f"{q['hook_m']:.2f}",
            c["module"] or "-",
            f"{c['external_clearance_m']:.3f}",
            c["nearest_obstacle"],
            c["closest_part"],
            "[green]ok[/]" if c["external_ok"] else "[red]VIOLATED[/]",
        )
    console.print(table)
    if report["internal"]:
        sep = report["rules"]["min_crane_separation_m"]
        table = Table(title=f"Internal clearance (rule {sep} m)")
        for column in ("cranes", "clearance m", "parts", "rule"):
            table.add_column(column)
        for p in report["internal"]:
            table.add_row(
                " / ".join(p["cranes"]),
                f"{p['clearance_m']:.3f}",
                " / ".join(p["parts"]),
                "[green]ok[/]" if p["ok"] else "[red]VIOLATED[/]",
            )
        console.print(table)
    console.print(f"verdict: {report['verdict']}", highlight=False)


@app.command("clearance")
def clearance_command(
    site_file: SiteArg = None,
    q: Annotated[
        list[str] | None,
        typer.Option("--q", help="CRANE=SLEW_DEG,TROLLEY_M,HOOK_M; cranes left out stay at start"),
    ] = None,
    loaded: Annotated[
        list[str] | None, typer.Option(help="crane carrying its current module (repeatable)")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
) -> None:
    """Clearances and rule verdicts for a configuration of every crane."""
    from liftpath.scene import Scene, clearance_report

    site = load_site_or_default(site_file)
    scene = Scene.from_site(site)
    config = np.array([c.start for c in site.cranes], float)
    for text in q or []:
        name, value = parse_configuration(text, scene.crane_ids)
        config[scene.crane_ids.index(name)] = value
    _check_in_ranges(site, config)
    carrying = np.zeros(len(scene.crane_ids), bool)
    for name in loaded or []:
        if name not in scene.crane_ids:
            raise LiftpathError(f"--loaded: unknown crane {name!r}")
        k = scene.crane_ids.index(name)
        if scene.lift_modules[k] is None:
            raise LiftpathError(f"--loaded {name}: the crane has no current lift")
        carrying[k] = True
    report = clearance_report(scene, config, carrying)
    if as_json:
        sys.stdout.write(json.dumps(report, indent=2) + "\n")
    else:
        print_clearance(report)


@app.command("demo")
def demo(
    out: Annotated[Path, typer.Option("-o", "--out", help="output folder")] = Path("out"),
) -> None:
    """The main job: the case-study site, both lifts planned with the bundled policies (their
    ONNX models on onnxruntime), the plan, its report and the 3D viewer file, and a summary."""
    from liftpath.evaluate.run import run_method
    from liftpath.liftplan import save_plan
    from liftpath.plan.lift import PlanConfig
    from liftpath.plan.rl import load_policy
    from liftpath.report.build import build_report, write_report
    from liftpath.scene import Scene, clearance_report
    from liftpath.site import save_site
    from liftpath.site.casestudy import case_study
    from liftpath.viewer import export_page

    site = case_study()
    path = save_site(site, out / "casestudy.site.yaml")
    console.print(f"[bold]{site.name}[/]")
    console.print(
        f"wrote {path}: {len(site.cranes)} cranes, {len(site.obstacles)} obstacles, "
        f"{len(site.modules)} modules to lift; current lifts {', '.join(site.current_lifts)}",
        highlight=False,
    )
    print_clearance(
        clearance_report(Scene.from_site(site), np.array([c.start for c in site.cranes]))
    )

    policy = load_policy("bundled", len(site.cranes))
    result = run_method(site, tuple(site.current_lifts), "rl", PlanConfig(), {"policy": policy})
    plan_path = save_plan(result.plan, out / "casestudy.plan.json")
    report = write_report(build_report(site, result.plan, str(plan_path)), out / "report")
    viewer = atomic_write(
        out / "casestudy.viewer.html", export_page(site, result.plan, str(plan_path))
    )
    m = result.plan.metrics
    console.print(
        "planned both lifts with the bundled policies (TowerCrane1.onnx, TowerCrane2.onnx on "
        f"onnxruntime): "
        f"{'both lifts done' if result.ok else 'FAILED: ' + result.reason}",
        highlight=False,
    )
    for key in ("duration_s", "min_external_clearance_m", "min_internal_clearance_m"):
        if key in m:
            console.print(f"  {key}: {m[key]:.2f}", highlight=False)
    console.print(f"wrote {plan_path}, {report}, {viewer}", highlight=False)
    if not result.ok:
        raise typer.Exit(1)


def use_compilation_cache() -> Path | None:
    """Keep JAX's compiled programs on disk, so that a second run skips XLA compilation.

    ``LIFTPATH_COMPILATION_CACHE`` names the folder (``off``: no cache); the default is
    ``$XDG_CACHE_HOME/liftpath/jax`` (``~/.cache/liftpath/jax``).
    """
    import os

    import jax

    setting = os.environ.get("LIFTPATH_COMPILATION_CACHE", "")
    if setting == "off":
        return None
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    folder = Path(setting) if setting else base / "liftpath" / "jax"
    jax.config.update("jax_compilation_cache_dir", str(folder))
    # every program, the small ones too: a stage's set-up compiles about 200 of them (3-5 s)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return folder


def use_host_devices() -> int | None:
    """Make each CPU core a JAX device of its own, so that ``liftpath train`` splits its
    environments over the cores (``learn.ppo``: 1.1-1.2x the update calls' steps/s on two cores
    against XLA's own split of each kernel). One-device programs run as before.

    ``JAX_NUM_CPU_DEVICES`` (or XLA_FLAGS' ``--xla_force_host_platform_device_count``) chooses
    another count; nothing changes once JAX has started (liftpath called in-process)."""
    import os

    import jax
    from jax._src import xla_bridge

    chosen = "JAX_NUM_CPU_DEVICES" in os.environ or "device_count" in os.environ.get(
        "XLA_FLAGS", ""
    )
    if chosen or xla_bridge.backends_are_initialized():
        return None
    cores = len(os.sched_getaffinity(0))
    jax.config.update("jax_num_cpu_devices", cores)
    return cores


def main() -> None:
    """Entry point: run the app, turning bad input into one line and exit status 2."""
    use_compilation_cache()
    use_host_devices()
    try:
        app()
    except LiftpathError as e:
        Console(stderr=True).print(
            f"liftpath: error: {e}", highlight=False, markup=False, soft_wrap=True
        )
        sys.exit(2)
