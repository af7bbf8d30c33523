"""Stable-Baselines3 PPO on liftpath's Gymnasium environment: the reference training throughput.

``sb3_ppo_steps_per_second`` trains SB3's PPO (PyTorch, CPU) on ``liftpath/TowerCrane-v0`` stage
C1, ``num_envs`` copies in a ``DummyVecEnv``, with the shape of liftpath's own PPO: separate actor
and critic tanh MLPs, ``num_steps`` steps per environment per rollout, ``epochs`` passes over it in
minibatches of ``minibatch_size``. Only ``model.learn`` is timed: the environments (and their JAX
functions, compiled by one reset and step) and the model are made before the clock starts.
Needs the ``compare`` extra: pip install -c constraints.txt -e '.[compare]'
Run: python benchmarks/sb3_reference.py [--env-steps 4096 --num-envs 8 --num-steps 64]
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from types import ModuleType

ENV_ID = "liftpath/TowerCrane-v0"
STAGE = "c1"
INSTALL = "pip install -c constraints.txt -e '.[compare]'"


def _import_sb3() -> tuple[ModuleType, ModuleType]:
    """``(stable_baselines3, torch)``, or an ImportError that says how to install them."""
    try:
        import stable_baselines3
        import torch
    except ImportError as e:
        raise ImportError(
            f"benchmarks/sb3_reference.py needs stable-baselines3 and torch ({e}); "
            f"install them with: {INSTALL}"
        ) from e
    return stable_baselines3, torch


def make_vec_env(num_envs: int, seed: int = 0):
    """``num_envs`` copies of the stage-C1 environment in a DummyVecEnv, compiled and reset.

    The copies share one task pool: each would otherwise draw the same one (site, stage, 256
    lifts, seed 0) itself, about 9 s apiece. One reset and one step compile each copy's JAX
    functions (a few seconds apiece), so that ``learn`` does not time the compiler.
    """
    import gymnasium
    import numpy as np
    from stable_baselines3.common.vec_env import DummyVecEnv

    from liftpath.env import random_lift_tasks
    from liftpath.site.casestudy import case_study

    site = case_study()
    pool = random_lift_tasks(site, STAGE, 256, 0)

    def one() -> gymnasium.Env:
        return gymnasium.make(ENV_ID, stage=STAGE, site=site, tasks=pool)

    venv = DummyVecEnv([one] * num_envs)
    venv.seed(seed)
    venv.reset()
    venv.step(np.zeros((num_envs, *venv.action_space.shape), np.float32))
    return venv


def sb3_ppo_steps_per_second(
    env_steps: int,
    num_envs: int,
    num_steps: int,
    hidden: tuple[int, ...],
    epochs: int,
    minibatch_size: int,
    seed: int = 0,
    make: Callable[[int], object] | None = None,
) -> dict:
    """Train SB3's PPO on the CPU for ``env_steps`` timesteps and time ``model.learn``.

    The environments and the model are built (and the environments' JAX code compiled) before
    the clock starts, so ``wall_s`` is ``model.learn`` alone: rollouts through the DummyVecEnv
    and the PyTorch updates. SB3 runs whole rollouts, so ``env_steps`` (the timesteps actually
    done) is ``env_steps`` rounded up to a multiple of ``num_envs * num_steps``. PyTorch keeps
    its default thread count (one per core). ``make(num_envs)`` builds the vectorised
    environment, compiled and reset (default: ``make_vec_env``).
    """
    sb3, torch = _import_sb3()
    from stable_baselines3 import PPO

    venv = make(num_envs) if make else make_vec_env(num_envs, seed)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=num_steps,
        n_epochs=epochs,
        batch_size=minibatch_size,
        gamma=0.995,  # liftpath's PPOConfig; SB3's other defaults are liftpath's too
        policy_kwargs={
            "net_arch": {"pi": list(hidden), "vf": list(hidden)},
            "activation_fn": torch.nn.Tanh,
        },
        device="cpu",
        seed=seed,
        verbose=0,
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=env_steps)
    wall = time.perf_counter() - t0
    venv.close()
    return {
        "env_steps": int(model.num_timesteps),
        "wall_s": wall,
        "steps_per_second": model.num_timesteps / wall,
        "sb3_version": sb3.__version__,
        "torch_version": torch.__version__,
        "torch_threads": torch.get_num_threads(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env-steps", type=int, default=4096)
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--num-steps", type=int, default=64)
    parser.add_argument("--hidden", type=int, nargs="+", default=[64, 64])
    parser.add_argument("--epochs", type=int, default=4)
    parser.add_argument(
        "--minibatch-size", type=int, help="default: a quarter of num_envs x num_steps"
    )
    parser.add_argument("--seed", type=int, default=0)
    a = parser.parse_args()
    minibatch = a.minibatch_size or max(2, a.num_envs * a.num_steps // 4)
    result = sb3_ppo_steps_per_second(
        a.env_steps, a.num_envs, a.num_steps, tuple(a.hidden), a.epochs, minibatch, a.seed
    )
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
