"""The dual-crane environment (functional JAX MDP) and its Gymnasium and PettingZoo wrappers."""

from liftpath.env.core import DualCraneEnv, make, make_params, safe_tasks
from liftpath.env.observe import OBS_SIZE
from liftpath.env.reward import TERMS, RewardConfig
from liftpath.env.tasks import STAGES, case_study_tasks, concat_pools, random_lift_tasks
from liftpath.env.types import EnvParams, EnvState, TaskPool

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
    "make_params",
    "random_lift_tasks",
    "safe_tasks",
]
