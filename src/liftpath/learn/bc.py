"""Behavioural cloning of demonstrations (``liftpath-demos/1``) into the actor.

Two uses, as in Unity ML-Agents' ``behavioral_cloning``:

- **pre-training** (``pretrain_steps``): before PPO, that many Adam steps on minibatches of
  ``batch_size`` demonstration rows per crane, jitted as one ``lax.scan``;
- **alongside PPO** (``strength``, ``steps``): every PPO minibatch adds ``weight x`` the cloning
  loss of as many demonstration rows to PPO's loss, the weight falling linearly from ``strength``
  to 0 over the stage's first ``steps`` environment steps (constant when ``steps`` is 0).

The loss is the mean squared error between the policy's deterministic mean and the demonstrated
action (``loss: mse``) or the Gaussian negative log-likelihood of the demonstrated action under
the policy (``loss: loglik``, which also fits the standard deviation), averaged over each crane's
rows and summed over the cranes that have demonstrations.
"""

from __future__ import annotations

from dataclasses import dataclass

import chex
import jax
import jax.numpy as jnp
import optax

from liftpath.policy import networks as nn

LOSSES = ("mse", "loglik")


@dataclass(frozen=True)
class BCConfig:
    """Behavioural cloning from the stage's demonstrations (see ``liftpath.learn.bc``)."""

    pretrain_steps: int = 0
    """Adam steps of cloning before PPO starts (0: no pre-training)"""
    strength: float = 0.0
    """weight of the cloning loss in PPO's loss at the stage's start (0: none during PPO)"""
    steps: int = 0
    """environment steps over which that weight falls linearly to 0 (0: it stays constant)"""
    batch_size: int = 512
    """demonstration rows per crane in each pre-training step"""
    lr: float = 1e-3
    """Adam learning rate of pre-training"""
    loss: str = "mse"
    """mse (deterministic mean to the demonstrated action) or loglik (Gaussian likelihood)"""


def bc_loss(
    nets: dict,
    stats: dict,
    obs: chex.Array,
    action: chex.Array,
    weight: chex.Array,
    loss: str = "mse",
) -> chex.Array:
    """The cloning loss of demonstration rows obs (B, n, 28), action (B, n, 3), weight (B, n)."""
    mean, log_std, _ = nn.apply(nets, stats, obs)
    if loss == "loglik":
        per_row = -nn.log_prob(mean, log_std, action)
    else:
        per_row = jnp.mean((mean - action) ** 2, -1)
    count = jnp.sum(weight, 0)
    per_crane = jnp.sum(per_row * weight, 0) / jnp.maximum(count, 1.0)
    return jnp.sum(jnp.where(count > 0, per_crane, 0.0))


def sample_rows(buffer: dict, key: chex.PRNGKey, shape: tuple[int, ...]) -> dict:
    """Demonstration rows drawn uniformly per crane from a buffer (n, M, ...): each array comes
    out shaped (*shape, n, ...)."""
    n, size = buffer["weight"].shape
    idx = jax.random.randint(key, (*shape, n), 0, size)
    crane = jnp.arange(n)
    return {
        "demo_obs": buffer["obs"][crane, idx],
        "demo_action": buffer["action"][crane, idx],
        "demo_weight": buffer["weight"][crane, idx],
    }


def pretrain(
    config: BCConfig, nets: dict, stats: dict, buffer: dict, key: chex.PRNGKey, max_grad_norm: float
) -> tuple[dict, chex.Array]:
    """``config.pretrain_steps`` Adam steps of cloning; (nets, loss per step). Jit it whole."""
    tx = optax.chain(optax.clip_by_global_norm(max_grad_norm), optax.adam(config.lr, eps=1e-5))
    grad_fn = jax.value_and_grad(
        lambda p, rows: bc_loss(
            p, stats, rows["demo_obs"], rows["demo_action"], rows["demo_weight"], config.loss
        )
    )

    def body(carry: tuple, k: chex.PRNGKey) -> tuple:
        params, opt_state = carry
        loss, grads = grad_fn(params, sample_rows(buffer, k, (config.batch_size,)))
        updates, opt_state = tx.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), loss

    keys = jax.random.split(key, config.pretrain_steps)
    (nets, _), losses = jax.lax.scan(body, (nets, tx.init(nets)), keys)
    return nets, losses


def weight_at(config: BCConfig, env_steps: chex.Array) -> chex.Array:
    """The cloning loss's weight in PPO after ``env_steps`` of the stage."""
    if config.steps <= 0:
        return jnp.float32(config.strength)
    return config.strength * jnp.clip(1.0 - env_steps / config.steps, 0.0, 1.0)
