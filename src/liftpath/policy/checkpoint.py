"""Checkpoints: one ``.npz`` file with every array of a run and a JSON header, written atomically.

The header (``__meta__``, UTF-8 JSON) names the container format (``container``), the config's
fingerprint, where the run stands (stage, chunk) and every array's name, shape and dtype. Arrays
are stored bit for bit, so a loaded state equals the saved one exactly. Loading checks the file
against the state the run expects; a corrupt file, another format or a different config is a
``LiftpathError``.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import jax
import numpy as np

from liftpath.errors import LiftpathError
from liftpath.files import atomic_write

FORMAT = "liftpath-checkpoint/1"
META = "__meta__"


def _named_leaves(tree: object) -> list[tuple[str, np.ndarray]]:
    leaves = jax.tree_util.tree_flatten_with_path(tree)[0]
    return [(jax.tree_util.keystr(path), np.asarray(leaf)) for path, leaf in leaves]


def save(
    path: str | Path, tree: object, meta: dict, extra: dict[str, np.ndarray] | None = None
) -> Path:
    """Write ``tree`` (a pytree of arrays), ``meta`` and named ``extra`` arrays to ``path``."""
    arrays = {f"tree{name}": value for name, value in _named_leaves(tree)}
    arrays |= {f"extra/{k}": np.asarray(v) for k, v in (extra or {}).items()}
    header = meta | {
        "container": FORMAT,
        "leaves": [[k, list(v.shape), str(v.dtype)] for k, v in arrays.items()],
    }
    arrays[META] = np.frombuffer(json.dumps(header).encode(), np.uint8)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return atomic_write(path, buffer.getvalue())


def read(path: str | Path) -> tuple[dict, dict[str, np.ndarray]]:
    """The header and every array of a checkpoint file; LiftpathError if it is not one."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        meta = json.loads(bytes(arrays.pop(META)).decode())
    except FileNotFoundError as e:
        raise LiftpathError(f"{path}: no checkpoint there") from e
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as e:
        raise LiftpathError(f"{path}: not a readable liftpath checkpoint ({e})") from e
    if not isinstance(meta, dict) or meta.get("container") != FORMAT:
        raise LiftpathError(f"{path}: not a {FORMAT} file")
    return meta, arrays


def restore(path: str | Path, template: object, arrays: dict[str, np.ndarray]) -> object:
    """``template``'s pytree with every leaf read from ``arrays``; LiftpathError on a mismatch."""
    leaves, _ = jax.tree_util.tree_flatten_with_path(template)
    out = []
    for key_path, leaf in leaves:
        name = "tree" + jax.tree_util.keystr(key_path)
        want = np.asarray(leaf)
        if name not in arrays:
            raise LiftpathError(f"{path}: checkpoint does not match this run: {name} is missing")
        got = arrays[name]
        if got.shape != want.shape or got.dtype != want.dtype:
            raise LiftpathError(
                f"{path}: checkpoint does not match this run: {name} is "
                f"{got.dtype}{list(got.shape)}, this run needs {want.dtype}{list(want.shape)}"
            )
        out.append(got)
    expected = {"tree" + jax.tree_util.keystr(p) for p, _ in leaves}
    unknown = sorted(k for k in arrays if k.startswith("tree") and k not in expected)
    if unknown:
        raise LiftpathError(f"{path}: checkpoint does not match this run: unexpected {unknown[0]}")
    return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(template), out)


def extras(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The named extra arrays of a checkpoint."""
    return {k[len("extra/") :]: v for k, v in arrays.items() if k.startswith("extra/")}
