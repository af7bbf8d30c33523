"""The site model, its files, their validation and the embedded case study.

The model is imported eagerly; the file functions load on first use, so that importing the model
does not bring in JSON Schema and YAML.
"""

from importlib import import_module
from typing import Any

from liftpath.site.model import Crane, CraneGeometry, Module, Obstacle, Pose, Rules, Site
from liftpath.site.schema import FORMAT, SITE_SCHEMA

_LAZY = {
    "load_site": "liftpath.site.io",
    "save_site": "liftpath.site.io",
    "site_from_dict": "liftpath.site.io",
    "site_to_dict": "liftpath.site.io",
    "validate_site": "liftpath.site.validate",
    "case_study": "liftpath.site.casestudy",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'liftpath.site' has no attribute {name!r}")


__all__ = [
    "FORMAT",
    "SITE_SCHEMA",
    "Crane",
    "CraneGeometry",
    "Module",
    "Obstacle",
    "Pose",
    "Rules",
    "Site",
    *_LAZY,
]
