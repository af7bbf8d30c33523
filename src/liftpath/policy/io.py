"""Trained policies on disk: ``policy.npz`` (networks and observation statistics, bit for bit) and
``policy.json`` (what the networks are and what they observe), in one folder.

The bundled case-study policies live in ``liftpath/policies/`` in the same format.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import jax
import jax.numpy as jnp

from liftpath.env.observe import OBS_LAYOUT, OBS_SIZE
from liftpath.errors import LiftpathError
from liftpath.files import atomic_write
from liftpath.policy import checkpoint
from liftpath.policy import networks as nn

FORMAT = "liftpath-policy/1"
CRANE_NAMES = ("TowerCrane1", "TowerCrane2")


def save_policy(folder: str | Path, nets: dict, stats: dict, info: dict) -> Path:
    """Write a policy folder; ``info`` (stage, site, metrics) goes into the JSON sidecar."""
    folder = Path(folder)
    n_nets = int(jax.tree_util.tree_leaves(nets["actor"])[0].shape[0])
    hidden = [int(w.shape[-1]) for w, _ in nets["actor"][:-1]]
    sidecar = {
        "format": FORMAT,
        "networks": list(CRANE_NAMES[:n_nets]) if n_nets == 2 else ["shared"],
        "obs_size": OBS_SIZE,
        "obs_layout": f"{OBS_LAYOUT} (liftpath.env.observe; the other-crane block zero in C1)",
        "hidden": hidden,
        "activation": "tanh",
        "residual": "prior" in nets,
        "action": "clip(mean, -1, 1): slew, trolley, hoist; mean = "
        + (
            "gate(obs) * actor(normalised obs) + scripted operator with detour(obs) "
            "(liftpath.policy.networks)"
            if "prior" in nets
            else "actor(normalised obs)"
        ),
        "normalisation": "clip((obs - mean) / sqrt(var + 1e-8), -5, 5) where var > 1e-6",
        **info,
    }
    checkpoint.save(folder / "policy.npz", {"nets": nets, "stats": stats}, sidecar)
    atomic_write(folder / "policy.json", json.dumps(sidecar, indent=2) + "\n")
    return folder


def bundled_folder() -> Path:
    """The folder of the policies shipped with liftpath."""
    return Path(str(resources.files("liftpath") / "policies"))


def load_policy(folder: str | Path) -> tuple[dict, dict, dict]:
    """(nets, stats, sidecar) of a policy folder, or of ``bundled``."""
    folder = bundled_folder() if str(folder) == "bundled" else Path(folder)
    path = folder / "policy.npz"
    if not path.is_file():
        raise LiftpathError(f"{folder}: no policy there (policy.npz is missing)")
    meta, arrays = checkpoint.read(path)
    if meta.get("format") != FORMAT:
        raise LiftpathError(f"{path}: not a {FORMAT} file")
    size = meta.get("obs_size")
    if size != OBS_SIZE and size not in EARLIER_LAYOUTS:
        raise LiftpathError(
            f"{path}: the policy reads {size} observation entries, liftpath gives "
            f"{OBS_SIZE} ({OBS_LAYOUT}); retrain it"
        )
    n_nets = len(meta["networks"])
    prior = None
    if meta["residual"]:
        prior = {
            k[len("tree['nets']['prior']['") : -2]: jnp.zeros(v.shape, v.dtype)
            for k, v in arrays.items()
            if k.startswith("tree['nets']['prior']")
        }
    template = {
        "nets": nn.init_networks(
            jax.random.PRNGKey(0), n_nets, size, tuple(meta["hidden"]), 0.0, prior
        ),
        "stats": nn.init_stats(n_nets, size),
    }
    tree = checkpoint.restore(path, template, arrays)
    tree = jax.tree_util.tree_map(jnp.asarray, tree)
    return *_grown(tree["nets"], tree["stats"], OBS_SIZE - size), meta


EARLIER_LAYOUTS = {37: "liftpath-obs/2"}
"""observation sizes of earlier layouts whose entries are today's first ones: such a policy
loads with zero weights (and zero statistics) from the entries added since, so it acts as it did"""


def _grown(nets: dict, stats: dict, added: int) -> tuple[dict, dict]:
    if added == 0:
        return nets, stats
    pad = ((0, 0), (0, added))

    def first_layer(layers: list) -> list:
        (w, b), *rest = layers
        return [(jnp.pad(w, (*pad, (0, 0))), b), *rest]

    nets = nets | {k: first_layer(nets[k]) for k in ("actor", "critic")}
    stats = stats | {k: jnp.pad(stats[k], pad) for k in ("mean", "var")}
    return nets, stats
