"""The curriculum's configuration: typed, every field documented, read from YAML or JSON files.

A file has the top-level fields of ``CurriculumConfig``; ``ppo`` holds ``PPOConfig`` fields and
``stages`` maps ``c1``/``c2``/``c3`` to ``StageConfig`` fields (each stage's ``ppo`` overrides the
common one, except the network's shape, which the stages share so that weights carry over).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from liftpath.errors import LiftpathError
from liftpath.learn.ppo import PPOConfig

STAGE_ORDER = ("c1", "c2", "c3")
SHAPE_FIELDS = ("hidden", "share_params", "residual")
"""PPO fields every stage must share (the network carried from stage to stage)"""


@dataclass(frozen=True)
class StageConfig:
    """When one stage of the curriculum ends."""

    success: float = 0.99
    """held-out success rate that ends the stage (every lift done, no clearance breached)"""
    max_collision: float = 0.0
    """held-out collision rate the stage may end with"""
    min_env_steps: int = 0
    """environment steps to train before the success criterion may end the stage"""
    max_env_steps: int = 20_000_000
    """environment steps after which the stage ends even if the criterion is not met"""
    ppo: dict = field(default_factory=dict)
    """PPOConfig fields overridden in this stage (e.g. ``lr``, ``ent_coef``, ``bc_updates``)"""


DEFAULT_STAGES = {
    "c1": StageConfig(
        success=0.99, max_collision=0.0, min_env_steps=300_000, max_env_steps=2_000_000
    ),
    "c2": StageConfig(
        success=0.98,
        max_collision=0.02,
        min_env_steps=1_000_000,
        max_env_steps=4_000_000,
        ppo={"lr": 5e-5},
    ),
    "c3": StageConfig(
        success=0.95,
        max_collision=0.05,
        min_env_steps=500_000,
        max_env_steps=3_000_000,
        ppo={"lr": 5e-5},
    ),
}
"""the issue's targets: C1 99 % without collisions, C2 98 %, C3 95 %"""


@dataclass(frozen=True)
class CurriculumConfig:
    """A whole curriculum run: C1 -> C2 -> C3, each stage starting from the previous weights."""

    seed: int = 0
    """seed of the networks, the exploration and the environments' resets"""
    site: str | None = None
    """site file to train on; None for the embedded case study"""
    n_tasks: int = 256
    """random training lifts per stage"""
    task_seed: int = 0
    """seed of the training lifts"""
    eval_episodes: int = 256
    """held-out episodes of each success check"""
    eval_seed: int = 1_000_003
    """seed of the held-out lifts (different from task_seed: lifts never trained on)"""
    max_steps: int = 500
    """environment time limit [control steps of 0.5 s]"""
    updates_per_chunk: int = 10
    """PPO updates per jitted call; checks, logs and checkpoints happen between calls"""
    eval_every: int = 1
    """chunks between success checks on the held-out lifts"""
    checkpoint_every: int = 4
    """chunks between checkpoints (one is also written at the end of every stage)"""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """the PPO settings common to every stage"""
    stages: dict = field(default_factory=lambda: dict(DEFAULT_STAGES))
    """stage name -> StageConfig"""

    def stage_ppo(self, stage: str) -> PPOConfig:
        """The PPO config of one stage (common settings with the stage's overrides)."""
        return dataclasses.replace(self.ppo, **self.stages[stage].ppo)

    def to_dict(self) -> dict:
        out = dataclasses.asdict(self)
        out["ppo"]["hidden"] = list(self.ppo.hidden)
        return out

    def fingerprint(self) -> str:
        """A short hash of everything that shapes the run (a resumed run must match it)."""
        import hashlib

        text = json.dumps(self.to_dict(), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _check_fields(cls: type, data: dict, where: str) -> None:
    names = {f.name for f in dataclasses.fields(cls)}
    for key in data:
        if key not in names:
            raise LiftpathError(f"{where}: unknown field {key!r} (expected one of {sorted(names)})")


def _ppo(data: dict, where: str) -> dict:
    _check_fields(PPOConfig, data, where)
    data = dict(data)
    if "hidden" in data:
        data["hidden"] = tuple(int(x) for x in data["hidden"])
    return data


def config_from_dict(data: dict, where: str = "config") -> CurriculumConfig:
    """A CurriculumConfig from plain data; LiftpathError naming the field on bad input."""
    if not isinstance(data, dict):
        raise LiftpathError(f"{where}: expected a mapping of curriculum fields")
    _check_fields(CurriculumConfig, data, where)
    data = dict(data)
    try:
        ppo = PPOConfig(**_ppo(data.pop("ppo", {}) or {}, f"{where}: ppo"))
        stages = dict(DEFAULT_STAGES)
        for name, stage in (data.pop("stages", None) or {}).items():
            if name not in STAGE_ORDER:
                raise LiftpathError(f"{where}: stages: unknown stage {name!r} (c1, c2 or c3)")
            stage = dict(stage or {})
            _check_fields(StageConfig, stage, f"{where}: stages.{name}")
            overrides = _ppo(stage.pop("ppo", {}) or {}, f"{where}: stages.{name}.ppo")
            for key in SHAPE_FIELDS:
                if key in overrides:
                    raise LiftpathError(
                        f"{where}: stages.{name}.ppo.{key}: the network is shared by every "
                        "stage; set it under ppo"
                    )
            stages[name] = StageConfig(**stage, ppo=overrides)
        config = CurriculumConfig(**data, ppo=ppo, stages=stages)
    except TypeError as e:
        raise LiftpathError(f"{where}: {e}") from e
    _validate(config, where)
    return config


def _validate(c: CurriculumConfig, where: str) -> None:
    p = c.ppo
    if p.batch_size % p.num_minibatches:
        raise LiftpathError(f"{where}: ppo: num_envs x num_steps must divide into num_minibatches")
    for name, value in (
        ("n_tasks", c.n_tasks),
        ("eval_episodes", c.eval_episodes),
        ("updates_per_chunk", c.updates_per_chunk),
        ("eval_every", c.eval_every),
        ("checkpoint_every", c.checkpoint_every),
        ("ppo.num_envs", p.num_envs),
        ("ppo.num_steps", p.num_steps),
    ):
        if not isinstance(value, int) or value < 1:
            raise LiftpathError(f"{where}: {name} must be a positive whole number, not {value!r}")


def load_config(path: str | Path | None) -> CurriculumConfig:
    """Read a config file (YAML or JSON); the defaults if ``path`` is None."""
    if path is None:
        return CurriculumConfig()
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as e:
        raise LiftpathError(f"{path}: cannot read the config ({e.strerror})") from e
    except yaml.YAMLError as e:
        raise LiftpathError(f"{path}: not valid YAML or JSON ({str(e).splitlines()[0]})") from e
    return config_from_dict(data or {}, str(path))
