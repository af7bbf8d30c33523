"""Tower-crane kinematics in q = (slew φ, trolley radius r, hook depth h).

Hook point (the bottom of the hook block, where the slings hang) =
``(bx + r cos φ, by + r sin φ, z_jib − h)``. The functions take ``CraneParams`` and
configurations of shape (n_cranes, 3) and are pure JAX. The plain-NumPy helpers for one
``Crane`` of a site (forward and inverse kinematics, a module's hook point) are
``liftpath.site.reach``.
"""

from __future__ import annotations

import chex
import jax.numpy as jnp

from liftpath.crane.params import CraneParams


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
