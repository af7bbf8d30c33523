"""VA-OBB clearance geometry.

``box_distance(a, b)`` takes boxes of shape (..., 7) = (cx, cy, cz, hx, hy, hz, yaw), NumPy or JAX,
broadcasts them and returns signed distances: exact where apart, minus the penetration depth where
they overlap. NumPy in gives NumPy out.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from liftpath.geometry import kernels
from liftpath.geometry.reference import box_distance_reference

_box_distance_jit = jax.jit(kernels.box_distance)


def box_distance(a: np.ndarray | jax.Array, b: np.ndarray | jax.Array) -> np.ndarray | jax.Array:
    """Signed distance [m] between VA-OBBs of shape (..., 7), broadcasting; see the module doc."""
    if isinstance(a, jax.Array) or isinstance(b, jax.Array):
        return kernels.box_distance(jnp.asarray(a), jnp.asarray(b))
    return np.asarray(_box_distance_jit(np.asarray(a, np.float32), np.asarray(b, np.float32)))


__all__ = ["box_distance", "box_distance_reference"]
