"""Gymnasium environments: one crane (``liftpath/TowerCrane-v0``) and a vector version.

``gymnasium.make("liftpath/TowerCrane-v0", stage="c1")`` works after ``import liftpath``. The agent
drives the crane that has the lift (stage C1: the only crane on site; C2: the one beside the
parked crane). Stage C3 moves both cranes at once: use ``liftpath.env.parallel_env`` for it.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from liftpath.env.core import make
from liftpath.env.observe import OBS_SIZE
from liftpath.errors import LiftpathError

OBSERVATION_SPACE = spaces.Box(-1.0, 1.0, (OBS_SIZE,), np.float32)
ACTION_SPACE = spaces.Box(-1.0, 1.0, (3,), np.float32)


def _single_crane_stage(stage: str) -> None:
    if stage == "c3":
        raise LiftpathError(
            "stage c3 moves both cranes: use liftpath.env.parallel_env(stage='c3') instead"
        )


class TowerCraneEnv(gymnasium.Env):
    """One tower crane lifting a module (see ``liftpath.env.core`` and ``observe`` for the MDP).

    ## Description
    The crane moves its hook to the pick-up point, attaches the module within d_on, carries it to
    its set-down point and releases it within d_off, keeping 0.6 m from buildings and 2 m from
    the other crane (stage C2) the whole way.
    ## Action Space
    ``Box(-1, 1, (3,))``: slew, trolley and hoist commands as fractions of each top speed
    (0.8 rpm, 60 m/min, 60 m/min in the case study), rate-limited by the drives' accelerations.
    ## Observation Space
    ``Box(-1, 1, (37,))``: the layout table of ``liftpath.env.observe`` (units in every row).
    ## Rewards
    The paper's Table 1 (and Table 2 in C2); see ``liftpath.env.reward``.
    ## Starting State
    A task drawn from the pool: random modules of the site, random rule-abiding starts.
    ## Episode End
    Terminated when the module is set down or a clearance rule is breached; truncated at
    ``max_steps`` control steps (default 500, 250 s of crane time).
    ## Arguments
    ``stage`` ("c1" or "c2"), ``site`` (Site, file or None for the case study), ``tasks``
    ("random" or "casestudy"), ``n_tasks``, ``seed``, and ``make_env`` keywords.
    ## Version History
    v0: first release.
    """

    metadata = {"render_modes": []}  # noqa: RUF012 (Gymnasium's class attribute)

    def __init__(self, stage: str = "c1", **kwargs: Any) -> None:
        _single_crane_stage(stage)
        self.env, self.params = make(stage=stage, **kwargs)
        self.observation_space = OBSERVATION_SPACE
        self.action_space = ACTION_SPACE
        self._reset = jax.jit(self.env.reset)
        self._step = jax.jit(self.env.step_no_reset)
        self._state = None
        self._crane = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple:
        super().reset(seed=seed)
        key = jax.random.PRNGKey(int(self.np_random.integers(2**31)))
        obs, self._state = self._reset(key, self.params)
        active = np.asarray(self.params.tasks.active[int(self._state.task)])
        self._crane = int(np.argmax(active))
        return np.asarray(obs[self._crane], np.float32), {"crane": self._crane}

    def step(self, action: np.ndarray) -> tuple:
        if self._state is None:
            raise LiftpathError("call reset() before step()")
        full = jnp.zeros((self.env.n_cranes, 3)).at[self._crane].set(jnp.asarray(action))
        obs, self._state, reward, terminated, truncated, info = self._step(
            self._state, full, self.params
        )
        info = {"crane": self._crane, "success": bool(info["success"]),
                "collision": bool(info["collision"]),
                "external_clearance": float(info["external_clearance"][self._crane])}  # fmt: skip
        return (
            np.asarray(obs[self._crane], np.float32),
            float(reward[self._crane]),
            bool(terminated),
            bool(truncated),
            info,
        )


class TowerCraneVectorEnv(VectorEnv):
    """``num_envs`` single-crane environments stepped together by one jitted, vmapped call.

    Episodes reset themselves in the step that ends them (``AutoresetMode.SAME_STEP``): the
    observation returned is then the new episode's first.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}  # noqa: RUF012

    def __init__(self, num_envs: int, stage: str = "c1", **kwargs: Any) -> None:
        _single_crane_stage(stage)
        self.env, self.params = make(stage=stage, **kwargs)
        self.num_envs = num_envs
        self.single_observation_space = OBSERVATION_SPACE
        self.single_action_space = ACTION_SPACE
        self.observation_space = spaces.Box(-1.0, 1.0, (num_envs, OBS_SIZE), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (num_envs, 3), np.float32)
        self._reset = jax.jit(jax.vmap(self.env.reset, in_axes=(0, None)))
        self._step = jax.jit(jax.vmap(self.env.step, in_axes=(0, 0, 0, None)))
        self._key = jax.random.PRNGKey(0)
        self._state = None

    def _learners(self) -> jax.Array:
        return jnp.argmax(self.params.tasks.active[self._state.task], -1)

    def _pick(self, x: jax.Array, crane: jax.Array) -> np.ndarray:
        return np.asarray(jnp.take_along_axis(x, crane[:, None], 1)[:, 0])

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple:
        if seed is not None:
            self._key = jax.random.PRNGKey(seed)
        self._key, key = jax.random.split(self._key)
        obs, self._state = self._reset(jax.random.split(key, self.num_envs), self.params)
        learner = self._learners()
        obs = jnp.take_along_axis(obs, learner[:, None, None], 1)[:, 0]
        return np.asarray(obs, np.float32), {}

    def step(self, actions: np.ndarray) -> tuple:
        if self._state is None:
            raise LiftpathError("call reset() before step()")
        learner = self._learners()
        full = jnp.zeros((self.num_envs, self.env.n_cranes, 3))
        full = jnp.where(
            (jnp.arange(self.env.n_cranes)[None, :] == learner[:, None])[..., None],
            jnp.asarray(actions, jnp.float32)[:, None, :],
            full,
        )
        self._key, key = jax.random.split(self._key)
        obs, self._state, reward, terminated, truncated, info = self._step(
            jax.random.split(key, self.num_envs), self._state, full, self.params
        )
        next_learner = self._learners()
        obs = jnp.take_along_axis(obs, next_learner[:, None, None], 1)[:, 0]
        infos = {"success": np.asarray(info["success"]), "collision": np.asarray(info["collision"])}
        return (
            np.asarray(obs, np.float32),
            self._pick(reward, learner),
            np.asarray(terminated),
            np.asarray(truncated),
            infos,
        )
