"""A Stable-Baselines3 ``VecEnv`` backed by the batched core: ``LiftpathVecEnv(num_envs)``.

Stable-Baselines3's algorithms step a ``VecEnv``; wrapping ``liftpath/TowerCrane-v0`` copies in its
``DummyVecEnv`` steps them one by one in Python. This adapter steps the whole batch in one jitted
call (``liftpath.env.gym.TowerCraneVectorEnv``) and follows Stable-Baselines3's conventions: an
episode that ends resets at once, ``dones`` is terminated or truncated, and the ending
environment's ``infos[i]`` holds ``terminal_observation`` and ``TimeLimit.truncated``. Wrap it in
``VecMonitor`` for episode returns in the logs.

Needs the ``compare`` extra (``pip install -c constraints.txt -e '.[compare]'``); importing
``liftpath`` alone never imports Stable-Baselines3 or torch::

    from stable_baselines3 import PPO
    from liftpath.env.sb3 import LiftpathVecEnv

    PPO("MlpPolicy", LiftpathVecEnv(256, stage="c1")).learn(100_000)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from liftpath.env.gym import TowerCraneVectorEnv
from liftpath.errors import LiftpathError

try:
    from stable_baselines3.common.vec_env import VecEnv
except ImportError as e:  # pragma: no cover - depends on the installed extras
    raise LiftpathError(
        "liftpath.env.sb3 needs stable-baselines3: pip install -c constraints.txt -e '.[compare]'"
    ) from e


class LiftpathVecEnv(VecEnv):
    """``num_envs`` single-crane environments of ``stage`` (C1 or C2) for Stable-Baselines3;
    the other keywords are ``liftpath.env.make``'s (``site``, ``tasks``, ``n_tasks``, ...)."""

    render_mode = None

    def __init__(self, num_envs: int, stage: str = "c1", **kwargs: Any) -> None:
        self.batch = TowerCraneVectorEnv(num_envs, stage=stage, **kwargs)
        super().__init__(
            num_envs, self.batch.single_observation_space, self.batch.single_action_space
        )
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seed = self._seeds[0]  # the batch draws every environment's episode from one seed
        obs, _ = self.batch.reset(seed=seed)
        self._reset_seeds()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        if self._actions is None:
            raise LiftpathError("step_async() must come before step_wait()")
        obs, reward, terminated, truncated, info = self.batch.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i] = {
                "terminal_observation": info["final_obs"][i],
                "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                "success": bool(info["success"][i]),
                "collision": bool(info["collision"][i]),
            }
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.batch.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise LiftpathError(
            f"LiftpathVecEnv: the environments are one batch; cannot set {attr_name!r}"
        )

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list:
        method = getattr(self.batch, method_name)
        return [method(*args, **kwargs)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)
