"""A PettingZoo ``ParallelEnv`` for the two cranes: ``liftpath.env.parallel_env(stage="c3")``.

Agents are the crane ids (TC1, TC2 in the case study). Each agent's observation, action and reward
are its crane's row of the functional environment (layout in ``liftpath.env.observe``). Stage C3
(the default) moves both cranes; stage C2 makes only the crane with the lift an agent while the
other stands parked.
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np
from pettingzoo import ParallelEnv

from liftpath.env.core import DualCraneEnv
from liftpath.env.factory import make, resolve_site
from liftpath.env.gym import ACTION_SPACE, OBSERVATION_SPACE, one_array
from liftpath.env.observe import OBS_SIZE
from liftpath.env.packed import Packed, jit_packed, state_layout
from liftpath.env.types import EnvParams, EnvState
from liftpath.errors import LiftpathError


class DualCraneParallelEnv(ParallelEnv):
    """Two tower cranes, each an agent, acting at the same time (0.5 s control steps)."""

    metadata = {"name": "liftpath_dual_crane_v0", "render_modes": []}  # noqa: RUF012

    def __init__(self, stage: str = "c3", site: Any = None, **kwargs: Any) -> None:
        if stage not in ("c2", "c3"):
            raise LiftpathError(f"parallel_env: stage must be c2 or c3, got {stage!r}")
        site = resolve_site(site)
        self.env, self.params = make(stage=stage, site=site, **kwargs)
        self.possible_agents = [c.id for c in site.cranes]
        self.agents: list[str] = []
        self._params = Packed.of(self.params)
        self._layout = state_layout(_start, self.env, self.params, jax.random.PRNGKey(0))
        self._key = jax.random.PRNGKey(0)
        self._state = None

    @property
    def state(self) -> EnvState:
        """The core's state of the episode (unpacked from the device buffers the steps use)."""
        return self._layout.unpack(self._state)

    def observation_space(self, agent: str) -> Any:
        return OBSERVATION_SPACE

    def action_space(self, agent: str) -> Any:
        return ACTION_SPACE

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        if seed is not None:
            self._key = jax.random.PRNGKey(seed)
        self._key, key = jax.random.split(self._key)
        self._state, out = _reset(self.env, self._params, self._layout, key)
        obs, active = jax.device_get(out)
        self.agents = [a for a, on in zip(self.possible_agents, active, strict=True) if on]
        return self._per_agent(obs), {a: {} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        if self._state is None:
            raise LiftpathError("call reset() before step()")
        full = np.zeros((len(self.possible_agents), 3), np.float32)
        for agent, action in actions.items():
            full[self.possible_agents.index(agent)] = action
        self._state, out = _step(self.env, self._params, self._layout, self._state, full)
        n = len(self.possible_agents)
        out = np.asarray(out)
        obs, reward = out[: n * OBS_SIZE].reshape(n, OBS_SIZE), out[n * OBS_SIZE : n * OBS_SIZE + n]
        terminated, truncated, success, collision = out[n * OBS_SIZE + n :]
        done_t, done_r = bool(terminated), bool(truncated)
        info = {"success": bool(success), "collision": bool(collision)}
        result = (
            self._per_agent(obs),
            self._per_agent(reward.astype(float)),
            {a: done_t for a in self.agents},
            {a: done_r for a in self.agents},
            {a: dict(info) for a in self.agents},
        )
        if done_t or done_r:
            self.agents = []
        return result

    def _per_agent(self, rows: np.ndarray) -> dict:
        index = self.possible_agents.index
        return {a: rows[index(a)] for a in self.agents}


# One jitted call per reset or step and one transfer back (see ``liftpath.env.gym``).


def _start(env: DualCraneEnv, params: EnvParams, key: jax.Array) -> tuple:
    obs, state = env.reset(key, params)
    return state, (obs, params.tasks.active[state.task])


_reset = jit_packed(takes_state=False)(_start)


@jit_packed()
def _step(env: DualCraneEnv, params: EnvParams, state: EnvState, actions: jax.Array) -> tuple:
    obs, state, reward, terminated, truncated, info = env.step_no_reset(state, actions, params)
    figures = (terminated, truncated, info["success"], info["collision"])
    return state, one_array(obs, reward, *figures)


def parallel_env(stage: str = "c3", **kwargs: Any) -> DualCraneParallelEnv:
    """The two-crane PettingZoo environment (case-study site by default)."""
    return DualCraneParallelEnv(stage=stage, **kwargs)
