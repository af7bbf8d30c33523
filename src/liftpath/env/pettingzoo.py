"""A PettingZoo ``ParallelEnv`` for the two cranes: ``liftpath.env.parallel_env(stage="c3")``.

Agents are the crane ids (TC1, TC2 in the case study). Each agent's observation, action and reward
are its crane's row of the functional environment (layout in ``liftpath.env.observe``). Stage C3
(the default) moves both cranes; stage C2 makes only the crane with the lift an agent while the
other stands parked.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from pettingzoo import ParallelEnv

from liftpath.env.core import _resolve_site, make
from liftpath.env.gym import ACTION_SPACE, OBSERVATION_SPACE
from liftpath.errors import LiftpathError


class DualCraneParallelEnv(ParallelEnv):
    """Two tower cranes, each an agent, acting at the same time (0.5 s control steps)."""

    metadata = {"name": "liftpath_dual_crane_v0", "render_modes": []}  # noqa: RUF012

    def __init__(self, stage: str = "c3", site: Any = None, **kwargs: Any) -> None:
        if stage not in ("c2", "c3"):
            raise LiftpathError(f"parallel_env: stage must be c2 or c3, got {stage!r}")
        site = _resolve_site(site)
        self.env, self.params = make(stage=stage, site=site, **kwargs)
        self.possible_agents = [c.id for c in site.cranes]
        self.agents: list[str] = []
        self._reset = jax.jit(self.env.reset)
        self._step = jax.jit(self.env.step_no_reset)
        self._key = jax.random.PRNGKey(0)
        self._state = None

    def observation_space(self, agent: str) -> Any:
        return OBSERVATION_SPACE

    def action_space(self, agent: str) -> Any:
        return ACTION_SPACE

    def _obs(self, obs: jax.Array) -> dict[str, np.ndarray]:
        return {a: np.asarray(obs[self.possible_agents.index(a)], np.float32) for a in self.agents}

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        if seed is not None:
            self._key = jax.random.PRNGKey(seed)
        self._key, key = jax.random.split(self._key)
        obs, self._state = self._reset(key, self.params)
        active = np.asarray(self.params.tasks.active[int(self._state.task)])
        self.agents = [a for a, on in zip(self.possible_agents, active, strict=True) if on]
        return self._obs(obs), {a: {} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        if self._state is None:
            raise LiftpathError("call reset() before step()")
        full = np.zeros((len(self.possible_agents), 3), np.float32)
        for agent, action in actions.items():
            full[self.possible_agents.index(agent)] = action
        obs, self._state, reward, terminated, truncated, info = self._step(
            self._state, jnp.asarray(full), self.params
        )
        done_t, done_r = bool(terminated), bool(truncated)
        out = (
            self._obs(obs),
            {a: float(reward[self.possible_agents.index(a)]) for a in self.agents},
            {a: done_t for a in self.agents},
            {a: done_r for a in self.agents},
            {a: {"success": bool(info["success"]), "collision": bool(info["collision"])}
             for a in self.agents},
        )  # fmt: skip
        if done_t or done_r:
            self.agents = []
        return out


def parallel_env(stage: str = "c3", **kwargs: Any) -> DualCraneParallelEnv:
    """The two-crane PettingZoo environment (case-study site by default)."""
    return DualCraneParallelEnv(stage=stage, **kwargs)
