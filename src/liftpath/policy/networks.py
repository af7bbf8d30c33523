"""Actor-critic networks as plain pytrees of arrays: one network per crane, stacked on axis 0.

A network is two multilayer perceptrons (tanh hidden layers): the actor maps a normalised
observation (``OBS_SIZE``,) to the mean of a Gaussian over the three drive commands, the critic to
one value. Each crane also has a learned log standard deviation (3,). Actions are sampled from the
Gaussian and *clipped* to [-1, 1] by the environment (a clipped Gaussian: the log-probability is
the unclipped Gaussian's, as in CleanRL); the deterministic policy is the clipped mean.

Parameters are ``{"actor": [(w, b), ...], "critic": [(w, b), ...], "log_std": (3,)}`` with a leading
axis of size ``n_nets`` on every leaf: 2 for independent cranes (TowerCrane1, TowerCrane2), 1 when
the cranes share parameters.

**Residual on the scripted operator** (``prior``, the baseline of ``configs/residual.yaml``): the
mean is the action of the scripted three-phase operator (``liftpath.operator.scripted``, plus its
rules for the other crane: ``detour``, ``travel_depth``, ``clearing_radius``) computed from the
observation alone and the crane's limits, which the parameters carry under ``"prior"`` (one row per
crane, never trained), plus the actor's output times a gate that fades it (and the exploration
noise) out within ``GATE_M`` of the target, so the final approach stays the operator's exact
docking. The actor's last layer starts near zero, so an untrained policy lifts like the operator
and PPO learns the corrections (residual policy learning, Silver et al. 2018). Without ``"prior"``
the actor's output is the mean itself.
"""

from __future__ import annotations

from collections.abc import Callable

import chex
import jax
import jax.numpy as jnp

from liftpath.env.observe import OTHER_ENTRIES
from liftpath.operator.rules import NOISE_FLOOR, gate, scripted_prior

ACTION_SIZE = 3
VAR_FLOOR = 1e-6
"""observation entries whose running variance is under this are passed through unnormalised"""


def _mlp_init(key: chex.PRNGKey, sizes: tuple[int, ...], last_scale: float) -> list:
    layers = []
    keys = jax.random.split(key, len(sizes) - 1)
    for i, (k, n_in, n_out) in enumerate(zip(keys, sizes[:-1], sizes[1:], strict=True)):
        scale = last_scale if i == len(sizes) - 2 else jnp.sqrt(2.0)
        w = jax.nn.initializers.orthogonal(scale)(k, (n_in, n_out), jnp.float32)
        layers.append((w, jnp.zeros((n_out,), jnp.float32)))
    return layers


def _mlp(layers: list, x: chex.Array) -> chex.Array:
    for w, b in layers[:-1]:
        x = jnp.tanh(x @ w + b)
    w, b = layers[-1]
    return x @ w + b


def init_network(
    key: chex.PRNGKey, obs_size: int, hidden: tuple[int, ...], init_log_std: float
) -> dict:
    """One crane's actor-critic parameters. The first layers' weights from the other crane's
    observation entries start at zero: they stay zero through C1, where those entries are, so a
    network trained in C1 first ignores the other crane in C2 instead of answering its new inputs
    with untrained weights."""
    ka, kc = jax.random.split(key)
    return {
        "actor": _blind_to_other_crane(_mlp_init(ka, (obs_size, *hidden, ACTION_SIZE), 0.01)),
        "critic": _blind_to_other_crane(_mlp_init(kc, (obs_size, *hidden, 1), 1.0)),
        "log_std": jnp.full((ACTION_SIZE,), init_log_std, jnp.float32),
    }


def _blind_to_other_crane(layers: list) -> list:
    w, b = layers[0]
    return [(w.at[jnp.array(OTHER_ENTRIES)].set(0.0), b), *layers[1:]]


def init_networks(
    key: chex.PRNGKey,
    n_nets: int,
    obs_size: int,
    hidden: tuple[int, ...],
    init_log_std: float,
    prior: dict | None = None,
) -> dict:
    """``n_nets`` networks stacked on a leading axis (and the scripted prior's crane limits)."""
    keys = jax.random.split(key, n_nets)
    nets = jax.vmap(lambda k: init_network(k, obs_size, hidden, init_log_std))(keys)
    return nets if prior is None else nets | {"prior": prior}


def normalise(stats: dict, obs: chex.Array) -> chex.Array:
    """(obs - mean) / std, clipped to [-5, 5]; entries never seen varying pass through."""
    seen = stats["var"] > VAR_FLOOR
    mean = jnp.where(seen, stats["mean"], 0.0)
    std = jnp.where(seen, jnp.sqrt(stats["var"] + 1e-8), 1.0)
    return jnp.clip((obs - mean) / std, -5.0, 5.0)


def apply_one(
    net: dict, stats: dict, obs: chex.Array, prior: dict | None = None
) -> tuple[chex.Array, chex.Array, chex.Array]:
    """One crane's (mean (..., 3), log_std (3,), value (...,)) for observations (..., OBS_SIZE)."""
    x = normalise(stats, obs)
    mean = _mlp(net["actor"], x)
    log_std = jnp.broadcast_to(net["log_std"], mean.shape)
    if prior is not None:
        g = gate(prior, obs)[..., None]
        mean = g * mean + scripted_prior(prior, obs)
        log_std = log_std + jnp.log(jnp.maximum(g, NOISE_FLOOR))
    return mean, log_std, _mlp(net["critic"], x)[..., 0]


def apply(nets: dict, stats: dict, obs: chex.Array) -> tuple[chex.Array, chex.Array, chex.Array]:
    """Every crane's outputs for observations (..., n_cranes, OBS_SIZE).

    Returns mean (..., n, 3), log_std (..., n, 3), value (..., n). With one shared network
    (``n_nets == 1``) both cranes use it.
    """
    n = obs.shape[-2]
    prior = nets.get("prior")
    nets = {k: v for k, v in nets.items() if k != "prior"}
    n_nets = jax.tree_util.tree_leaves(nets)[0].shape[0]
    if n_nets == 1:
        nets = jax.tree_util.tree_map(lambda x: jnp.repeat(x, n, 0), nets)
        stats = jax.tree_util.tree_map(lambda x: jnp.repeat(x, n, 0), stats)
    crane_obs = jnp.moveaxis(obs, -2, 0)
    mean, log_std, value = jax.vmap(apply_one)(nets, stats, crane_obs, prior)
    return jnp.moveaxis(mean, 0, -2), jnp.moveaxis(log_std, 0, -2), jnp.moveaxis(value, 0, -1)


def log_prob(mean: chex.Array, log_std: chex.Array, action: chex.Array) -> chex.Array:
    """Gaussian log-density summed over the three drives."""
    z = (action - mean) / jnp.exp(log_std)
    return jnp.sum(-0.5 * z**2 - log_std - 0.5 * jnp.log(2 * jnp.pi), -1)


def entropy(log_std: chex.Array) -> chex.Array:
    """Gaussian entropy summed over the three drives (log_std (..., 3))."""
    return jnp.sum(log_std + 0.5 * jnp.log(2 * jnp.pi * jnp.e), -1)


def deterministic_action(nets: dict, stats: dict, obs: chex.Array) -> chex.Array:
    """The policy's action without exploration noise: the mean, clipped to [-1, 1]."""
    mean, _, _ = apply(nets, stats, obs)
    return jnp.clip(mean, -1.0, 1.0)


def init_stats(n_nets: int, obs_size: int) -> dict:
    """Running observation statistics (mean, var, count) per network."""
    return {
        "mean": jnp.zeros((n_nets, obs_size), jnp.float32),
        "var": jnp.zeros((n_nets, obs_size), jnp.float32),
        "count": jnp.full((n_nets,), 1e-4, jnp.float32),
    }


def adopt_unseen(stats: dict, obs: chex.Array, mask: chex.Array) -> dict:
    """Statistics carried into a new stage, with the entries they only ever saw at zero (the
    other crane's, after C1) taken from the stage's first observations (..., n, OBS_SIZE).

    Merged into the carried ones instead, a constant entry such as the other crane's presence
    would drift from C1's 0 towards C2's 1 and look varying for the whole stage, and a varying
    one's variance would start diluted by C1's count of zeros: the first C2 updates would see it
    blown up to the clip. The weights from entries that were always zero are still zero
    (``init_network``; no gradient reaches them), so adopting their statistics leaves the policy
    as it was.
    """
    none = init_stats(*stats["mean"].shape)
    fresh = update_stats(none | {"count": none["count"] * 1e-8}, obs, mask)  # these alone
    unseen = (stats["var"] == 0) & (stats["mean"] == 0)
    return stats | {k: jnp.where(unseen, fresh[k], stats[k]) for k in ("mean", "var")}


def batch_sum(x: chex.Array) -> chex.Array:
    """The sum over a batch's rows (its leading axis)."""
    return jnp.sum(x, 0)


def update_stats(
    stats: dict, obs: chex.Array, mask: chex.Array, total: Callable = batch_sum
) -> dict:
    """Merge a batch of observations (..., n, OBS_SIZE) with weights mask (..., n) (Chan et al.);
    ``total`` sums over the batch's rows (a data-parallel PPO sums over every device's too).

    With one shared network both cranes' observations feed the same statistics.
    """
    n_nets = stats["mean"].shape[0]
    x = obs.reshape(-1, n_nets, obs.shape[-1])  # each network's rows
    w = mask.reshape(-1, n_nets).astype(jnp.float32)
    if n_nets == 1:  # XLA's CPU sum over the rows of (rows, 1, d) is ~40x slower than (rows, d)
        x, w = x[:, 0], w[:, 0]
    count = total(w).reshape(n_nets)
    safe = jnp.maximum(count, 1.0)[:, None]
    mean = total(x * w[..., None]).reshape(n_nets, -1) / safe
    var = total((x - mean) ** 2 * w[..., None]).reshape(n_nets, -1) / safe
    merged = stats["count"] + count
    delta = mean - stats["mean"]
    new_mean = stats["mean"] + delta * (count / merged)[:, None]
    m2 = (
        stats["var"] * stats["count"][:, None]
        + var * count[:, None]
        + delta**2 * (stats["count"] * count / merged)[:, None]
    )
    return {"mean": new_mean, "var": m2 / merged[:, None], "count": merged}
