"""liftpath: lifting-path planning for tower cranes that share a modular construction site."""

from liftpath.errors import LiftpathError, SiteError, UnreachableError

__version__ = "0.1.0"


def _register_gymnasium() -> None:
    """``gymnasium.make("liftpath/TowerCrane-v0")`` after ``import liftpath`` (imports no JAX)."""
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - Gymnasium is a dependency
        return
    if "liftpath/TowerCrane-v0" not in gymnasium.registry:
        gymnasium.register(
            id="liftpath/TowerCrane-v0",
            entry_point="liftpath.env.gym:TowerCraneEnv",
            vector_entry_point="liftpath.env.gym:TowerCraneVectorEnv",
        )


_register_gymnasium()

__all__ = ["LiftpathError", "SiteError", "UnreachableError", "__version__"]
