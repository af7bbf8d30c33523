"""Demonstrations for training: per-crane buffers of fixed size, and where a stage's come from.

A buffer holds, for each crane, ``size`` demonstration rows: ``obs`` (n, size, 28), ``action``
(n, size, 3) and ``weight`` (n, size), 1 for a row and 0 where the crane has no demonstrations.
A crane with more rows than ``size`` keeps a random subset; one with fewer repeats them (random
draws with replacement). The size is fixed so that the jitted update compiles once, and the buffer
travels in the train state, so a checkpoint holds the demonstrations it was trained on.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from liftpath.env.observe import OBS_SIZE
from liftpath.learn.demos import Demos


def empty_buffer(n_cranes: int, size: int) -> dict:
    """A buffer without demonstrations (the shapes a checkpoint of a stage with demos has)."""
    return {
        "obs": jnp.zeros((n_cranes, size, OBS_SIZE), jnp.float32),
        "action": jnp.zeros((n_cranes, size, 3), jnp.float32),
        "weight": jnp.zeros((n_cranes, size), jnp.float32),
    }


def demo_buffer(per_crane: list[Demos | None], size: int, seed: int = 0) -> dict:
    """Crane k's rows of ``per_crane[k]`` (None: no demonstrations for that crane) as a buffer."""
    rng = np.random.default_rng(seed)
    obs = np.zeros((len(per_crane), size, OBS_SIZE), np.float32)
    action = np.zeros((len(per_crane), size, 3), np.float32)
    weight = np.zeros((len(per_crane), size), np.float32)
    for k, demos in enumerate(per_crane):
        if demos is None:
            continue
        o, a = demos.for_crane(k)
        if not len(o):
            continue
        rows = rng.choice(len(o), size, replace=len(o) < size)
        obs[k], action[k], weight[k] = o[rows], a[rows], 1.0
    return {"obs": jnp.asarray(obs), "action": jnp.asarray(action), "weight": jnp.asarray(weight)}


def has_demos(buffer: dict) -> bool:
    return bool(np.asarray(buffer["weight"]).any())
