"""``liftpath site from-ifc``: the command, registered on the ``site`` group in ``liftpath.cli``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from liftpath.errors import LiftpathError


def _names(values: list[str] | None) -> tuple[str, ...]:
    """Repeatable options that also take comma-separated lists."""
    return tuple(v.strip() for text in values or [] for v in text.split(",") if v.strip())


def site_from_ifc_command(
    model: Annotated[Path, typer.Argument(help="IFC model (IFC2X3, IFC4 or IFC4X3, .ifc)")],
    output: Annotated[
        Path, typer.Option("-o", "--output", help="site file to write (.yaml/.json)")
    ],
    cranes: Annotated[
        Path | None,
        typer.Option(
            help="cranes file (cranes, optional truck_bays); placed automatically if left out"
        ),
    ] = None,
    classes: Annotated[
        list[str] | None,
        typer.Option(help="IFC classes that become obstacles (default: every building element)"),
    ] = None,
    exclude_classes: Annotated[
        list[str] | None, typer.Option(help="IFC classes left out (with their subclasses)")
    ] = None,
    module_class: Annotated[
        list[str] | None, typer.Option(help="elements of this IFC class are modules to lift")
    ] = None,
    module_property: Annotated[
        list[str] | None,
        typer.Option(help="PSET.PROP=VALUE or PSET.PROP: matching elements are modules to lift"),
    ] = None,
    module_id: Annotated[
        list[str] | None, typer.Option(help="GlobalId of a module to lift (repeatable)")
    ] = None,
    built_up_to: Annotated[
        str | None,
        typer.Option(
            help="storey number or name: storeys up to it stand, the next is the work front "
            "(default: the storey below the lowest module; all storeys if there are no modules)"
        ),
    ] = None,
    merge_tolerance: Annotated[
        float,
        typer.Option(
            help="merge boxes that reach at most this far beyond their elements (m); 0: never"
        ),
    ] = 0.05,
    module_density: Annotated[
        float,
        typer.Option(help="module mass per m³ of its box where the model states none (kg/m³)"),
    ] = 250.0,
    jobs: Annotated[
        int | None, typer.Option(help="geometry threads (default: every available core)")
    ] = None,
    timeout: Annotated[
        float, typer.Option(help="stop reading the model after this many seconds")
    ] = 300.0,
) -> None:
    """Build a site file from an IFC model: obstacles, modules to lift, and two cranes."""
    from liftpath.site.ifc import ImportOptions, site_from_ifc
    from liftpath.site.io import save_site

    for name, value, least in (
        ("--merge-tolerance", merge_tolerance, 0.0),
        ("--module-density", module_density, 1e-9),
        ("--timeout", timeout, 1e-9),
    ):
        if not math.isfinite(value) or value < least:
            raise LiftpathError(
                f"{name}: must be a finite number {'>= 0' if least == 0 else '> 0'}, got {value}"
            )
    if jobs is not None and jobs < 1:
        raise LiftpathError(f"--jobs: must be >= 1, got {jobs}")
    options = ImportOptions(
        classes=_names(classes),
        exclude_classes=_names(exclude_classes),
        module_classes=_names(module_class),
        module_properties=tuple(module_property or ()),
        module_ids=_names(module_id),
        built_up_to=built_up_to,
        merge_tolerance=merge_tolerance,
        module_density=module_density,
        jobs=jobs,
        timeout_s=timeout,
    )
    result = site_from_ifc(model, options, cranes)
    save_site(result.site, output)
    m, site = result.model, result.site
    typer.echo(
        f"{model}: {m.schema}, length unit {m.length_unit}, {len(m.storeys)} storeys, "
        f"{len(m.elements)} elements with geometry ({m.without_geometry} without)"
    )
    if result.cranes_placed:
        typer.echo(f"placed cranes: {result.cranes_placed}")
    from_model = sum(o.ifc_class is not None for o in site.obstacles)
    typer.echo(
        f"wrote {output}: {from_model} obstacles from {result.boxes} element boxes (merged within "
        f"{merge_tolerance:g} m) + {len(site.obstacles) - from_model} truck trailers, "
        f"{len(site.modules)} modules to lift, {result.left_out} elements not built yet"
    )
