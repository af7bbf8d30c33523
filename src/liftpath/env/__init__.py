"""The dual-crane environment (functional JAX MDP) and its Gymnasium and PettingZoo wrappers."""

from liftpath.env.core import DualCraneEnv, make_env, safe_tasks, slew_reachable
from liftpath.env.factory import make, resolve_site
from liftpath.env.observe import OBS_SIZE
from liftpath.env.reward import TERMS, RewardConfig
from liftpath.env.sites import random_site, random_sites
from liftpath.env.tasks import STAGES, case_study_tasks, concat_pools, random_lift_tasks
from liftpath.env.types import EnvParams, EnvState, TaskPool


def parallel_env(stage: str = "c3", **kwargs: object) -> object:
    """The two-crane PettingZoo ParallelEnv (see ``liftpath.env.pettingzoo``)."""
    from liftpath.env.pettingzoo import parallel_env as make_parallel

    return make_parallel(stage=stage, **kwargs)


__all__ = [
    "OBS_SIZE",
    "STAGES",
    "TERMS",
    "DualCraneEnv",
    "EnvParams",
    "EnvState",
    "RewardConfig",
    "TaskPool",
    "case_study_tasks",
    "concat_pools",
    "make",
    "make_env",
    "parallel_env",
    "random_lift_tasks",
    "random_site",
    "random_sites",
    "resolve_site",
    "safe_tasks",
    "slew_reachable",
]
