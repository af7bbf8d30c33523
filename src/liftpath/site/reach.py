"""Where a crane of the site reaches: its hook point at a configuration, the configuration that
puts the hook at a point, and the hook point of a hanging module (plain NumPy, for validation,
import and task set-up; the jitted kinematics are ``liftpath.crane.kinematics``)."""

from __future__ import annotations

import numpy as np

from liftpath.errors import UnreachableError
from liftpath.site.model import Crane, Module, Pose


def forward_kinematics(crane: Crane, q: tuple[float, float, float]) -> np.ndarray:
    """Hook point (3,) of one crane at configuration q."""
    phi, r, h = q
    bx, by = crane.base
    return np.array([bx + r * np.cos(phi), by + r * np.sin(phi), crane.jib_height - h])


def inverse_kinematics(crane: Crane, point: tuple[float, float, float]) -> np.ndarray:
    """The configuration q (3,) that puts the hook at ``point``; UnreachableError if none does."""
    x, y, z = (float(v) for v in point)
    dx, dy = x - crane.base[0], y - crane.base[1]
    r, h = float(np.hypot(dx, dy)), crane.jib_height - z
    (r_min, r_max), (h_min, h_max) = crane.trolley_range, crane.hook_range
    if not r_min - 1e-6 <= r <= r_max + 1e-6:
        raise UnreachableError(
            f"crane {crane.id} cannot reach ({x:.2f}, {y:.2f}, {z:.2f}): radius {r:.2f} m is "
            f"outside its trolley range {r_min:g}-{r_max:g} m"
        )
    if not h_min - 1e-6 <= h <= h_max + 1e-6:
        raise UnreachableError(
            f"crane {crane.id} cannot reach ({x:.2f}, {y:.2f}, {z:.2f}): hook depth {h:.2f} m is "
            f"outside its hook range {h_min:g}-{h_max:g} m"
        )
    return np.array([np.arctan2(dy, dx), r, h])


def hook_point_for(crane: Crane, module: Module, pose: Pose) -> np.ndarray:
    """Where the hook is when ``module`` hangs from ``crane`` standing at ``pose``."""
    x, y, z = pose.position
    return np.array([x, y, z + module.size[2] + crane.geometry.rigging_height])
