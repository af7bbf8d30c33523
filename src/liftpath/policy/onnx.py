"""ONNX export of trained policies: one self-contained model per crane and a JSON sidecar.

Each model maps its crane's observations (batch, 28) float32 to that crane's deterministic action
(batch, 3) = clip(mean, -1, 1), exactly ``networks.deterministic_action``: the observation
normalisation, the actor and, in a residual policy, the scripted prior with its detour and gate
and the crane's limits, all inside the graph. jax2onnx traces the JAX function itself, so there is
no second implementation to keep in step. Exporting needs jax2onnx (``liftpath[export]``);
running the models needs only onnxruntime (``liftpath.plan.rl.OnnxPolicy``).

The sidecar ``onnx.json`` (``liftpath-onnx/1``) is described in docs/formats.md.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from importlib.metadata import version
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from liftpath.env.observe import (
    GOAL_COARSE_M,
    GOAL_FINE_M,
    OBS_ENTRIES,
    OBS_LAYOUT,
    OBS_SIZE,
)
from liftpath.errors import LiftpathError
from liftpath.files import atomic_write
from liftpath.policy import networks as nn
from liftpath.policy.io import CRANE_NAMES, bundled_folder, load_policy

FORMAT = "liftpath-onnx/1"
SIDECAR = "onnx.json"
OPSET = 21
"""ONNX opset of the exported graphs (onnxruntime 1.20 and later run it)"""
CHECK_SAMPLES = 4096
"""random observations on which the export compares onnxruntime with JAX"""
TOLERANCE = 1e-5
"""largest difference between the two allowed on any action entry"""


def n_cranes(nets: dict) -> int:
    """How many cranes a policy drives: the prior's rows, else two (one network each or shared)."""
    return int(nets["prior"]["v_max"].shape[0]) if "prior" in nets else len(CRANE_NAMES)


def crane_action(nets: dict, stats: dict, k: int) -> Callable[[jax.Array], jax.Array]:
    """Crane ``k``'s deterministic action (..., 3) as a function of its observations
    (..., OBS_SIZE).

    With one shared network every crane uses it, with its own prior constants.
    """
    prior = nets.get("prior")
    body = {key: v for key, v in nets.items() if key != "prior"}
    j = min(k, jax.tree_util.tree_leaves(body)[0].shape[0] - 1)
    net, st = (jax.tree_util.tree_map(lambda x: x[j], t) for t in (body, stats))
    c = None if prior is None else jax.tree_util.tree_map(lambda x: x[k], prior)

    def act(obs: jax.Array) -> jax.Array:
        mean, _, _ = nn.apply_one(net, st, obs, c)
        return jnp.clip(mean, -1.0, 1.0)

    return act


def sample_observations(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` observations (n, OBS_SIZE) float32 over the ranges the environment produces.

    Errors to the target are log-uniform from 1e-4 to 1 (scaled), so that the gate, the plan
    tolerance and the set-down are all met often; the other crane stands anywhere within 70 m
    with its hook anywhere on its jib, so that the detour rule fires.
    """
    u = rng.uniform
    phi, other = u(-np.pi, np.pi, n), u(-np.pi, np.pi, n)
    error = rng.choice([-1.0, 1.0], (n, 3)) * 10.0 ** u(-4.0, 0.0, (n, 3))
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    flag = rng.random((n, 4)) < [0.5, 0.1, 0.8, 0.5]  # loaded, done, other present, it loaded
    mast, bearing = u(0.05, 0.7, n), u(-np.pi, np.pi, n)
    own = [np.sin(phi), np.cos(phi), u(0.05, 1, n), u(0, 1, n), *u(-1, 1, (3, n)), *error.T]
    own += [flag[:, 0], flag[:, 1], u(-0.2, 1, n), *direction.T]
    theirs = [flag[:, 2], np.sin(other), np.cos(other), u(0.05, 1, n), u(0, 1, n)]
    theirs += [*u(-1, 1, (3, n)), flag[:, 3], u(-0.2, 1, n)]
    theirs += [mast * np.cos(bearing), mast * np.sin(bearing)]
    goal = rng.choice([-1.0, 1.0], (n, 3)) * 10.0 ** u(-2.0, 1.7, (n, 3))  # [m], 1 cm to 50 m
    extra = [*np.tanh(goal.T / GOAL_COARSE_M), *np.tanh(goal.T / GOAL_FINE_M), u(0, 1, n)]
    extra += [u(0.2, 0.6, n), u(0.2, 0.6, n)]  # reach and jib height / 100 m
    framed = [np.sin(other - phi), np.cos(other - phi), *u(-0.7, 0.7, (2, n)), u(-0.4, 0.1, n)]
    present = flag[:, 2]
    obs = np.stack(own + [t * present for t in theirs] + extra + [t * present for t in framed], 1)
    return np.clip(obs, -1.0, 1.0).astype(np.float32)


def export_onnx(policy: str | Path, out: str | Path) -> dict:
    """Write ``TowerCrane1.onnx``, ``TowerCrane2.onnx`` and ``onnx.json`` for a policy folder
    (or ``bundled``) into ``out``; returns the sidecar.

    Example: ``export_onnx("runs/train/c3", "deploy")``.
    """
    nets, stats, meta = load_policy(policy)
    names = CRANE_NAMES[: n_cranes(nets)]
    obs = sample_observations(np.random.default_rng(0), CHECK_SAMPLES)
    models, worst = {}, 0.0
    for k, name in enumerate(names):
        act = crane_action(nets, stats, k)
        models[name] = trace_model(act, name)
        worst = max(worst, _difference(models[name], act, obs))
    if not worst <= TOLERANCE:
        raise RuntimeError(f"the exported models differ from the JAX policy by {worst:g}")
    sidecar = _sidecar(policy, nets, meta, names) | {
        "check": {"observations": CHECK_SAMPLES, "max_abs_diff": worst}
    }
    out = Path(out)
    for name, data in models.items():
        atomic_write(out / f"{name}.onnx", data)
    atomic_write(out / SIDECAR, json.dumps(sidecar, indent=2) + "\n")
    return sidecar


def trace_model(act: Callable[[jax.Array], jax.Array], name: str) -> bytes:
    """The serialised ONNX model of ``act`` (batch, OBS_SIZE) -> (batch, 3), checked by
    onnx.checker."""
    try:
        import onnx
        from jax2onnx import to_onnx
    except ImportError:
        raise LiftpathError("export-onnx needs jax2onnx (pip install 'liftpath[export]')") from None
    model = to_onnx(
        act,
        [("batch", OBS_SIZE)],
        model_name=name,
        opset=OPSET,
        input_names=["obs"],
        output_names=["action"],
    )
    model.doc_string = f"{name}: deterministic action (batch, 3) of a liftpath policy"
    onnx.helper.set_model_props(model, {"format": FORMAT, "crane": name})
    onnx.checker.check_model(model, full_check=True)
    return model.SerializeToString()


def _difference(data: bytes, act: Callable[[jax.Array], jax.Array], obs: np.ndarray) -> float:
    """Largest |onnxruntime - JAX| over the observations and the three action entries."""
    import onnxruntime as ort

    session = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
    got = session.run(None, {"obs": obs})[0]
    return float(np.abs(got - np.asarray(jax.jit(act)(obs))).max())


def _sidecar(policy: str | Path, nets: dict, meta: dict, names: tuple[str, ...]) -> dict:
    source = (bundled_folder() if str(policy) == "bundled" else Path(policy)) / "policy.npz"
    networks = meta["networks"]
    return {
        "format": FORMAT,
        "cranes": list(names),
        "files": {name: f"{name}.onnx" for name in names},
        "networks": {name: networks[min(k, len(networks) - 1)] for k, name in enumerate(names)},
        "input": {"name": "obs", "shape": ["batch", OBS_SIZE], "dtype": "float32"},
        "output": {"name": "action", "shape": ["batch", 3], "dtype": "float32"},
        "observation": {"layout": OBS_LAYOUT, "size": OBS_SIZE, "entries": list(OBS_ENTRIES)},
        "action": {
            "entries": ["slew", "trolley", "hoist"],
            "range": [-1.0, 1.0],
            "scaling": "commanded velocity = action x the crane's top speed per axis, "
            "rate-limited by its acceleration limits",
            **({"limits": _limits(nets["prior"], names)} if "prior" in nets else {}),
        },
        "computes": meta["action"] + "; normalisation " + meta["normalisation"],
        "site": meta.get("site"),
        "stage": meta.get("stage"),
        "source": {
            "policy": str(policy),
            "format": meta["format"],
            "sha256": hashlib.sha256(source.read_bytes()).hexdigest(),
        },
        "opset": OPSET,
        "exporter": f"jax2onnx {version('jax2onnx')}",
    }


def _limits(prior: dict, names: tuple[str, ...]) -> dict:
    """Each crane's top speeds and accelerations (slew rad/s, trolley m/s, hoist m/s)."""
    return {
        name: {
            "v_max": [round(float(v), 6) for v in prior["v_max"][k]],
            "a_max": [round(float(a), 6) for a in prior["a_max"][k]],
        }
        for k, name in enumerate(names)
    }


def read_sidecar(folder: Path, n: int) -> dict:
    """The sidecar of an ONNX policy folder, checked against what liftpath observes and the
    ``n`` cranes of the site; LiftpathError naming the field otherwise."""
    path = folder / SIDECAR
    if not path.is_file():
        raise LiftpathError(f"{path}: missing (liftpath export-onnx writes it beside the models)")
    try:
        meta = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise LiftpathError(f"{path}: not a readable JSON file ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else None
        raise LiftpathError(f"{path}: format: expected {FORMAT!r}, got {got!r}")
    seen = meta.get("observation")
    seen = seen if isinstance(seen, dict) else {}
    layout, size = seen.get("layout"), seen.get("size")
    if layout != OBS_LAYOUT or size != OBS_SIZE:
        raise LiftpathError(
            f"{path}: observation: the policy observes {layout!r} of size {size!r}, "
            f"liftpath gives {OBS_LAYOUT!r} of size {OBS_SIZE}"
        )
    cranes = meta.get("cranes")
    missing = [c for c in CRANE_NAMES[:n] if not isinstance(cranes, list) or c not in cranes]
    if missing:
        raise LiftpathError(f"{path}: cranes: no model for {', '.join(missing)} (the site has {n})")
    return meta
