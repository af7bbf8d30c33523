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

from liftpath.env.core import DualCraneEnv
from liftpath.env.factory import make
from liftpath.env.observe import OBS_SIZE
from liftpath.env.packed import Packed, jit_packed, state_layout
from liftpath.env.types import EnvParams, EnvState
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
        self._params = Packed.of(self.params)
        self._layout = state_layout(_start_one, self.env, self.params, np.uint32(0))
        self.observation_space = OBSERVATION_SPACE
        self.action_space = ACTION_SPACE
        self._state = None

    @property
    def state(self) -> EnvState:
        """The core's state of the episode (unpacked from the device buffers the steps use)."""
        return self._layout.unpack(self._state)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple:
        super().reset(seed=seed)
        seed = np.uint32(self.np_random.integers(2**31))
        self._state, out = _reset_one(self.env, self._params, self._layout, seed)
        out = np.asarray(out)
        return out[:OBS_SIZE], {"crane": int(out[OBS_SIZE])}

    def step(self, action: np.ndarray) -> tuple:
        if self._state is None:
            raise LiftpathError("call reset() before step()")
        action = np.asarray(action, np.float32)
        self._state, out = _step_one(self.env, self._params, self._layout, self._state, action)
        out = np.asarray(out)
        reward, terminated, truncated, success, collision, clearance, crane = out[OBS_SIZE:]
        info = {"crane": int(crane), "success": bool(success), "collision": bool(collision),
                "external_clearance": float(clearance)}  # fmt: skip
        return out[:OBS_SIZE], float(reward), bool(terminated), bool(truncated), info


# One jitted call per reset or step, taking and giving the parameters and the state packed
# (``liftpath.env.packed``), and one transfer of what the wrappers hand back: each JAX operation
# dispatched from Python, and each array fetched on its own, costs tens of microseconds, as much
# as the step itself.


def _start_one(env: DualCraneEnv, params: EnvParams, seed: jax.Array) -> tuple:
    obs, state = env.reset(jax.random.PRNGKey(seed), params)
    crane = _learner(params, state.task)
    return state, one_array(obs[crane], crane)


_reset_one = jit_packed(takes_state=False)(_start_one)


@jit_packed()
def _step_one(env: DualCraneEnv, params: EnvParams, state: EnvState, action: jax.Array) -> tuple:
    crane = _learner(params, state.task)
    full = jnp.zeros((env.n_cranes, 3), jnp.float32).at[crane].set(action)
    obs, state, reward, terminated, truncated, info = env.step_no_reset(state, full, params)
    figures = (reward[crane], terminated, truncated, info["success"], info["collision"],
               info["external_clearance"][crane], crane)  # fmt: skip
    return state, one_array(obs[crane], *figures)


def one_array(*parts: jax.Array) -> jax.Array:
    """Observations and figures as one float32 vector: fetching each array on its own costs
    about 25 us."""
    return jnp.concatenate([jnp.ravel(x).astype(jnp.float32) for x in parts])


def _learner(params: EnvParams, task: jax.Array) -> jax.Array:
    """The crane that lifts in ``task`` (C1 and C2 have one)."""
    return jnp.argmax(params.tasks.active[task], -1)


class TowerCraneVectorEnv(VectorEnv):
    """``num_envs`` single-crane environments stepped together by one jitted, vmapped call.

    Episodes reset themselves in the step that ends them (``AutoresetMode.SAME_STEP``): the
    observation returned is then the new episode's first, and ``infos["final_obs"]`` holds the
    observation each environment's episode ended on (valid where ``infos["_final_obs"]``).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}  # noqa: RUF012

    def __init__(self, num_envs: int, stage: str = "c1", **kwargs: Any) -> None:
        _single_crane_stage(stage)
        self.env, self.params = make(stage=stage, **kwargs)
        self._params = Packed.of(self.params)
        self._layout = state_layout(
            _start_batch, self.env, self.params, jax.random.PRNGKey(0), num_envs
        )
        self.num_envs = num_envs
        self.single_observation_space = OBSERVATION_SPACE
        self.single_action_space = ACTION_SPACE
        self.observation_space = spaces.Box(-1.0, 1.0, (num_envs, OBS_SIZE), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (num_envs, 3), np.float32)
        self._key = jax.random.PRNGKey(0)
        self._state = None

    @property
    def state(self) -> tuple[jax.Array, EnvState]:
        """The key of the batch's automatic resets and the core's states (unpacked)."""
        return self._layout.unpack(self._state)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple:
        if seed is not None:
            self._key = jax.random.PRNGKey(seed)
        self._key, key = jax.random.split(self._key)
        self._state, obs = _reset_batch(self.env, self._params, self._layout, key, self.num_envs)
        return jax.device_get(obs), {}

    def step(self, actions: np.ndarray) -> tuple:
        if self._state is None:
            raise LiftpathError("call reset() before step()")
        actions = np.asarray(actions, np.float32)
        self._state, out = _step_batch(self.env, self._params, self._layout, self._state, actions)
        obs, reward, terminated, truncated, success, collision, final_obs = jax.device_get(out)
        ended = terminated | truncated
        infos = {"success": success, "collision": collision, "final_obs": final_obs,
                 "_final_obs": ended}  # fmt: skip
        return obs, reward, terminated, truncated, infos


def _start_batch(env: DualCraneEnv, params: EnvParams, key: jax.Array, n: int) -> tuple:
    """The batch's state (the key of its automatic resets, every environment's state) and its
    first observations."""
    key, k = jax.random.split(key)
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k, n), params)
    return (key, state), _rows(obs, _learner(params, state.task))


_reset_batch = jit_packed(takes_state=False, static=(1,))(_start_batch)


@jit_packed()
def _step_batch(env: DualCraneEnv, params: EnvParams, batch: tuple, actions: jax.Array) -> tuple:
    """The whole batch one step, automatic resets included, seen from each crane that lifts."""
    key, state = batch
    key, k = jax.random.split(key)
    crane = _learner(params, state.task)
    mine = jnp.arange(env.n_cranes) == crane[:, None]
    full = jnp.where(mine[..., None], actions[:, None, :], 0.0)
    step = jax.vmap(env.step, in_axes=(0, 0, 0, None))
    obs, state, reward, terminated, truncated, info = step(
        jax.random.split(k, actions.shape[0]), state, full, params
    )
    next_crane = _learner(params, state.task)
    out = (_rows(obs, next_crane), _rows(reward, crane), terminated, truncated, info["success"],
           info["collision"], _rows(info["final_obs"], crane))  # fmt: skip
    return (key, state), out


def _rows(x: jax.Array, crane: jax.Array) -> jax.Array:
    """Each environment's row of crane ``crane[i]`` from (N, n_cranes, ...)."""
    return jnp.take_along_axis(x, crane.reshape(-1, *([1] * (x.ndim - 1))), 1)[:, 0]
