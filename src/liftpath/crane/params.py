"""Cranes as arrays: every field has the cranes as its leading axis, ready for jit and vmap."""

from __future__ import annotations

from collections.abc import Sequence

import chex
import jax.numpy as jnp
import numpy as np

from liftpath.site.model import Crane

GEOMETRY_FIELDS = (
    "mast_width",
    "jib_width",
    "jib_depth",
    "counterweight_drop",
    "trolley_length",
    "trolley_height",
    "hook_block_height",
    "rigging_height",
)


@chex.dataclass(frozen=True)
class CraneParams:
    base: chex.Array  # (n, 2) mast axis x, y [m]
    jib_z: chex.Array  # (n,) z of the jib's bottom chord [m]
    jib_length: chex.Array  # (n,) [m]
    counter_jib_length: chex.Array  # (n,) [m]
    q_min: chex.Array  # (n, 3) slew [rad] (-inf), trolley [m], hook depth [m]
    q_max: chex.Array  # (n, 3) slew [rad] (+inf), trolley [m], hook depth [m]
    v_max: chex.Array  # (n, 3) [rad/s, m/s, m/s]
    a_max: chex.Array  # (n, 3) [rad/s², m/s², m/s²]
    geometry: chex.Array  # (n, 8) sizes in GEOMETRY_FIELDS order [m]
    chart_radius: chex.Array  # (n, k) load chart radii [m], padded by repeating the last one
    chart_capacity: chex.Array  # (n, k) rated load [kg] at those radii
    attach_distance: chex.Array  # (n,) d_on [m]
    release_distance: chex.Array  # (n,) d_off [m]
    start: chex.Array  # (n, 3) start configuration

    @property
    def n_cranes(self) -> int:
        return self.base.shape[0]

    def geom(self, name: str) -> chex.Array:
        """One geometry size for every crane, shape (n,)."""
        return self.geometry[..., GEOMETRY_FIELDS.index(name)]


def crane_params(cranes: Sequence[Crane]) -> CraneParams:
    """Pack cranes into arrays (float32)."""
    k = max(len(c.load_chart) for c in cranes)

    def chart(c: Crane, column: int) -> list[float]:
        points = [p[column] for p in c.load_chart]
        return points + [points[-1]] * (k - len(points))

    def arr(values: object) -> chex.Array:
        return jnp.asarray(np.asarray(values, np.float32))

    return CraneParams(
        base=arr([c.base for c in cranes]),
        jib_z=arr([c.jib_height for c in cranes]),
        jib_length=arr([c.jib_length for c in cranes]),
        counter_jib_length=arr([c.counter_jib_length for c in cranes]),
        q_min=arr([(-np.inf, c.trolley_range[0], c.hook_range[0]) for c in cranes]),
        q_max=arr([(np.inf, c.trolley_range[1], c.hook_range[1]) for c in cranes]),
        v_max=arr([c.max_speed for c in cranes]),
        a_max=arr([c.max_accel for c in cranes]),
        geometry=arr([[getattr(c.geometry, f) for f in GEOMETRY_FIELDS] for c in cranes]),
        chart_radius=arr([chart(c, 0) for c in cranes]),
        chart_capacity=arr([chart(c, 1) for c in cranes]),
        attach_distance=arr([c.attach_distance for c in cranes]),
        release_distance=arr([c.release_distance for c in cranes]),
        start=arr([c.start for c in cranes]),
    )
