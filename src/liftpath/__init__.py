"""liftpath: lifting-path planning for tower cranes that share a modular construction site."""

from liftpath.errors import LiftpathError, SiteError, UnreachableError

__version__ = "0.1.0"

__all__ = ["LiftpathError", "SiteError", "UnreachableError", "__version__"]
