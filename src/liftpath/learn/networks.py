"""Actor-critic networks as plain pytrees of arrays: one network per crane, stacked on axis 0.

A network is two multilayer perceptrons (tanh hidden layers): the actor maps a normalised
observation (``OBS_SIZE``,) to the mean of a Gaussian over the three drive commands, the critic to
one value. Each crane also has a learned log standard deviation (3,). Actions are sampled from the
Gaussian and *clipped* to [-1, 1] by the environment (a clipped Gaussian: the log-probability is
the unclipped Gaussian's, as in CleanRL); the deterministic policy is the clipped mean.

Parameters are ``{"actor": [(w, b), ...], "critic": [(w, b), ...], "log_std": (3,)}`` with a leading
axis of size ``n_nets`` on every leaf: 2 for independent cranes (TowerCrane1, TowerCrane2), 1 when
the cranes share parameters.

**Residual on the scripted operator** (``prior``, the default in the curriculum): the mean is
the action of the scripted three-phase operator (``liftpath.env.scripted``, plus a detour rule
for the other crane, see ``detour``) computed from the observation alone and the crane's limits,
which the parameters carry under ``"prior"`` (one row per crane, never trained), plus the actor's
output times a gate that fades it (and the exploration noise) out within ``GATE_M`` of the target,
so the final approach stays the operator's exact docking. The actor's last layer starts near zero,
so an untrained policy lifts like the operator and PPO learns the corrections (residual policy
learning, Silver et al. 2018). Without ``"prior"`` the actor's output is the mean itself.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp

ACTION_SIZE = 3
VAR_FLOOR = 1e-6
"""observation entries whose running variance is under this are passed through unnormalised"""


PRIOR_FIELDS = ("h_min", "r_max", "h_max", "v_max", "a_max")
"""the crane limits the scripted prior needs (trolley/hook ranges [m], speeds, accelerations)"""


GATE_M = 3.0
"""horizontal distance to the target [m] under which the learned correction and the exploration
noise fade out, so that the final approach is the operator's (exact docking on the pick and
set-down points)"""
NOISE_FLOOR = 0.05
"""fraction of the exploration noise kept over the target"""
DETOUR_MARGIN_M = 4.0
"""margin [m] of the detour rule around the other crane's hook and jib"""


def prior_constants(cranes: object) -> dict:
    """The crane limits the prior needs, each with the cranes as the leading axis (n, ...)."""
    n = cranes.base.shape[0]
    other = jnp.arange(n)[::-1]
    f32 = jnp.float32
    return {
        "h_min": jnp.asarray(cranes.q_min[:, 2], f32),
        "r_max": jnp.asarray(cranes.q_max[:, 1], f32),
        "h_max": jnp.asarray(cranes.q_max[:, 2], f32),
        "v_max": jnp.asarray(cranes.v_max, f32),
        "a_max": jnp.asarray(cranes.a_max, f32),
        "jib_length": jnp.asarray(cranes.jib_length, f32),
        "other_r_max": jnp.asarray(cranes.q_max[other, 1], f32),
        "other_jib": jnp.asarray(cranes.jib_length[other], f32),
        "upper": jnp.asarray(cranes.jib_z > cranes.jib_z[other], f32),
    }


def detour(c: dict, obs: chex.Array) -> chex.Array:
    """The slew error (rad) the operator should follow: the long way round when the short way
    sweeps through the other crane and the long way does not.

    The lower crane's jib must not sweep the other crane's hoist rope and hook; the upper crane's
    load must not sweep the other crane's jib. Both are read from the observation: the other
    crane's mast offset (entries 26, 27), slew (17, 18) and trolley (19).
    """
    from liftpath.crane.kinematics import wrap_angle

    phi = jnp.arctan2(obs[..., 0], obs[..., 1])
    e = obs[..., 7] * jnp.pi
    a, b = obs[..., 26] * 100.0, obs[..., 27] * 100.0  # SITE_SCALE
    cos, sin = jnp.cos(phi), jnp.sin(phi)
    ox, oy = a * cos - b * sin, a * sin + b * cos
    other_phi = jnp.arctan2(obs[..., 17], obs[..., 18])
    hook_r = obs[..., 19] * c["other_r_max"]
    along = jnp.array([0.2, 0.4, 0.6, 0.8, 1.0]) * c["other_jib"][..., None]
    along = jnp.broadcast_to(along, (*hook_r.shape, 5))
    radius = jnp.concatenate([hook_r[..., None], along], -1)  # (..., 6): hook, then jib points
    px = ox[..., None] + radius * jnp.cos(other_phi)[..., None]
    py = oy[..., None] + radius * jnp.sin(other_phi)[..., None]
    dist = jnp.hypot(px, py)
    is_hook = jnp.arange(6) == 0
    r = obs[..., 2] * c["r_max"]
    near_load = jnp.abs(dist - r[..., None])
    loaded = obs[..., 10:11] > 0.5
    upper = c["upper"][..., None] > 0.5
    lower_rule = is_hook & (dist <= c["jib_length"][..., None] + DETOUR_MARGIN_M)
    upper_rule = (~is_hook & loaded & (near_load < 8.0)) | (is_hook & (near_load < 6.0))
    relevant = jnp.where(upper, upper_rule, lower_rule) & (obs[..., 16:17] > 0.5)
    delta = wrap_angle(jnp.arctan2(py, px) - phi[..., None])
    margin = jnp.arctan2(DETOUR_MARGIN_M, jnp.maximum(dist, 1.0))
    ahead = jnp.sign(delta) == jnp.sign(e)[..., None]
    short = jnp.any(relevant & ahead & (jnp.abs(delta) < jnp.abs(e)[..., None] + margin), -1)
    long = jnp.any(relevant & (~ahead | (jnp.abs(delta) < margin)), -1)
    return jnp.where(short & ~long, e - jnp.sign(e) * 2.0 * jnp.pi, e)


def gate(c: dict, obs: chex.Array) -> chex.Array:
    """(...,) 0 over the target, rising to 1 at ``GATE_M`` of horizontal distance from it."""
    r = obs[..., 2] * c["r_max"]
    horizontal = jnp.hypot(r * obs[..., 7] * jnp.pi, obs[..., 8] * c["r_max"])
    return jnp.clip(horizontal / GATE_M, 0.0, 1.0)


def scripted_prior(c: dict, obs: chex.Array) -> chex.Array:
    """The scripted operator's action (..., 3) for one crane, from its observation (..., OBS_SIZE).

    Same rule as ``liftpath.env.scripted.scripted_action`` (raise the hook to travel height, slew
    and trolley over the target, lower onto it, each axis on a braking profile), with one addition
    for two cranes: the slew goes the long way round when the short way would sweep through the
    other crane (``detour``).
    """
    from liftpath.env.scripted import PLAN_TOLERANCE

    c = jax.tree_util.tree_map(jax.lax.stop_gradient, c)
    scale = jnp.stack([jnp.full_like(c["r_max"], jnp.pi), c["r_max"], c["h_max"]], -1)
    error = obs[..., 7:10] * scale
    error = error.at[..., 0].set(detour(c, obs))
    depth = obs[..., 3] * c["h_max"]
    over = (jnp.abs(error[..., 0]) < PLAN_TOLERANCE[0]) & (
        jnp.abs(error[..., 1]) < PLAN_TOLERANCE[1]
    )
    high = depth <= c["h_min"] + 0.5
    hoist = jnp.where(over, error[..., 2], c["h_min"] - depth)
    plan = jnp.where((high | over)[..., None], error[..., :2], 0.0)
    wanted = jnp.concatenate([plan, hoist[..., None]], -1)
    speed = jnp.minimum(c["v_max"], jnp.sqrt(2.0 * c["a_max"] * jnp.abs(wanted)) * 0.8)
    action = jnp.clip(jnp.sign(wanted) * speed / c["v_max"], -1.0, 1.0)
    return action * (1.0 - obs[..., 11:12])  # a crane that has set its module down stays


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


OTHER_CRANE_FROM = 16
"""the observation entries from this one on describe the other crane (``liftpath.env.observe``)"""


def _blind_to_other_crane(layers: list) -> list:
    w, b = layers[0]
    return [(w.at[OTHER_CRANE_FROM:].set(0.0), b), *layers[1:]]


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


def update_stats(stats: dict, obs: chex.Array, mask: chex.Array) -> dict:
    """Merge a batch of observations (..., n, OBS_SIZE) with weights mask (..., n) (Chan et al.).

    With one shared network both cranes' observations feed the same statistics.
    """
    n_nets = stats["mean"].shape[0]
    x = obs.reshape(-1, obs.shape[-2], obs.shape[-1])
    w = mask.reshape(-1, mask.shape[-1]).astype(jnp.float32)
    if n_nets == 1:
        x = x.reshape(-1, 1, x.shape[-1])
        w = w.reshape(-1, 1)
    count = jnp.sum(w, 0)  # (n_nets,)
    safe = jnp.maximum(count, 1.0)[:, None]
    mean = jnp.sum(x * w[..., None], 0) / safe
    var = jnp.sum((x - mean) ** 2 * w[..., None], 0) / safe
    total = stats["count"] + count
    delta = mean - stats["mean"]
    new_mean = stats["mean"] + delta * (count / total)[:, None]
    m2 = (
        stats["var"] * stats["count"][:, None]
        + var * count[:, None]
        + delta**2 * (stats["count"] * count / total)[:, None]
    )
    return {"mean": new_mean, "var": m2 / total[:, None], "count": total}
