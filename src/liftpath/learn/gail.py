"""GAIL (Ho and Ermon 2016) as Unity ML-Agents' ``gail`` reward signal, inside the jitted update.

Each crane has a discriminator, a tanh MLP D(s, a) -> logit: sigmoid(logit) is the probability that
the pair comes from the demonstrations (its observation normalised with the policy's running
statistics; the action clipped to [-1, 1], or left out with ``use_actions: false``). Every PPO
update trains it on the same rollout batch, ``epochs`` passes of ``num_minibatches`` minibatches,
against as many demonstration rows of that crane: binary cross-entropy (demonstrations 1, policy
0) plus a gradient penalty (``gradient_penalty`` x (|grad D| - 1)², D the probability, at random
points between the two kinds of rows, as ML-Agents). The reward of a policy step is

    r_gail = -log(1 - D(s, a)) = softplus(logit), clipped to ``reward_clip``,

and the reward PPO learns from is ``env reward + strength x r_gail`` on the steps where the crane
is working (has a lift, not yet set down), before reward normalisation: ``strength`` is in the
environment's reward units per step (its shaping terms are about 0.1-1.5 per step; a pick or a
set-down pays 2000).
"""

from __future__ import annotations

from dataclasses import dataclass

import chex
import jax
import jax.numpy as jnp
import optax

from liftpath.env.observe import OBS_SIZE
from liftpath.policy import networks as nn


@dataclass(frozen=True)
class GAILConfig:
    """The GAIL reward signal (see ``liftpath.learn.gail``)."""

    strength: float = 0.0
    """reward = env reward + strength x GAIL reward per working step (0: no GAIL)"""
    hidden: tuple[int, ...] = (64, 64)
    """hidden layer widths of each crane's discriminator (tanh)"""
    lr: float = 1e-3
    """Adam learning rate of the discriminator"""
    epochs: int = 1
    """discriminator passes over each rollout"""
    use_actions: bool = True
    """D sees the action as well as the observation (false: D(s) only)"""
    gradient_penalty: float = 10.0
    """weight of the gradient penalty (0: none)"""
    reward_clip: float = 10.0
    """upper clip of -log(1 - D)"""


def init_discriminators(key: chex.PRNGKey, config: GAILConfig, n_cranes: int) -> dict:
    """One discriminator per crane, stacked on a leading axis: ``[(w, b), ...]``."""
    n_in = OBS_SIZE + (3 if config.use_actions else 0)
    sizes = (n_in, *config.hidden, 1)

    def one(k: chex.PRNGKey) -> list:
        layers = []
        keys = jax.random.split(k, len(sizes) - 1)
        for i, (kk, a, b) in enumerate(zip(keys, sizes[:-1], sizes[1:], strict=True)):
            scale = 0.2 if i == len(sizes) - 2 else jnp.sqrt(2.0)  # ML-Agents' kernel_gain=0.2
            w = jax.nn.initializers.orthogonal(scale)(kk, (a, b), jnp.float32)
            layers.append((w, jnp.zeros((b,), jnp.float32)))
        return layers

    return jax.vmap(one)(jax.random.split(key, n_cranes))


def _inputs(
    config: GAILConfig, stats: dict, obs: chex.Array, action: chex.Array, k: int
) -> chex.Array:
    """Crane k's discriminator input (..., n_in) from obs (..., 28) and action (..., 3)."""
    s = jax.tree_util.tree_map(lambda x: x[min(k, x.shape[0] - 1)], stats)
    x = nn.normalise(s, obs)
    if config.use_actions:
        x = jnp.concatenate([x, jnp.clip(action, -1.0, 1.0)], -1)
    return x


def _mlp(layers: list, x: chex.Array) -> chex.Array:
    for w, b in layers[:-1]:
        x = jnp.tanh(x @ w + b)
    w, b = layers[-1]
    return (x @ w + b)[..., 0]


def logits(
    config: GAILConfig, disc: dict, stats: dict, obs: chex.Array, action: chex.Array
) -> chex.Array:
    """Every crane's logit (..., n) for observations (..., n, 28) and actions (..., n, 3)."""
    n = obs.shape[-2]
    out = []
    for k in range(n):
        layers = jax.tree_util.tree_map(lambda x, k=k: x[k], disc)
        out.append(_mlp(layers, _inputs(config, stats, obs[..., k, :], action[..., k, :], k)))
    return jnp.stack(out, -1)


def gail_reward(
    config: GAILConfig, disc: dict, stats: dict, obs: chex.Array, action: chex.Array
) -> chex.Array:
    """-log(1 - D(s, a)) per crane (..., n), clipped to ``reward_clip``."""
    logit = jax.lax.stop_gradient(logits(config, disc, stats, obs, action))
    return jnp.minimum(jax.nn.softplus(logit), config.reward_clip)


def working_steps(mask: chex.Array, obs: chex.Array, buffer: dict) -> chex.Array:
    """(..., n) steps that earn a GAIL reward: the crane has a lift (mask), has not set its module
    down (observation entry 11) and has demonstrations."""
    has_demos = jnp.any(buffer["weight"] > 0, -1)
    return mask & (obs[..., 11] < 0.5) & has_demos


def mix_reward(
    env_reward: chex.Array, bonus: chex.Array, working: chex.Array, strength: float
) -> chex.Array:
    """The reward PPO learns from: env reward + strength x GAIL reward where the crane works."""
    return env_reward + strength * bonus * working.astype(jnp.float32)


def discriminator_loss(
    config: GAILConfig, disc: dict, stats: dict, policy: dict, expert: dict, key: chex.PRNGKey
) -> tuple[chex.Array, dict]:
    """Cross-entropy of D on policy rows (label 0) and demonstration rows (label 1), each a dict
    of obs (B, n, 28), action (B, n, 3) and weight (B, n); plus the gradient penalty."""
    lp = logits(config, disc, stats, policy["obs"], policy["action"])
    le = logits(config, disc, stats, expert["obs"], expert["action"])
    wp, we = policy["weight"], expert["weight"]
    used = (jnp.sum(wp, 0) > 0) & (jnp.sum(we, 0) > 0)  # (n,) cranes with both kinds of rows
    both = wp * we * used

    def masked(x: chex.Array, w: chex.Array) -> chex.Array:
        return jnp.sum(x * w * used, 0) / jnp.maximum(jnp.sum(w * used, 0), 1.0)

    bce = masked(jax.nn.softplus(lp), wp) + masked(jax.nn.softplus(-le), we)
    penalty = jnp.zeros_like(bce)
    if config.gradient_penalty > 0:
        mix = jax.random.uniform(key, (*wp.shape, 1))
        obs = mix * expert["obs"] + (1 - mix) * policy["obs"]
        act = mix * expert["action"] + (1 - mix) * policy["action"]
        prob = lambda o, a: jnp.sum(jax.nn.sigmoid(logits(config, disc, stats, o, a)))  # noqa: E731
        grad = jax.grad(prob, (0, 1))(obs, act)
        sq = jnp.sum(grad[0] ** 2, -1) + (jnp.sum(grad[1] ** 2, -1) if config.use_actions else 0)
        penalty = masked((jnp.sqrt(sq + 1e-12) - 1.0) ** 2, both)
    total = jnp.sum(jnp.where(used, bce + config.gradient_penalty * penalty, 0.0))
    aux = {
        "gail_loss": jnp.sum(bce) / jnp.maximum(jnp.sum(used), 1),
        "gail_expert_d": jnp.sum(masked(jax.nn.sigmoid(le), we)) / jnp.maximum(jnp.sum(used), 1),
        "gail_policy_d": jnp.sum(masked(jax.nn.sigmoid(lp), wp)) / jnp.maximum(jnp.sum(used), 1),
    }
    return total, aux


def train_discriminators(
    config: GAILConfig,
    state: dict,
    stats: dict,
    policy: dict,
    buffer: dict,
    key: chex.PRNGKey,
    num_minibatches: int,
) -> tuple[dict, dict]:
    """``config.epochs`` passes over policy rows (obs, action, weight; each (B, n, ...)) against as
    many demonstration rows; ``state`` = {"disc", "disc_opt"}. Returns (state, mean metrics)."""
    from liftpath.learn.bc import sample_rows

    tx = optimizer(config)
    size = policy["weight"].shape[0]
    grad_fn = jax.value_and_grad(
        lambda d, p, e, k: discriminator_loss(config, d, stats, p, e, k), has_aux=True
    )

    def minibatch(carry: tuple, mb: tuple) -> tuple:
        disc, opt_state = carry
        p, e, k = mb
        (_, aux), grads = grad_fn(disc, p, e, k)
        updates, opt_state = tx.update(grads, opt_state, disc)
        return (optax.apply_updates(disc, updates), opt_state), aux

    def epoch(carry: tuple, k: chex.PRNGKey) -> tuple:
        k_perm, k_demo, k_pen = jax.random.split(k, 3)
        perm = jax.random.permutation(k_perm, size)
        split = lambda x: x[perm].reshape(num_minibatches, -1, *x.shape[1:])  # noqa: E731
        p = jax.tree_util.tree_map(split, policy)
        rows = sample_rows(buffer, k_demo, (num_minibatches, size // num_minibatches))
        e = {"obs": rows["demo_obs"], "action": rows["demo_action"], "weight": rows["demo_weight"]}
        keys = jax.random.split(k_pen, num_minibatches)
        return jax.lax.scan(minibatch, carry, (p, e, keys))

    carry = (state["disc"], state["disc_opt"])
    (disc, opt_state), aux = jax.lax.scan(epoch, carry, jax.random.split(key, config.epochs))
    metrics = jax.tree_util.tree_map(jnp.mean, aux)
    return {"disc": disc, "disc_opt": opt_state}, metrics


def optimizer(config: GAILConfig) -> optax.GradientTransformation:
    return optax.adam(config.lr, eps=1e-5)
