"""The ``rl`` method: roll a policy out through the environment and turn the rollout into a plan.

A policy is a callable ``policy(obs) -> action``: observations (n_cranes, 28) as the environment
gives them (``liftpath.env.observe``), actions (n_cranes, 3) in [-1, 1]. ``load_policy`` finds one:

- a folder written by ``liftpath export-onnx``: one ONNX model per crane (``TowerCrane1.onnx``,
  ``TowerCrane2.onnx``) and the sidecar ``onnx.json`` (``liftpath-onnx/1``), run by onnxruntime;
- a policy folder written by ``liftpath train`` (``policy.npz`` and ``policy.json``,
  ``liftpath-policy/1``) without ONNX models, run with JAX;
- ``bundled``: the case-study policies shipped with liftpath (``liftpath/policies``), their ONNX
  models run by onnxruntime;
- ``scripted``: the scripted operator of ``liftpath.operator.scripted`` (raise, travel, lower).
  It is NOT a learned policy; plans and tables label it ``scripted``.

The rollout runs ``env.step_no_reset`` from the lifts' start until every crane has set its module
down, a rule is breached, or the time limit; the plan is the rollout at the environment's control
step. A rollout that breaches a rule or runs out of time is a failed lift. A policy that JAX can
run (the scripted operator, a ``liftpath train`` folder, or ONNX models beside the very
``policy.npz`` they were exported from, as ``bundled`` is) rolls out in one jitted loop
(``jax.lax.while_loop``); ONNX models alone step by step through onnxruntime.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from liftpath.errors import LiftpathError
from liftpath.liftplan import CraneTrack, Event, LiftPlan
from liftpath.plan.lift import LiftResult
from liftpath.plan.storey import LiftMaker, LiftScene
from liftpath.plan.timing import Chain, Sampled, unwrap_path
from liftpath.site.model import Obstacle, Site

Policy = Callable[[np.ndarray], np.ndarray]


@functools.partial(jax.jit, static_argnums=0)
def _step(env: object, state: object, action: jax.Array, params: object) -> tuple:
    return env.step_no_reset(state, action, params)


RECORDED = ("q", "action", "loaded", "attached", "released", "shielded")
"""what a rollout keeps of every step's info"""


def _recorded(info: dict, n: int) -> dict:
    """A step's info as the rollout records it; ``shielded``: the shield changed a command."""
    shielded = info.get("shield_intervened", jnp.zeros((n,), bool))
    return {k: info[k] for k in RECORDED[:-1]} | {"shielded": shielded}


@functools.partial(jax.jit, static_argnums=(0, 1, 2))
def _rollout(
    env: object,
    act: Callable,
    max_steps: int,
    theta: object,
    params: object,
    state: object,
    obs: jax.Array,
) -> dict:
    """The whole rollout in one jitted loop (``lax.while_loop``, ending with the episode): each
    step's info in buffers of ``max_steps`` rows, the number of steps taken and how it ended."""
    n = state.q.shape[0]
    shapes = {"q": (n, 3), "action": (n, 3)} | {k: (n,) for k in RECORDED[2:]}
    kinds = dict.fromkeys(RECORDED[2:], bool)
    buffers = {k: jnp.zeros((max_steps, *s), kinds.get(k, jnp.float32)) for k, s in shapes.items()}

    def running(carry: tuple) -> jax.Array:
        i, _, _, over, _, _ = carry
        return (i < max_steps) & ~over

    def step(carry: tuple) -> tuple:
        i, state, obs, _, _, buffers = carry
        action = jnp.clip(act(theta, params, state, obs), -1.0, 1.0)
        obs, state, _, terminated, truncated, info = env.step_no_reset(state, action, params)
        seen = _recorded(info, n)
        buffers = {k: b.at[i].set(seen[k].astype(b.dtype)) for k, b in buffers.items()}
        ended = {"success": info["success"], "collision": info["collision"]}
        return i + 1, state, obs, terminated | truncated, ended, buffers

    ended = {"success": jnp.zeros((), bool), "collision": jnp.zeros((), bool)}
    start = (jnp.zeros((), jnp.int32), state, obs, jnp.zeros((), bool), ended, buffers)
    steps, _, _, _, ended, buffers = jax.lax.while_loop(running, step, start)
    return {**buffers, **ended, "steps": steps}


def _stepwise(
    env: object, policy: Policy, params: object, state: object, obs: object, max_steps: int
) -> dict:
    """The rollout step by step (a policy JAX cannot run), recorded as ``_rollout`` records it."""
    step = functools.partial(_step, env)
    steps: dict[str, list] = {k: [] for k in RECORDED}
    info = {"success": False, "collision": False}
    for _ in range(max_steps):
        action = np.clip(np.asarray(policy(np.asarray(obs)), float), -1, 1)
        obs, state, _, terminated, truncated, info = step(state, jnp.asarray(action), params)
        for k, value in _recorded(info, state.q.shape[0]).items():
            steps[k].append(np.asarray(value))
        if bool(terminated) or bool(truncated):
            break
    out = {k: np.stack(v) for k, v in steps.items()}
    ended = {"success": bool(info["success"]), "collision": bool(info["collision"])}
    return {**out, **ended, "steps": len(steps["q"])}


BUNDLED = Path(__file__).resolve().parent.parent / "policies"
"""where liftpath's own trained policies live"""


def _scripted(theta: None, params: object, state: object, obs: jax.Array) -> jax.Array:
    from liftpath.operator.scripted import scripted_action

    return scripted_action(params, state)


def _networks(theta: tuple, params: object, state: object, obs: jax.Array) -> jax.Array:
    from liftpath.policy.networks import deterministic_action

    return deterministic_action(*theta, obs)


class ScriptedOperator:
    """The scripted operator as a policy (it reads the environment state, not only obs)."""

    label = "scripted"
    jax_policy = (_scripted, None)
    """(act(theta, params, state, obs), theta): the policy as JAX runs it in a rollout"""

    def __init__(self) -> None:
        self._act = jax.jit(functools.partial(_scripted, None))
        self.params = None
        self.state = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self._act(self.params, self.state, obs))


class OnnxPolicy:
    """A folder written by ``liftpath export-onnx``: one ONNX model per crane, run by
    onnxruntime, each mapping its crane's observations (batch, 28) to actions (batch, 3).

    The sidecar must declare liftpath's observation layout and size, and each model's input must
    be (batch, 28) float32; anything else is a LiftpathError naming the problem.
    """

    label = "rl"

    def __init__(self, folder: Path, n_cranes: int) -> None:
        import onnxruntime as ort
        from onnxruntime.capi import onnxruntime_pybind11_state as ort_errors

        from liftpath.env.observe import OBS_SIZE
        from liftpath.policy.io import CRANE_NAMES
        from liftpath.policy.onnx import read_sidecar

        self.meta = read_sidecar(folder, n_cranes)
        self.jax_policy = _exported_from(folder, self.meta)
        options = ort.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = 1  # 28 inputs: no threads
        self.sessions = []
        for name in CRANE_NAMES[:n_cranes]:
            path = folder / f"{name}.onnx"
            if not path.is_file():
                raise LiftpathError(f"{path}: missing (the sidecar lists {name})")
            try:
                session = ort.InferenceSession(str(path), options, ["CPUExecutionProvider"])
            except (
                ort_errors.Fail,
                ort_errors.InvalidArgument,
                ort_errors.InvalidGraph,
                ort_errors.InvalidProtobuf,
                ort_errors.NotImplemented,
            ) as e:
                first = (str(e).strip().splitlines() or [type(e).__name__])[0]
                raise LiftpathError(f"{path}: not a model onnxruntime can load ({first})") from None
            _check_signature(path, session, OBS_SIZE)
            self.sessions.append((session, session.get_inputs()[0].name))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, np.float32)
        out = [s.run(None, {name: obs[k : k + 1]})[0] for k, (s, name) in enumerate(self.sessions)]
        return np.clip(np.concatenate(out), -1.0, 1.0)


def _exported_from(folder: Path, meta: dict) -> tuple | None:
    """The networks ONNX models were exported from, where they lie beside them (the sidecar's
    sha256 of ``policy.npz`` matches): the same policy, run by JAX in one jitted rollout."""
    import hashlib

    from liftpath.policy.io import load_policy as load_trained

    source = folder / "policy.npz"
    want = (meta.get("source") or {}).get("sha256")
    if not want or not source.is_file():
        return None
    if hashlib.sha256(source.read_bytes()).hexdigest() != want:
        return None
    nets, stats, _ = load_trained(folder)
    return _networks, (nets, stats)


def _check_signature(path: Path, session: object, obs_size: int) -> None:
    """One float32 input (batch, obs_size) and one output (batch, 3), or a LiftpathError."""
    ins, outs = session.get_inputs(), session.get_outputs()
    shapes = [x.shape for x in (*ins, *outs)]
    wanted = f"one float32 input (batch, {obs_size}) and one output (batch, 3)"
    if len(ins) != 1 or len(outs) != 1:
        raise LiftpathError(f"{path}: {len(ins)} inputs and {len(outs)} outputs, expected {wanted}")
    if len(shapes[0]) != 2 or shapes[0][1] != obs_size or ins[0].type != "tensor(float)":
        raise LiftpathError(
            f"{path}: input {ins[0].name!r} is {ins[0].type} of shape {shapes[0]}, expected "
            f"{wanted}: the model does not take liftpath's observations"
        )
    if len(shapes[1]) != 2 or shapes[1][1] != 3:
        raise LiftpathError(f"{path}: output of shape {shapes[1]}, expected {wanted}")


class TrainedPolicy:
    """A ``liftpath train`` policy folder: the networks' deterministic action (no noise)."""

    label = "rl"

    def __init__(self, folder: Path) -> None:
        from liftpath.policy.io import load_policy as load_trained
        from liftpath.policy.networks import deterministic_action

        nets, stats, self.meta = load_trained(folder)
        self.jax_policy = (_networks, (nets, stats))
        self._act = jax.jit(functools.partial(deterministic_action, nets, stats))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self._act(jnp.asarray(obs, jnp.float32)))


def load_policy(spec: str | Path, n_cranes: int) -> Policy:
    """A policy from a folder, ``bundled`` or ``scripted``; LiftpathError if there is none.

    ``bundled`` and a folder with ONNX models run through onnxruntime; a ``liftpath train``
    folder (``policy.npz``) without them runs through JAX.
    """
    from liftpath.policy.onnx import SIDECAR

    if str(spec) == "scripted":
        return ScriptedOperator()
    folder = BUNDLED if str(spec) == "bundled" else Path(spec)
    files = [folder / f"TowerCrane{k + 1}.onnx" for k in range(n_cranes)]
    if str(spec) == "bundled" or (folder / SIDECAR).is_file() or any(f.is_file() for f in files):
        return OnnxPolicy(folder, n_cranes)
    if (folder / "policy.npz").is_file():
        return TrainedPolicy(folder)
    raise LiftpathError(
        f"--policy {spec}: no trained policy available ({folder}; expected "
        f"{', '.join(f.name for f in files)} and {SIDECAR}, or policy.npz); use --policy "
        "scripted for the scripted operator"
    )


def rollout_plan(
    site: Site,
    modules: tuple[str, ...],
    policy: Policy,
    dt: float = 0.5,
    max_steps: int = 1200,
    shield: bool = False,
) -> tuple[LiftPlan, bool, str, float]:
    """Roll ``policy`` out on the lifts of ``modules`` from the cranes' starts, every command
    through the anti-collision shield if ``shield`` (``liftpath.shield``).

    Returns the plan, whether every lift succeeded, why not, and the rollout's wall time [s]."""
    from liftpath.env.tasks import case_study_tasks

    lifting = dataclasses.replace(site, current_lifts=tuple(modules))
    tasks = case_study_tasks(lifting, "c3" if len(site.cranes) == 2 else "c1")
    record, q0, wall = _roll(lifting, tasks, policy, dt, max_steps, shield)
    steps, n = record["steps"], len(site.cranes)
    qs = np.concatenate([q0[None], record["q"][:steps]])
    a = np.concatenate([np.zeros((1, n, 3)), record["action"][:steps]])
    lo = np.concatenate([np.zeros((1, n), bool), record["loaded"][:steps]])
    held = np.concatenate([np.zeros((1, n), bool), record["shielded"][:steps]])
    events = _events(record, dt, n)
    t = np.arange(len(qs)) * dt
    tracks = []
    lifts = {site.crane_index(site.module(m).crane): m for m in modules}
    for k in range(n):
        m = lifts.get(k)
        tracks.append(
            CraneTrack(
                crane=site.cranes[k].id,
                module=m,
                t=t,
                q=qs[:, k],
                action=a[:, k],
                loaded=lo[:, k],
                events=tuple(Event(kind, tt, m) for kind, tt in events[k]) if m else (),
                shielded=held[:, k] if shield else None,
            )
        )
    label = getattr(policy, "label", "rl")
    metrics = {"shield_interventions": int(np.sum(np.any(held, -1)))} if shield else {}
    plan = LiftPlan(site=site.name, method=label, dt=dt, cranes=tuple(tracks), metrics=metrics)
    return plan, bool(record["success"]), _why(record), wall


def policy_lift(
    site: Site,
    k: int,
    module: str,
    q_from: np.ndarray,
    rest: np.ndarray,
    obstacles: tuple[Obstacle, ...],
    policy: Policy,
    dt: float = 0.5,
    max_steps: int = 1200,
) -> LiftResult:
    """Crane ``k``'s lift of ``module`` by ``policy`` from ``q_from``, the other cranes standing
    at ``rest`` (n, 3) and ``obstacles`` added to the site (the modules set so far): the lift of
    ``plan_storey`` for the ``rl`` method, its trajectory the rollout at the control step."""
    from liftpath.env.tasks import case_study_tasks

    starts = [q_from if j == k else rest[j] for j in range(len(site.cranes))]
    cranes = tuple(
        dataclasses.replace(c, start=tuple(float(x) for x in q))
        for c, q in zip(site.cranes, starts, strict=True)
    )
    lifting = dataclasses.replace(
        site, cranes=cranes, obstacles=site.obstacles + obstacles, current_lifts=(module,)
    )
    crane = site.cranes[k]
    t0 = time.perf_counter()
    tasks = case_study_tasks(lifting, "c2" if len(cranes) == 2 else "c1")
    record, q0, _ = _roll(lifting, tasks, policy, dt, max_steps, shield=False, timed=False)
    spent = time.perf_counter() - t0
    if not record["success"]:
        why = f"the policy's lift: {_why(record)}"
        return LiftResult(crane.id, module, False, reason=why, planning_time_s=spent)
    q = np.concatenate([q0[None, k], record["q"][: record["steps"], k]])
    events = dict(_events(record, dt, len(cranes))[k])
    motion = Sampled(np.arange(len(q)) * dt, unwrap_path(q))
    v_max, a_max = (np.asarray(x, float) for x in (crane.max_speed, crane.max_accel))
    return LiftResult(
        crane.id,
        module,
        True,
        trajectory=Chain((motion,), v_max, a_max),
        t_pick=events["pick"],
        t_release=events["release"],
        planning_time_s=spent,
    )


def policy_lifts(policy: Policy, max_steps: int = 1200) -> LiftMaker:
    """The storey's lifts (``plan.storey.plan_storey``) rolled out by ``policy``."""

    def lift(
        site: Site, k: int, module: str, q_from: np.ndarray, scene: LiftScene, config: object
    ) -> LiftResult:
        return policy_lift(
            site, k, module, q_from, scene.rest, scene.obstacles, policy, max_steps=max_steps
        )

    return lift


def _roll(
    lifting: Site,
    tasks: object,
    policy: Policy,
    dt: float,
    max_steps: int,
    shield: bool,
    timed: bool = True,
) -> tuple[dict, np.ndarray, float]:
    """The rollout of ``policy`` on ``tasks`` (a pool of one: the lifts of ``lifting``): what it
    recorded (``_rollout``'s buffers on the host), the cranes' start q (n, 3) and its wall time
    [s]; where JAX runs the policy and ``timed``, a second run after the one that compiles."""
    from liftpath.env import make

    env, params = make(site=lifting, tasks=tasks, dt=dt, max_steps=max_steps)
    if shield:
        from liftpath.shield import shielded

        env = shielded(env, lifting, dt)
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    jax_policy = getattr(policy, "jax_policy", None)
    if jax_policy is not None:
        run = functools.partial(_rollout, env, jax_policy[0], max_steps)
        if timed:
            jax.block_until_ready(run(jax_policy[1], params, state, obs))  # compile
        t0 = time.perf_counter()
        record = jax.device_get(run(jax_policy[1], params, state, obs))
    else:
        t0 = time.perf_counter()
        record = _stepwise(env, policy, params, state, obs, max_steps)
    return record, np.asarray(state.q), time.perf_counter() - t0


def _events(record: dict, dt: float, n: int) -> dict[int, list[tuple[str, float]]]:
    """Each crane's pick and release events (kind, time [s]) of a rollout, in time order."""
    events: dict[int, list[tuple[str, float]]] = {k: [] for k in range(n)}
    for kind, key in (("pick", "attached"), ("release", "released")):
        for i, k in zip(*np.nonzero(record[key][: record["steps"]]), strict=True):
            events[int(k)].append((kind, (int(i) + 1) * dt))
    for k in events:
        events[k].sort(key=lambda e: e[1])
    return events


def _why(record: dict) -> str:
    """Why a rollout failed ("" if it succeeded)."""
    if record["success"]:
        return ""
    return "a clearance rule was breached" if record["collision"] else "time limit reached"
