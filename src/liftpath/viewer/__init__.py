"""The 3D viewer: a three.js page showing a site and a lift plan, served or exported.

``export_page(site, plan)`` returns one self-contained HTML page; ``liftpath view`` serves it on
localhost or writes it to a file (``liftpath.commands.view``). Importing this package is cheap:
the clearance engine loads only when a page is made.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from liftpath.liftplan import LiftPlan
    from liftpath.site.model import Site


def export_page(site: Site, plan: LiftPlan, source: str = "") -> str:
    """The viewer page for a plan on a site, with three.js, the scene and the plan inlined.

    >>> page = export_page(case_study(), scripted_plan(case_study()))
    """
    from liftpath.viewer.data import viewer_data
    from liftpath.viewer.page import render_page

    return render_page(viewer_data(site, plan, source))


__all__ = ["export_page"]
