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

The slow-down zone: each crane's clearances as the environment measured them at its last step,
beyond the stop zone, scale its command, linearly from full speed at ``slow_down_m`` to
``slow_down_speed`` at the stop zone (as a site's anti-collision system measures its zones from
where the crane is).

Cheap where nothing is near (``_checked_envelopes``): a bound from the clearances the
environment measured at its last step decides most steps without a query, queries of the
envelope's first steps (the braking after them bounded) most of the rest, the commands' whole
envelope nearly all the others, and every option is checked only where the commands are
refused; over a batch each check runs only for the environments that need it. The commands are
those of checking every option at every step (``ShieldConfig.quick`` false).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import chex
import jax
import jax.numpy as jnp

from liftpath.crane.kinematics import hook_position, step_motion
from liftpath.crane.parts import HOOK_HALF_WIDTH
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
    quick: bool = True
    """decide by the cheapest check that suffices (``_checked_envelopes``); false: check every
    option's envelope exactly at every step (the same commands, several times slower)"""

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
        return _remembered(out, intervened, command)

    def step_no_reset(self, state: EnvState, action: chex.Array, params: EnvParams) -> tuple:
        command, state, intervened = shield_command(self, params, state, action)
        out = DualCraneEnv.step_no_reset(self, state, command, params)
        return _remembered(out, intervened, command)


def _remembered(out: tuple, intervened: chex.Array, command: chex.Array) -> tuple:
    """A step's output with the clearances it found kept in the shield's memory (keyed by the
    step and configuration they belong to: a new episode's start matches neither) and the
    shield's flags in ``info``."""
    obs, state, reward, terminated, truncated, info = out
    seen = state.shield.seeing(
        info["episode_length"],
        info["q"],
        info["external_clearance"],
        info["in_corridor"],
        info["internal_clearance"],
    )
    info = info | {"shield_intervened": intervened, "shield_command": command}
    return obs, state.replace(shield=seen), reward, terminated, truncated, info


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
    wanted = jnp.where(
        (mem.backing > 0)[:, None], mem.retreat, asked * _slow_down(env, params, state)
    )
    options = _options(wanted)  # (C, n, 3), every crane braking last
    if cfg.quick:
        clear = _quick_test(env, params, state, wanted)[0]
        safe = _checked_envelopes(env)(clear, params, state, wanted)
    else:
        safe = _envelopes(env, params, state, wanted)
    command = options[_choose(cfg, params, state, safe)]
    held = jnp.any(jnp.abs(wanted - command) > 0, -1)
    mem = _back_off(cfg, params, state, mem, asked, held).replace(held=held)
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
) -> chex.Array:
    """``envelope``'s verdict on every option of ``_options`` but the last, (C - 1,) flags,
    from two simulations instead of one an option.

    Every crane braking from here keeps every rule: it is the tail of the envelope accepted at
    the last step. So of the options' envelopes only what the commands change is checked: each
    crane's own envelope (its command, then braking) against the site, with both cranes'
    envelopes against each other; and with two cranes, each crane's envelope against the other
    braking, a query of the cranes alone, with the other's module where it rests while the other
    brakes.
    """
    cfg = env.guard
    checked = _stop_zone(env, params)[1]
    present = task_fields(state).present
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
        ok = [jnp.all(site_ok) & jnp.all(clr.internal_ok)]
        if n == 2:
            for k_alone in range(2):
                # the other braking: its module may rest where it hangs in ``moving``
                _, internal_ok, modules_ok = env.internal_clearance(
                    checked, mixed(moving, braking, k_alone)
                )
                ok.append(site_ok[k_alone] & jnp.all(internal_ok) & modules_ok[k_alone])
        return (moving, braking), jnp.stack(ok)

    _, ok = jax.lax.scan(step, (state, state), jnp.arange(cfg.horizon))
    return jnp.all(ok, 0)


def _quick_test(
    env: ShieldedEnv, params: EnvParams, state: EnvState, wanted: chex.Array
) -> tuple[chex.Array, chex.Array]:
    """Whether every crane's envelope of ``wanted`` keeps every rule by a bound alone (every
    option then passes, and the first is chosen: what the exact check would choose), and the
    bound on each crane's least margin in it (n,).

    The bound needs no clearance query: from the clearances the environment found in this
    state (``ShieldMemory.seen_*``), each crane's parts move at most the distance its axes can
    travel in the envelope (the command's step, then braking: v^2 / 2a and a rounding of the
    steps), the slew's share scaled by the farthest radius of the parts that are checked. It
    holds only where no hook can attach or release and no load enter an approach corridor in
    the envelope: those change the parts themselves.
    """
    cranes, dt = params.cranes, params.dt
    rules, _ = _stop_zone(env, params)
    mem, t = state.shield, task_fields(state)
    q1, v1 = step_motion(cranes, state.q, state.v, wanted, dt)
    a = cranes.a_max
    travel = jnp.abs(q1 - state.q) + v1**2 / (2 * a) + a * dt**2 / 8 + 1e-3  # (n, 3) per axis
    r = state.q[:, 1] + travel[:, 1]
    load = 0.5 * jnp.hypot(t.load_size[:, 0], t.load_size[:, 1])
    hanging = r + jnp.maximum(load, math.sqrt(2) * HOOK_HALF_WIDTH)
    jibs = jnp.maximum(jnp.maximum(cranes.jib_length, cranes.counter_jib_length), r)
    upper = jnp.maximum(
        hanging, jnp.hypot(jibs + cranes.geom("trolley_length"), cranes.geom("jib_width"))
    )
    moved_by = lambda radius: radius * travel[:, 0] + travel[:, 1] + travel[:, 2]  # noqa: E731
    site_reach = moved_by(upper if _upper_checked(env, params) else hanging)
    site = jnp.where(t.present, mem.seen_site - rules[0] - site_reach, jnp.inf)
    apart = mem.seen_apart - rules[1] - jnp.sum(jnp.where(t.present, moved_by(upper), 0.0))
    bound = jnp.minimum(site, apart)

    hook = hook_position(cranes, state.q)[:, None, :2]
    to_corridors = jnp.min(jnp.linalg.norm(hook - t.corridors[..., :2], axis=-1), -1)
    events = jnp.maximum(rules[2], jnp.maximum(cranes.attach_distance, cranes.release_distance))
    changing = (t.active & ~state.done) | state.loaded
    steady = ~changing | (to_corridors > site_reach + events)
    clear = _seen_now(state) & jnp.all(steady) & jnp.all(bound > 0)
    return clear, bound


def _queried_test(
    env: ShieldedEnv, steps: int, params: EnvParams, state: EnvState, wanted: chex.Array
) -> chex.Array:
    """Whether the envelope of ``wanted`` keeps every rule by ``steps`` clearance queries: its
    first ``steps`` states queried exactly, and the braking from there by ``_quick_test``'s
    bound from the last query's clearances."""
    checked = _stop_zone(env, params)[1]
    present = task_fields(state).present

    def step(carry: tuple, k: chex.Array) -> tuple:
        s, _ = carry
        s, _, _ = transition(params, s, jnp.where(k == 0, wanted, 0.0))
        clr = env.clearance(checked, s)
        ok = jnp.all(clr.external_ok | ~present) & jnp.all(clr.internal_ok)
        return (s, clr), ok

    shapes = jax.eval_shape(env.clearance, checked, state)
    unseen = jax.tree_util.tree_map(lambda x: jnp.zeros(x.shape, x.dtype), shapes)
    (moved, clr), ok = jax.lax.scan(step, (state, unseen), jnp.arange(steps))
    seen = moved.shield.seeing(moved.t, moved.q, clr.external, clr.exempt, clr.internal)
    braking = _quick_test(env, params, moved.replace(shield=seen), jnp.zeros_like(wanted))[0]
    return jnp.all(ok) & braking


def _seen_now(state: EnvState) -> chex.Array:
    """Whether the clearances in the shield's memory were measured in ``state`` (not before
    an episode's first step)."""
    mem = state.shield
    return (mem.seen_t == state.t) & jnp.all(mem.seen_q == state.q)


def _upper_checked(env: ShieldedEnv, params: EnvParams) -> bool:
    """Whether the site's query checks the jibs against anything but the other crane."""
    return params.sweep.upper.shape[-1] > 0 or env.plan.upper_meets_modules


CHUNK = 64
"""environments an exact check gathers at a time: smaller chunks pay more in per-kernel
overhead than they save, larger ones in the rows they run for nothing"""

QUERIED_STEPS = (1, 3)
"""the envelope's first steps queried, the braking after them bounded, before it is checked
whole: each decides about half of the steps the checks before it leave"""


@functools.cache
def _checked_envelopes(env: ShieldedEnv) -> jax.custom_batching.custom_vmap:
    """``_envelopes``, by the cheapest check that decides the shield's choice: where the quick
    test passes, every option is safe; else where the commands' envelope is safe by its first
    steps' queries (``_queried_test``, ``QUERIED_STEPS``) or whole (``envelope``), the others
    are not needed; else all of them are checked.

    Over a batch each check runs only for the environments that need it, gathered in chunks
    (the whole batch at once where over half of it needs the check), so its cost follows how
    many come near something: with random commands in stage C3 about 15 % of the steps need a
    query, 2 % the whole envelope, and 1 % every option. A policy that slews at full speed is
    always within reach of something by the bound, so for it the checks that query do the work.
    """
    tests = [functools.partial(_queried_test, env, k) for k in QUERIED_STEPS]
    tests.append(lambda *args: envelope(env, *args)[0])
    every = functools.partial(_envelopes, env)

    @jax.custom_batching.custom_vmap
    def checked(
        clear: chex.Array, params: EnvParams, state: EnvState, wanted: chex.Array
    ) -> chex.Array:
        def decide(i: int) -> chex.Array:
            if i == len(tests):
                return every(params, state, wanted)
            passes = tests[i](params, state, wanted)
            return jax.lax.cond(passes, lambda: _all_safe(env), lambda: decide(i + 1))

        return jax.lax.cond(clear, lambda: _all_safe(env), lambda: decide(0))

    @checked.def_vmap
    def batched(
        size: int,
        in_batched: tuple,
        clear: chex.Array,
        params: EnvParams,
        state: EnvState,
        wanted: chex.Array,
    ) -> tuple:
        axes = tuple(jax.tree_util.tree_map(lambda b: 0 if b else None, in_batched)[1:])
        args = (params, state, wanted)
        if not in_batched[0] or any(jax.tree_util.tree_leaves(in_batched[1])):
            # batched parameters: nothing to gather
            return jax.vmap(every, in_axes=axes)(*args) | clear[:, None], True
        safe = clear
        for test in tests:
            safe = _on_rows(test, ~safe, args, axes, CHUNK) | safe
        return _on_rows(every, ~safe, args, axes, CHUNK // 4) | safe[:, None], True

    return checked


def _on_rows(fn: Callable, rows: chex.Array, args: tuple, axes: tuple, chunk: int) -> Any:
    """``jax.vmap(fn)`` over the batch ``args`` (batched along ``axes``), run only where ``rows``
    (gathered in chunks of ``chunk``; the whole batch at once where over half of it is to run);
    zeros elsewhere."""
    size = rows.shape[0]
    everyone = jax.vmap(fn, in_axes=axes)
    if chunk >= size // 2:
        return everyone(*args)
    waiting = jnp.nonzero(rows, size=size + chunk, fill_value=0)[0]

    def run(i: chex.Array, out: Any) -> Any:
        idx = jax.lax.dynamic_slice(waiting, (i * chunk,), (chunk,))
        part = jax.tree_util.tree_map(lambda x, ax: x if ax is None else x[idx], args[1:], axes[1:])
        got = everyone(args[0], *part)
        return jax.tree_util.tree_map(lambda o, x: o.at[idx].set(x), out, got)

    def gathered() -> Any:
        empty = jax.tree_util.tree_map(
            lambda s: jnp.zeros(s.shape, s.dtype), jax.eval_shape(everyone, *args)
        )
        return jax.lax.fori_loop(0, (jnp.sum(rows) + chunk - 1) // chunk, run, empty)

    return jax.lax.cond(jnp.sum(rows) > size // 2, lambda: everyone(*args), gathered)


def _all_safe(env: ShieldedEnv) -> chex.Array:
    """``_envelopes``' verdicts with every option safe."""
    return jnp.ones(len(_options(jnp.zeros((env.n_cranes, 3)))) - 1, bool)


def _stop_zone(env: ShieldedEnv, params: EnvParams) -> tuple[chex.Array, EnvParams]:
    """The rules with the stop zone's margin on the 0.6 m and 2 m rules (the corridor's own rule
    stays), and the parameters that check them."""
    stop = env.guard.rules.stop_margin_m
    rules = params.rules.at[0].add(stop).at[1].add(stop)
    return rules, params.replace(rules=rules)


def _slow_down(env: ShieldedEnv, params: EnvParams, state: EnvState) -> chex.Array:
    """(n, 1) the speed fraction the slow-down zone leaves each crane: from its clearances as
    the environment measured them at its last step, beyond the stop zone, to the site (but for
    a load inside its corridor, which keeps the corridor's rule) and to the other crane; 1 at
    ``slow_down_m`` or more, ``slow_down_speed`` at the stop zone and before an episode's first
    step."""
    zone, mem = env.guard.rules, state.shield
    rules, _ = _stop_zone(env, params)
    site = jnp.where(mem.seen_site == -jnp.inf, jnp.inf, mem.seen_site - rules[0])
    margin = jnp.where(_seen_now(state), jnp.minimum(site, mem.seen_apart - rules[1]), 0.0)
    depth = jnp.clip(margin / max(zone.slow_down_m, 1e-9), 0.0, 1.0)
    return (zone.slow_down_speed + (1.0 - zone.slow_down_speed) * depth)[:, None]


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
