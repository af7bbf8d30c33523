"""Tower-crane kinematics in q = (slew φ, trolley radius r, hook depth h).

Hook point (the bottom of the hook block, where the slings hang) =
``(bx + r cos φ, by + r sin φ, z_jib − h)``. Array functions take ``CraneParams`` and
configurations of shape (n_cranes, 3) and are pure JAX; the single-crane helpers at the end take a
``Crane`` and work in plain Python for site validation and task set-up.
"""

from __future__ import annotations

import chex
import jax.numpy as jnp
import numpy as np

from liftpath.crane.params import CraneParams
from liftpath.errors import UnreachableError
from liftpath.site.model import Crane, Module, Pose


def wrap_angle(angle: chex.Array) -> chex.Array:
    """Angle wrapped to [-π, π)."""
    return (angle + jnp.pi) % (2 * jnp.pi) - jnp.pi


def hook_position(p: CraneParams, q: chex.Array) -> chex.Array:
    """Hook points (n, 3) for configurations q (n, 3)."""
    phi, r, h = q[..., 0], q[..., 1], q[..., 2]
    x = p.base[..., 0] + r * jnp.cos(phi)
    y = p.base[..., 1] + r * jnp.sin(phi)
    return jnp.stack([x, y, p.jib_z - h], -1)


def clamp_configuration(p: CraneParams, q: chex.Array) -> chex.Array:
    """q with trolley and hook depth clamped to their ranges and slew wrapped."""
    q = jnp.clip(q, p.q_min, p.q_max)
    return q.at[..., 0].set(wrap_angle(q[..., 0]))


def step_motion(
    p: CraneParams, q: chex.Array, v: chex.Array, action: chex.Array, dt: float
) -> tuple[chex.Array, chex.Array]:
    """Advance the drives by one control step.

    ``action`` in [-1, 1] commands a fraction of each axis's top speed; the actual velocity moves
    toward it no faster than the axis's acceleration limit. Trolley and hook stop at their end
    stops. Returns the new configuration and velocity, both (n, 3).
    """
    target = jnp.clip(action, -1.0, 1.0) * p.v_max
    dv = jnp.clip(target - v, -p.a_max * dt, p.a_max * dt)
    v_new = v + dv
    q_free = q + 0.5 * (v + v_new) * dt
    q_new = clamp_configuration(p, q_free)
    at_stop = jnp.logical_or(q_free <= p.q_min, q_free >= p.q_max)
    return q_new, jnp.where(at_stop, 0.0, v_new)


def capacity(p: CraneParams, radius: chex.Array) -> chex.Array:
    """Rated load [kg] at trolley radius (n,), 0 beyond the chart's last radius."""

    def one(r: chex.Array, radii: chex.Array, caps: chex.Array) -> chex.Array:
        return jnp.where(r <= radii[-1] + 1e-6, jnp.interp(r, radii, caps), 0.0)

    return jnp.vectorize(one, signature="(),(k),(k)->()")(radius, p.chart_radius, p.chart_capacity)


def within(point: chex.Array, target: chex.Array, distance: chex.Array) -> chex.Array:
    """Attach/release rule: true where the hook is within ``distance`` of the target point."""
    return jnp.linalg.norm(point - target, axis=-1) <= distance


# Single-crane helpers (plain Python, used for validation and task set-up)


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
