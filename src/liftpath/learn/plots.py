"""Learning curves: cumulative reward per episode against environment steps (as the paper's
Figures 6, 8 and 10), with the success and collision rates of training and held-out episodes."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from liftpath.files import atomic_write


def learning_curve(path: str | Path, stage: str, history: dict, evals: dict) -> Path:
    """Write a two-panel PNG; ``history`` and ``evals`` are dicts of equal-length arrays."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.asarray(history.get("env_steps", []))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, constrained_layout=True)
    has = steps.size and np.asarray(history["episodes"]).sum() > 0
    if has:
        seen = np.asarray(history["episodes"]) > 0
        top.plot(steps[seen], np.asarray(history["return"])[seen], lw=1, label="mean per update")
    top.set_ylabel("cumulative reward per episode")
    top.set_title(f"Curriculum {stage.upper()}: learning curve")
    top.grid(alpha=0.3)
    if has:
        bottom.plot(
            steps[seen], np.asarray(history["success"])[seen], lw=1, label="success (train)"
        )
        bottom.plot(
            steps[seen], np.asarray(history["collision"])[seen], lw=1, label="collision (train)"
        )
    if len(evals.get("env_steps", [])):
        bottom.plot(evals["env_steps"], evals["success"], "o-", ms=3, label="success (held out)")
        bottom.plot(
            evals["env_steps"], evals["collision"], "s-", ms=3, label="collision (held out)"
        )
        for key in sorted(k for k in evals if k.endswith("_success") and k != "success"):
            earlier = key.removesuffix("_success").upper()  # a rehearsed stage's held-out lifts
            bottom.plot(evals["env_steps"], evals[key], "o--", ms=3, label=f"success on {earlier}")
    bottom.set_ylim(-0.02, 1.02)
    bottom.set_xlabel("environment steps")
    bottom.set_ylabel("rate")
    bottom.grid(alpha=0.3)
    bottom.legend(loc="center right", fontsize=8)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    return atomic_write(path, buffer.getvalue())
