import atexit
import os
import shutil
import tempfile

# two CPU devices, as `liftpath train` makes of a 2-core machine: PPO's data-parallel path runs
os.environ.setdefault("JAX_NUM_CPU_DEVICES", "2")

# One compilation cache for the whole run, its workers included (they inherit the variable),
# and not the user's: many tests compile the same programs (the same shapes, the site as an
# argument), and each after the first loads it instead of compiling it again.
if "LIFTPATH_COMPILATION_CACHE" not in os.environ:
    os.environ["LIFTPATH_COMPILATION_CACHE"] = tempfile.mkdtemp(prefix="liftpath-tests-jax-")
    atexit.register(shutil.rmtree, os.environ["LIFTPATH_COMPILATION_CACHE"], True)

import contextlib
import dataclasses
import io
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from liftpath.cli import use_compilation_cache
from liftpath.site.casestudy import case_study

use_compilation_cache()

settings.register_profile(
    "liftpath", deadline=None, max_examples=200, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("liftpath")


@pytest.fixture(scope="session")
def site():
    return case_study()


@pytest.fixture(scope="session")
def scene(site):
    from liftpath.scene import Scene

    return Scene.from_site(site)


def random_boxes(rng: np.random.Generator, n: int, spread: float = 8.0) -> np.ndarray:
    """n random VA-OBBs (n, 7), about a third of pairs overlapping at spread 8 m."""
    centre = rng.uniform(-spread, spread, (n, 3))
    half = rng.uniform(0.05, 5.0, (n, 3))
    yaw = rng.uniform(-np.pi, np.pi, (n, 1))
    return np.concatenate([centre, half, yaw], 1)


def run_cli(monkeypatch, capsys, *args):
    """Run ``liftpath ARGS`` in-process: (exit status, stdout, stderr)."""
    from liftpath.cli import main

    monkeypatch.setattr(sys, "argv", ["liftpath", *args])
    try:
        main()
        code = 0
    except SystemExit as e:
        code = e.code or 0
    out, err = capsys.readouterr()
    return code, out, err


def with_shield_flags(plan, flags: np.ndarray):
    """``plan`` as if made with the shield: its first crane flagged at ``flags`` (a boolean per
    time stamp), the second never, and the plan's count of changed steps to match."""
    import dataclasses

    first, second = plan.cranes
    return dataclasses.replace(
        plan,
        cranes=(
            dataclasses.replace(first, shielded=flags),
            dataclasses.replace(second, shielded=np.zeros(len(second.t), bool)),
        ),
        metrics={**plan.metrics, "shield_interventions": int(flags.sum())},
    )


SMALL_STOREY = ("M07-N00", "M07-N01", "M07-S18", "M07-N18")
"""two modules a crane, each crane's second beside or across from its first"""


def storey_of(site, keep):
    modules = tuple(m for m in site.modules if m.storey != 7 or m.id in keep)
    return dataclasses.replace(site, modules=modules, current_lifts=())


@pytest.fixture(scope="session")
def storey(tmp_path_factory):
    """``liftpath plan-storey`` on the case study's storey 7 cut to four modules: the site, the
    plan file and what the command printed."""
    from liftpath.cli import main
    from liftpath.liftplan import load_plan
    from liftpath.site.io import save_site

    folder = tmp_path_factory.mktemp("storey")
    small_site = storey_of(case_study(), SMALL_STOREY)
    site_file = save_site(small_site, folder / "site.json")
    plan_file = folder / "storey.plan.json"
    out = io.StringIO()
    args = [str(site_file), "--storey", "7", "--budget", "30", "-o", str(plan_file)]
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(out):
        mp.setattr(sys, "argv", ["liftpath", "plan-storey", *args])
        try:
            main()
            code = 0
        except SystemExit as e:
            code = e.code or 0
    assert code == 0, out.getvalue()
    return small_site, load_plan(plan_file), out.getvalue()
