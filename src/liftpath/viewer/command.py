"""``liftpath view``: the viewer for a lift plan, served on localhost or exported to one file."""

from __future__ import annotations

import webbrowser
from pathlib import Path
from typing import Annotated

import typer


def view(
    plan_file: Annotated[
        Path | None,
        typer.Argument(
            metavar="PLAN",
            help="lift plan (liftpath-plan/1 JSON); the scripted demonstration if left out",
            show_default=False,
        ),
    ] = None,
    site_file: Annotated[
        Path | None,
        typer.Option(
            "--site", help="site file the plan is for; the embedded case study if left out"
        ),
    ] = None,
    export: Annotated[
        Path | None,
        typer.Option("--export", help="write one self-contained HTML file here instead of serving"),
    ] = None,
    no_open: Annotated[bool, typer.Option("--no-open", help="serve, but open no browser")] = False,
    port: Annotated[
        int, typer.Option(min=0, max=65535, help="port on 127.0.0.1 (0: any free port)")
    ] = 0,
) -> None:
    """Show a lift plan in 3D in the browser: both cranes, the site, clearances over time."""
    from liftpath.errors import LiftpathError
    from liftpath.files import atomic_write
    from liftpath.liftplan import check_plan_fits_site, load_plan, scripted_plan
    from liftpath.site import load_site
    from liftpath.site.casestudy import case_study
    from liftpath.viewer import export_page
    from liftpath.viewer.serve import make_server, server_url

    site = case_study() if site_file is None else load_site(site_file)
    plan = scripted_plan(site) if plan_file is None else load_plan(plan_file)
    source = "scripted demonstration" if plan_file is None else plan_file.name
    try:
        check_plan_fits_site(site, plan)
    except LiftpathError as e:
        where = plan_file if plan_file is not None else "plan"
        hint = "" if site_file is not None else " (give its site with --site)"
        raise LiftpathError(f"{where}: {e}{hint}") from None
    page = export_page(site, plan, source)
    if export is not None:
        try:
            atomic_write(export, page)
        except OSError as e:
            raise LiftpathError(f"--export {export}: cannot write: {e.strerror or e}") from None
        typer.echo(f"wrote {export} ({len(page) / 1e6:.1f} MB): open it in any browser")
        return
    try:
        server = make_server(page, port=port)
    except OSError as e:
        raise LiftpathError(f"--port {port}: cannot listen on 127.0.0.1: {e.strerror}") from None
    url = server_url(server)
    typer.echo(f"serving the viewer at {url} (Ctrl-C stops)", nl=True)
    if not no_open:
        webbrowser.open(url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
