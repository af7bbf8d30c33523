"""One self-contained HTML page: the viewer's code, three.js and the data, all inlined.

The JavaScript modules travel as ``data:`` URLs in an import map, so the page needs no server and
no network: it opens from disk (``file://``) as well as from ``liftpath view``'s local server.
three.js is vendored unmodified under ``assets/vendor/three`` (see its ``VENDOR.md``); the one
relative import inside ``three.module.js`` is pointed at the bare name ``three/core``, because a
module loaded from a ``data:`` URL cannot resolve a relative name.
"""

from __future__ import annotations

import base64
import html
import json
from functools import cache
from importlib import resources
from typing import Any

ASSETS = resources.files("liftpath.viewer") / "assets"
CORE_IMPORT = "from './three.core.js'"


def asset_text(name: str) -> str:
    """The text of a file under ``assets/``."""
    return (ASSETS / name).read_text(encoding="utf-8")


def _data_url(source: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode(source.encode()).decode("ascii")


@cache
def import_map() -> str:
    """The import map that resolves every module the viewer imports to an inlined data URL."""
    module = asset_text("vendor/three/three.module.js")
    if CORE_IMPORT not in module:
        raise RuntimeError("vendored three.module.js: its import of three.core.js has changed")
    imports = {
        "three": _data_url(module.replace(CORE_IMPORT, "from 'three/core'")),
        "three/core": _data_url(asset_text("vendor/three/three.core.js")),
        "three/addons/controls/OrbitControls.js": _data_url(
            asset_text("vendor/three/OrbitControls.js")
        ),
        "liftpath/cranes.js": _data_url(asset_text("cranes.js")),
    }
    return json.dumps({"imports": imports})


def _script_json(data: Any) -> str:
    """JSON safe inside a <script> element (no ``</`` or ``<!--`` in it)."""
    text = json.dumps(data, allow_nan=False, separators=(",", ":"))
    return text.replace("</", "<\\/").replace("<!--", "<\\!--")


def render_page(data: dict[str, Any]) -> str:
    """The viewer page for ``viewer_data(...)``: one HTML string with everything inlined."""
    viewer = asset_text("viewer.js")
    if "</script" in viewer.lower():
        raise RuntimeError("viewer.js must not contain '</script'")
    parts = {
        "<!--LIFTPATH:TITLE-->": html.escape(f"liftpath viewer: {data['site']['name']}"),
        "<!--LIFTPATH:CSS-->": asset_text("viewer.css"),
        "<!--LIFTPATH:IMPORTMAP-->": import_map(),
        "<!--LIFTPATH:DATA-->": _script_json(data),
        "<!--LIFTPATH:VIEWER-->": viewer,
    }
    page = asset_text("index.html")
    for marker, text in parts.items():
        if marker not in page:
            raise RuntimeError(f"index.html: marker {marker} missing")
        page = page.replace(marker, text)
    return page
