"""The ``rl`` method: roll a policy out through the environment and turn the rollout into a plan.

A policy is a callable ``policy(obs) -> action``: observations (n_cranes, 28) as the environment
gives them (``liftpath.env.observe``), actions (n_cranes, 3) in [-1, 1]. ``load_policy`` finds one:

- a folder written by ``liftpath export-onnx``: one ONNX model per crane (``TowerCrane1.onnx``,
  ``TowerCrane2.onnx``) and the sidecar ``onnx.json`` (``liftpath-onnx/1``), run by onnxruntime;
- a policy folder written by ``liftpath train`` (``policy.npz`` and ``policy.json``,
  ``liftpath-policy/1``) without ONNX models, run with JAX;
- ``bundled``: the case-study policies shipped with liftpath (``liftpath/policies``), their ONNX
  models run by onnxruntime;
- ``scripted``: the scripted operator of ``liftpath.env.scripted`` (raise, travel, lower). It is
  NOT a learned policy; plans and tables label it ``scripted``.

The rollout runs ``env.step_no_reset`` (jitted) from the lifts' start until every crane has set its
module down, a rule is breached, or the time limit; the plan is the rollout at the environment's
control step. A rollout that breaches a rule or runs out of time is a failed lift.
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
from liftpath.site.model import Site

Policy = Callable[[np.ndarray], np.ndarray]


@functools.partial(jax.jit, static_argnums=0)
def _step(env: object, state: object, action: jax.Array, params: object) -> tuple:
    return env.step_no_reset(state, action, params)


BUNDLED = Path(__file__).resolve().parent.parent / "policies"
"""where liftpath's own trained policies live"""


class ScriptedOperator:
    """The scripted operator as a policy (it reads the environment state, not only obs)."""

    label = "scripted"

    def __init__(self) -> None:
        from liftpath.env.scripted import scripted_action

        self._act = jax.jit(scripted_action)
        self.params = None
        self.state = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self._act(self.params, self.state))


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
        from liftpath.learn.export import read_sidecar
        from liftpath.learn.policy import CRANE_NAMES

        self.meta = read_sidecar(folder, n_cranes)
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
        from liftpath.learn.networks import deterministic_action
        from liftpath.learn.policy import load_policy as load_trained

        nets, stats, self.meta = load_trained(folder)
        self._act = jax.jit(functools.partial(deterministic_action, nets, stats))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self._act(jnp.asarray(obs, jnp.float32)))


def load_policy(spec: str | Path, n_cranes: int) -> Policy:
    """A policy from a folder, ``bundled`` or ``scripted``; LiftpathError if there is none.

    ``bundled`` and a folder with ONNX models run through onnxruntime; a ``liftpath train``
    folder (``policy.npz``) without them runs through JAX.
    """
    from liftpath.learn.export import SIDECAR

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
    site: Site, modules: tuple[str, ...], policy: Policy, dt: float = 0.5, max_steps: int = 1200
) -> tuple[LiftPlan, bool, str, float]:
    """Roll ``policy`` out on the lifts of ``modules`` from the cranes' starts.

    Returns the plan, whether every lift succeeded, why not, and the rollout's wall time [s]."""
    from liftpath.env import make
    from liftpath.env.tasks import case_study_tasks

    lifting = dataclasses.replace(site, current_lifts=tuple(modules))
    tasks = case_study_tasks(lifting, "c3") if len(site.cranes) == 2 else None
    if tasks is None:
        tasks = case_study_tasks(lifting, "c1")
    env, params = make(site=lifting, tasks=tasks, dt=dt, max_steps=max_steps)
    step = functools.partial(_step, env)
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    jax.block_until_ready(step(state, jnp.zeros((len(site.cranes), 3)), params))  # compile
    t0 = time.perf_counter()
    n = len(site.cranes)
    qs, actions, loads = [np.asarray(state.q)], [np.zeros((n, 3))], [np.zeros(n, bool)]
    events: dict[int, list[tuple[str, float]]] = {k: [] for k in range(n)}
    ok, reason = False, "time limit reached"
    for i in range(max_steps):
        if isinstance(policy, ScriptedOperator):
            policy.params, policy.state = params, state
        action = np.clip(np.asarray(policy(np.asarray(obs)), float), -1, 1)
        obs, state, _, terminated, truncated, info = step(state, jnp.asarray(action), params)
        qs.append(np.asarray(info["q"]))
        actions.append(np.asarray(info["action"]))
        loads.append(np.asarray(info["loaded"]))
        for k in range(n):
            if bool(info["attached"][k]):
                events[k].append(("pick", (i + 1) * dt))
            if bool(info["released"][k]):
                events[k].append(("release", (i + 1) * dt))
        if bool(terminated) or bool(truncated):
            ok = bool(info["success"])
            reason = (
                ""
                if ok
                else ("a clearance rule was breached" if bool(info["collision"]) else reason)
            )
            break
    wall = time.perf_counter() - t0
    t = np.arange(len(qs)) * dt
    q, a, lo = np.stack(qs), np.stack(actions), np.stack(loads)
    tracks = []
    lifts = {site.crane_index(site.module(m).crane): m for m in modules}
    for k in range(n):
        m = lifts.get(k)
        tracks.append(
            CraneTrack(
                crane=site.cranes[k].id,
                module=m,
                t=t,
                q=q[:, k],
                action=a[:, k],
                loaded=lo[:, k],
                events=tuple(Event(kind, tt, m) for kind, tt in events[k]) if m else (),
            )
        )
    label = getattr(policy, "label", "rl")
    return LiftPlan(site=site.name, method=label, dt=dt, cranes=tuple(tracks)), ok, reason, wall
