"""Failure replay: training episodes restarted from states shortly before a recent collision.

A trained network's collisions come from rare states (its rope beside the parked crane's jib, its
hook a metre from a module) met in a lift's first steps, a small part of the steps PPO learns
from; the action that would have saved the lift was needed a few seconds before the contact,
while braking was still possible. So every environment keeps two snapshots of its episode, taken
every ``lead`` control steps, and when its episode ends in a collision, the older one (between
``lead`` and ``2 lead - 1`` steps before the contact; the start itself in an episode too short
for that) goes into a ring of ``size`` states. A share ``rate`` of the episodes that end then
restart from a state of the ring instead of the environment's own reset: the same situation
again, with the policy of today, until it no longer collides there. The states are whole
(configuration, speeds, time, the task's row), so a replayed episode is the rest of a real
one. Held-out checks never replay.

With ``replay_teacher`` (``liftpath.learn.ppo``), the first ``2 lead`` steps of a replayed
episode also clone the scripted operator's action (``replayed_lately`` marks them): a
demonstrator where the policy collided, the arm with demonstrations.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp

from liftpath.env.types import EnvState


@chex.dataclass
class FailureReplay:
    """One lane's replay on one device: the ring, and each environment's snapshots."""

    ring: EnvState  # (size, ...) states shortly before a collision
    ring_obs: chex.Array  # (size, n, OBS_SIZE) their observations
    stored: chex.Array  # (1,) int32 states put into the ring so far
    snap: EnvState  # (M, ...) each environment's latest snapshot
    snap_obs: chex.Array  # (M, n, OBS_SIZE)
    older: EnvState  # (M, ...) the snapshot before it
    older_obs: chex.Array  # (M, n, OBS_SIZE)
    older_valid: chex.Array  # (M,) bool: the older snapshot is of the running episode
    replaying: chex.Array  # (M,) bool: the running episode was restarted from the ring
    since: chex.Array  # (M,) int32 the time step it was restarted at


def _take(tree: object, index: chex.Array) -> object:
    return jax.tree_util.tree_map(lambda x: x[index], tree)


def _where(use: chex.Array, a: object, b: object) -> object:
    """Per environment (leading axis), ``a`` where ``use`` else ``b``."""

    def pick(x: chex.Array, y: chex.Array) -> chex.Array:
        return jnp.where(use.reshape(use.shape + (1,) * (x.ndim - 1)), x, y)

    return jax.tree_util.tree_map(pick, a, b)


def init_replay(state: EnvState, obs: chex.Array, size: int, devices: int = 1) -> FailureReplay:
    """An empty ring of ``size`` and snapshots of the environments' first states (M, ...);
    split over ``devices``, each device fills its own part of the ring."""
    ring = _take((state, obs), jnp.zeros((size,), jnp.int32))
    return FailureReplay(
        ring=ring[0],
        ring_obs=ring[1],
        stored=jnp.zeros((devices,), jnp.int32),
        snap=state,
        snap_obs=obs,
        older=state,
        older_obs=obs,
        older_valid=jnp.zeros(obs.shape[:1], bool),
        replaying=jnp.zeros(obs.shape[:1], bool),
        since=jnp.zeros(obs.shape[:1], jnp.int32),
    )


def replayed_lately(replay: FailureReplay, state: EnvState, lead: int) -> chex.Array:
    """(M,) whether each environment runs a replayed episode and is within ``2 lead`` steps of
    its restart: the stretch in which its collision came."""
    return replay.replaying & (state.t - replay.since < 2 * lead)


def step_replay(
    replay: FailureReplay,
    key: chex.PRNGKey,
    state: EnvState,
    obs: chex.Array,
    ended: chex.Array,
    collided: chex.Array,
    rate: float,
    lead: int,
) -> tuple[FailureReplay, EnvState, chex.Array]:
    """After one environment step: the collisions' snapshots into the ring, then ``rate`` of the
    environments whose episode ended (``state`` and ``obs`` already their next episode's first)
    restarted from a state of the ring, then the snapshots taken. Returns the replay and the
    environments' states and observations."""
    size = replay.ring_obs.shape[0]
    before = _where(
        replay.older_valid, (replay.older, replay.older_obs), (replay.snap, replay.snap_obs)
    )
    hit = ended & collided
    slot = jnp.where(hit, (replay.stored + jnp.cumsum(hit) - 1) % size, size)  # size: dropped
    ring, ring_obs = jax.tree_util.tree_map(
        lambda r, x: r.at[slot].set(x, mode="drop"), (replay.ring, replay.ring_obs), before
    )
    stored = replay.stored + jnp.sum(hit)

    k_use, k_pick = jax.random.split(key)
    use = ended & (stored > 0) & (jax.random.uniform(k_use, ended.shape) < rate)
    drawn = _take(
        (ring, ring_obs), jax.random.randint(k_pick, ended.shape, 0, jnp.minimum(stored, size))
    )
    state, obs = _where(use, drawn, (state, obs))

    rotate = ended | (state.t % lead == 0)
    older, older_obs = _where(
        rotate, (replay.snap, replay.snap_obs), (replay.older, replay.older_obs)
    )
    snap, snap_obs = _where(rotate, (state, obs), (replay.snap, replay.snap_obs))
    replay = FailureReplay(
        ring=ring,
        ring_obs=ring_obs,
        stored=stored,
        snap=snap,
        snap_obs=snap_obs,
        older=older,
        older_obs=older_obs,
        older_valid=jnp.where(rotate, ~ended, replay.older_valid),
        replaying=jnp.where(ended, use, replay.replaying),
        since=jnp.where(use, state.t, replay.since),
    )
    return replay, state, obs
