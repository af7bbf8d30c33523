"""The anti-collision shield: a runtime guard that keeps any controller inside the clearance code.

Before the drives obey a command, the shield predicts each crane's braking envelope: the command
held for one control step (the latency), then every axis braking at its acceleration limit until
the crane stands still. The envelope is simulated with the environment's own physics (hooking on
and off included) and checked at every control step with the exact clearance engine, against the
site and against the other crane's own envelope, with ``rules.shield.stop_margin_m`` to spare
beyond the 0.6 m and 2 m rules (the stop zone). A command whose envelope keeps every rule goes
through; otherwise the crane brakes.

Why braking is always safe: every accepted envelope ends in braking, and braking at the next step
follows that same tail, which was checked. So from a state whose braking envelope is safe (every
start: the cranes stand still where no rule is breached), every shielded state is safe, whatever
the controller asks for.

Two cranes: the joint envelopes of both commands, of crane 1's with crane 2 braking and of crane
1 braking with crane 2's are checked together (``_envelopes``: from two simulations, since
braking needs no check). Where only one crane may move, it moves; where
either may but not both, the one with right of way (``rules.shield.priority``) does. When both
stand held, the other backs off (its command reversed) for ``back_off_steps`` steps.

The slow-down zone: the least margin of the envelope accepted at one step scales the next
command, linearly from full speed at ``slow_down_m`` to ``slow_down_speed`` at the stop zone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import chex
import jax
import jax.numpy as jnp

from liftpath.env.core import DualCraneEnv, commanded, task_fields, transition
from liftpath.env.types import EnvParams, EnvState, ShieldMemory
from liftpath.errors import LiftpathError
from liftpath.site.model import SHIELD_PRIORITIES, ShieldRules, Site

AT_REST = 1e-6
"""axis speed under which a crane counts as standing still"""


@dataclass(frozen=True)
class ShieldConfig:
    """The shield's static settings: the site's zones and how far ahead it predicts."""

    rules: ShieldRules
    horizon: int
    """control steps predicted: one at the command, then braking from top speed to a stop"""

    @classmethod
    def for_site(cls, site: Site, dt: float = 0.5) -> ShieldConfig:
        rules = site.rules.shield
        if rules.priority not in SHIELD_PRIORITIES:
            raise LiftpathError(
                f"rules.shield.priority: {rules.priority!r} is not one of "
                f"{', '.join(SHIELD_PRIORITIES)}"
            )
        if len(site.cranes) > 2:
            raise LiftpathError(f"the shield guards one or two cranes, not {len(site.cranes)}")
        braking = max(
            math.ceil(v / (a * dt))
            for c in site.cranes
            for v, a in zip(c.max_speed, c.max_accel, strict=True)
        )
        return cls(rules=rules, horizon=1 + braking)


@dataclass(frozen=True)
class ShieldedEnv(DualCraneEnv):
    """The environment with every command passed through the shield first.

    ``info`` gains ``shield_intervened`` (n,): the shield changed that crane's command (slowed
    it, braked it, or backed it off), and ``shield_command`` (n, 3): what the drives obeyed.
    """

    guard: ShieldConfig | None = None

    def step(
        self, key: chex.PRNGKey, state: EnvState, action: chex.Array, params: EnvParams
    ) -> tuple:
        command, state, intervened = shield_command(self, params, state, action)
        out = DualCraneEnv.step(self, key, state, command, params)
        return *out[:5], out[5] | {"shield_intervened": intervened, "shield_command": command}

    def step_no_reset(self, state: EnvState, action: chex.Array, params: EnvParams) -> tuple:
        command, state, intervened = shield_command(self, params, state, action)
        out = DualCraneEnv.step_no_reset(self, state, command, params)
        return *out[:5], out[5] | {"shield_intervened": intervened, "shield_command": command}


def shielded(env: DualCraneEnv, site: Site, dt: float = 0.5) -> ShieldedEnv:
    """``env`` guarded by the shield with ``site``'s zones (``rules.shield``)."""
    if isinstance(env, ShieldedEnv):
        return env
    return ShieldedEnv(
        plan=env.plan,
        n_cranes=env.n_cranes,
        obs_size=env.obs_size,
        guard=ShieldConfig.for_site(site, dt),
    )


def shield_command(
    env: ShieldedEnv, params: EnvParams, state: EnvState, action: chex.Array
) -> tuple[chex.Array, EnvState, chex.Array]:
    """(the command the drives obey (n, 3), the state with the shield's memory updated, which
    cranes' commands the shield changed (n,)) for one environment's ``action``."""
    cfg, mem = env.guard, state.shield
    asked = commanded(state, action)
    wanted = jnp.where((mem.backing > 0)[:, None], mem.retreat, asked * _slow_down(cfg, mem))
    options = _options(wanted)  # (C, n, 3), every crane braking last
    safe, margin = _envelopes(env, params, state, wanted)
    choice = _choose(cfg, params, state, safe)
    command = options[choice]
    held = jnp.any(jnp.abs(wanted - command) > 0, -1)
    margin = jnp.where(choice < safe.shape[0], margin[jnp.minimum(choice, safe.shape[0] - 1)], 0.0)
    mem = _back_off(cfg, params, state, mem, asked, held).replace(margin=margin, held=held)
    intervened = jnp.any(jnp.abs(command - asked) > 1e-6, -1)
    return command, state.replace(shield=mem), intervened


def envelope(
    env: DualCraneEnv, params: EnvParams, state: EnvState, command: chex.Array
) -> tuple[chex.Array, chex.Array]:
    """Whether the braking envelope of ``command`` (n, 3) keeps every rule with the stop zone's
    margin (one flag for all cranes), and each crane's least margin in it [m] (n,)."""
    cfg = env.guard
    rules, checked = _stop_zone(env, params)
    present = task_fields(state).present
    cap = env.plan.cap

    def step(s: EnvState, k: chex.Array) -> tuple:
        s, _, _ = transition(params, s, jnp.where(k == 0, command, 0.0))
        clr = env.clearance(checked, s)
        ok = jnp.all(clr.external_ok | ~present) & jnp.all(clr.internal_ok)
        external = jnp.where(clr.exempt | ~present, cap, clr.external - rules[0])
        internal = jnp.min(clr.internal - rules[1], initial=cap)
        return s, (ok, jnp.minimum(external, internal))

    _, (ok, margin) = jax.lax.scan(step, state, jnp.arange(cfg.horizon))
    return jnp.all(ok), jnp.min(margin, 0)


def _envelopes(
    env: DualCraneEnv, params: EnvParams, state: EnvState, wanted: chex.Array
) -> tuple[chex.Array, chex.Array]:
    """``envelope`` of every option of ``_options`` but the last, (C - 1,) flags and (C - 1, n)
    margins, from two simulations instead of one an option.

    Every crane braking from here keeps every rule: it is the tail of the envelope accepted at
    the last step. So of the options' envelopes only what the commands change is checked: each
    crane's own envelope (its command, then braking) against the site, with both cranes'
    envelopes against each other; and with two cranes, each crane's envelope against the other
    braking, a query of the cranes alone, with the other's module where it rests while the other
    brakes. A braking crane's margin is its margin to the other.
    """
    cfg = env.guard
    rules, checked = _stop_zone(env, params)
    present = task_fields(state).present
    cap = env.plan.cap
    n = state.q.shape[0]

    def mixed(a: EnvState, b: EnvState, k: int) -> EnvState:
        """Crane k as in ``a``, the other as in ``b``."""
        mine = (jnp.arange(n) == k)[:, None]
        return a.replace(
            q=jnp.where(mine, a.q, b.q), loaded=jnp.where(mine[:, 0], a.loaded, b.loaded)
        )

    def step(carry: tuple, k: chex.Array) -> tuple:
        moving, braking = carry
        moving, _, _ = transition(params, moving, jnp.where(k == 0, wanted, 0.0))
        braking, _, _ = transition(params, braking, jnp.zeros_like(wanted))
        clr = env.clearance(checked, moving)
        site_ok = clr.external_ok | ~present  # (n,)
        site_margin = jnp.where(clr.exempt | ~present, cap, clr.external - rules[0])
        both = jnp.min(clr.internal - rules[1], initial=cap)
        ok = [jnp.all(site_ok) & jnp.all(clr.internal_ok)]
        margin = [jnp.minimum(site_margin, both)]
        if n == 2:
            for k_alone in range(2):
                # the other braking: its module may rest where it hangs in ``moving``
                internal, internal_ok, modules_ok = env.internal_clearance(
                    checked, mixed(moving, braking, k_alone)
                )
                apart = jnp.min(internal - rules[1], initial=cap)
                alone = jnp.arange(2) == k_alone
                ok.append(site_ok[k_alone] & jnp.all(internal_ok) & modules_ok[k_alone])
                margin.append(jnp.where(alone, jnp.minimum(site_margin, apart), apart))
        return (moving, braking), (jnp.stack(ok), jnp.stack(margin))

    steps = jnp.arange(cfg.horizon)
    _, (ok, margin) = jax.lax.scan(step, (state, state), steps)
    return jnp.all(ok, 0), jnp.min(margin, 0)


def _stop_zone(env: ShieldedEnv, params: EnvParams) -> tuple[chex.Array, EnvParams]:
    """The rules with the stop zone's margin on the 0.6 m and 2 m rules (the corridor's own rule
    stays), and the parameters that check them."""
    stop = env.guard.rules.stop_margin_m
    rules = params.rules.at[0].add(stop).at[1].add(stop)
    return rules, params.replace(rules=rules)


def _slow_down(cfg: ShieldConfig, mem: ShieldMemory) -> chex.Array:
    """(n, 1) the speed fraction the slow-down zone leaves each crane."""
    r = cfg.rules
    depth = jnp.clip(mem.margin / max(r.slow_down_m, 1e-9), 0.0, 1.0)
    return (r.slow_down_speed + (1.0 - r.slow_down_speed) * depth)[:, None]


def _options(wanted: chex.Array) -> chex.Array:
    """(C, n, 3) the joint commands the shield may choose, best first: every crane as wanted;
    with two cranes, each alone as wanted and the other braking; last, every crane braking."""
    brake = jnp.zeros_like(wanted)
    if wanted.shape[0] == 1:
        return jnp.stack([wanted, brake])
    first, second = brake.at[0].set(wanted[0]), brake.at[1].set(wanted[1])
    return jnp.stack([wanted, first, second, brake])


def _choose(cfg: ShieldConfig, params: EnvParams, state: EnvState, safe: chex.Array) -> chex.Array:
    """Index into ``_options`` of the first safe option; where only one crane may move, either
    alone, the crane with right of way moves."""
    if safe.shape[0] == 1:
        return jnp.where(safe[0], 0, 1)
    either = 1 + _right_of_way(cfg, params, state)
    alone = jnp.select([safe[1] & safe[2], safe[1], safe[2]], [either, 1, 2], 3)
    return jnp.where(safe[0], 0, alone)


def _right_of_way(cfg: ShieldConfig, params: EnvParams, state: EnvState) -> chex.Array:
    """0 or 1: the crane that moves first when the shield must choose (two cranes)."""
    priority = cfg.rules.priority
    if priority == "loaded":
        carrying = state.loaded & ~state.done
        return jnp.where(carrying[1] & ~carrying[0], 1, 0)
    if priority == "lower":
        return jnp.where(params.cranes.jib_z[1] < params.cranes.jib_z[0], 1, 0)
    return jnp.int32(0)


def _back_off(
    cfg: ShieldConfig,
    params: EnvParams,
    state: EnvState,
    mem: ShieldMemory,
    asked: chex.Array,
    held: chex.Array,
) -> ShieldMemory:
    """Counts down backing off; starts it for the crane without right of way when both cranes
    stand still, held, neither already backing off."""
    backing = jnp.maximum(mem.backing - 1, 0)
    if state.q.shape[0] == 1:
        return mem.replace(backing=backing)
    still = jnp.all(jnp.abs(state.v) < AT_REST)
    stuck = jnp.all(held) & jnp.all(mem.held) & still & jnp.all(mem.backing == 0)
    other = 1 - _right_of_way(cfg, params, state)
    starts = stuck & (jnp.arange(2) == other)
    return mem.replace(
        backing=jnp.where(starts, cfg.rules.back_off_steps, backing),
        retreat=jnp.where(starts[:, None], -asked, mem.retreat),
    )
