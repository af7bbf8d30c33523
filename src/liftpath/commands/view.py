"""``liftpath view``: the viewer for a lift plan, served on localhost or exported to one file."""

from __future__ import annotations

import webbrowser
from pathlib import Path
from typing import Annotated

import typer

from liftpath.commands.args import PlanArg, PlanSiteOption, site_and_plan


def view(
    plan_file: PlanArg = None,
    site_file: PlanSiteOption = None,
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
    from liftpath.viewer import export_page
    from liftpath.viewer.serve import make_server, server_url

    site, plan, source = site_and_plan(plan_file, site_file)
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
