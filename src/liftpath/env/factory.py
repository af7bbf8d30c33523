"""``make``: an environment for a site, a stage and its lifts (``make_env`` compiles it), and
``resolve_site``, the site every entry point accepts."""

from __future__ import annotations

from liftpath.env.core import DualCraneEnv, make_env
from liftpath.env.tasks import case_study_tasks, random_lift_tasks
from liftpath.env.types import EnvParams, TaskPool
from liftpath.errors import LiftpathError
from liftpath.site.model import Site


def make(
    env_id: str = "DualCrane-v0",
    site: Site | str | None = None,
    stage: str = "c3",
    tasks: str | TaskPool = "random",
    n_tasks: int = 256,
    seed: int = 0,
    neighbours: float = 0.0,
    **kwargs: object,
) -> tuple[DualCraneEnv, EnvParams]:
    """``env, params = make("DualCrane-v0", site=SITE, stage="c1" | "c2" | "c3")``.

    ``site``: a Site, a site file, or None for the case study. ``tasks``: "random" (random lifts
    of the site's modules, the default; ``neighbours`` of them with modules already set beside
    their places), "casestudy" (its current lifts), or a TaskPool.
    Other keywords (``reward``, ``dt``, ``max_steps``, ``clearance_cap``) go to make_env.
    """
    if env_id != "DualCrane-v0":
        raise LiftpathError(f"unknown environment {env_id!r} (liftpath has 'DualCrane-v0')")
    site = resolve_site(site)
    if isinstance(tasks, str):
        if tasks == "random":
            tasks = random_lift_tasks(site, stage, n_tasks, seed, neighbours=neighbours)
        elif tasks == "casestudy":
            tasks = case_study_tasks(site, stage)
        else:
            raise LiftpathError(f"tasks: unknown generator {tasks!r} (random or casestudy)")
    return make_env(site, tasks, **kwargs)


def resolve_site(site: Site | str | None) -> Site:
    """A Site as it is, a site file loaded, or the case study for None."""
    from liftpath.site.casestudy import case_study
    from liftpath.site.io import load_site

    if site is None:
        return case_study()
    if isinstance(site, Site):
        return site
    return load_site(site)
