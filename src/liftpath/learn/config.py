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

from liftpath.env.reward import PRESETS, RewardConfig
from liftpath.errors import LiftpathError
from liftpath.learn.bc import LOSSES, BCConfig
from liftpath.learn.evaluate import BASELINES
from liftpath.learn.gail import GAILConfig
from liftpath.learn.ppo import PPOConfig

STAGE_ORDER = ("c1", "c2", "c3")
SHAPE_FIELDS = ("hidden", "share_params", "residual")
"""PPO fields every stage must share (the network carried from stage to stage)"""
NESTED = {"bc": BCConfig, "gail": GAILConfig}
"""PPO fields that are configs of their own (a stage overrides some of their fields)"""
DEMO_SOURCES = BASELINES
"""demonstration sources the runner records itself, besides earlier stages and files"""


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
    """PPOConfig fields overridden in this stage (e.g. ``lr``, ``ent_coef``, ``bc: {strength}``)"""
    demos: tuple = ()
    """demonstrations of each crane for BC and GAIL, one entry per crane (TowerCrane1 first): an
    earlier stage of the run (its trained policy's episodes, recorded at its end), ``scripted``
    (the scripted operator in this stage), ``operator`` (the scripted operator with its rules for
    the other crane, ``liftpath.operator.rules``), a liftpath-demos/1 file, or null (none for
    that crane); empty: no imitation in this stage"""
    corridor_radius_from_m: float | None = None
    """this stage's own ``corridor_radius_from_m`` (None: the common one)"""
    release_distance_from_m: float | None = None
    """this stage's own ``release_distance_from_m`` (None: the common one)"""
    rehearse: float = 0.0
    """fraction of this stage's training lifts that are the earlier stages' (in equal shares), so
    that the network keeps them (``liftpath.learn.lanes``); held-out lifts are the stage's own"""


DEFAULT_STAGES = {
    "c1": StageConfig(
        success=0.99, max_collision=0.0, min_env_steps=300_000, max_env_steps=30_000_000
    ),
    # C2 and C3 start from a network that already sets down within the site's tolerances, and
    # charge action means beyond the drives' range, so that PPO can learn the way round the
    # parked crane (docs/training.md)
    "c2": StageConfig(
        success=0.98,
        max_collision=0.02,
        min_env_steps=300_000,
        max_env_steps=30_000_000,
        ppo={"bound_coef": 0.05},
        corridor_radius_from_m=0.0,
        release_distance_from_m=0.0,
    ),
    # C3 rehearses C1 and C2 so that one network keeps every stage, and trains long enough for
    # the rehearsal to win C1 back
    "c3": StageConfig(
        success=0.95,
        max_collision=0.05,
        min_env_steps=15_000_000,
        max_env_steps=30_000_000,
        ppo={"bound_coef": 0.05},
        corridor_radius_from_m=0.0,
        release_distance_from_m=0.0,
        rehearse=0.4,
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
    eval_episodes: int = 512
    """held-out episodes of each success check"""
    eval_seed: int = 1_000_003
    """seed of the held-out lifts (different from task_seed: lifts never trained on)"""
    max_steps: int = 500
    """environment time limit [control steps of 0.5 s]"""
    reward: str = "shaped"
    """the training reward: ``paper`` or ``shaped`` (``liftpath.env.reward.PRESETS``)"""
    reward_changes: dict = field(default_factory=dict)
    """coefficients of that reward to change, by name (``RewardConfig``'s fields), for example
    ``{c_time: 0.03}``"""
    mid_lift_starts: float = 0.5
    """fraction of the training lifts that start part-way along their way, carrying the module
    from the pick-up on (``liftpath.learn.starts``), drawn afresh for every chunk; held-out lifts
    always start at the start"""
    close_starts: float = 0.25
    """fraction of the training lifts that start close to an obstacle or the other crane, empty
    (``liftpath.learn.starts``), drawn afresh for every chunk"""
    set_neighbours: float = 0.0
    """fraction of the training lifts in which some of the modules beside the lift's place are
    already set, each of the nearest four with even odds (``liftpath.env.tasks``): set-downs
    between set modules, as a storey's later lifts make them (``liftpath plan-storey --method
    rl``); the held-out lifts too, in the same share"""
    close_starts_gated: bool = False
    """whether, in a stage that trains a network from scratch (no policy handed on), that
    fraction is scaled by the weakest crane's held-out success at the last check (0 until both
    cranes' lifts succeed), so that close starts come in as the lift is learned (measured over
    three chains and not adopted: docs/training.md, "Close starts once both cranes lift")"""
    corridor_radius_from_m: float = 2.5
    """[m] the training lifts' approach-corridor radius at a stage's start, narrowing linearly to
    the site's by ``corridor_narrowed_by`` of the stage's budget (0: the site's throughout);
    held-out lifts always use the site's"""
    release_distance_from_m: float = 1.0
    """[m] the training lifts' release tolerance (d_off) at a stage's start, narrowing with the
    corridors to the cranes' own (0: theirs throughout); held-out lifts always use theirs"""
    corridor_narrowed_by: float = 0.6
    """fraction of a stage's step budget after which the training corridor and release
    tolerance are the site's"""
    shield: bool = False
    """every command of training, held-out checks and recorded demonstrations through the
    anti-collision shield (``liftpath.shield``; docs/shield.md)"""
    updates_per_chunk: int = 10
    """PPO updates per jitted call; checks, logs and checkpoints happen between calls"""
    eval_every_steps: int = 1_000_000
    """environment steps between held-out checks (one also follows every chunk whose training
    episodes met the criterion, and the stage's last chunk)"""
    checkpoint_every: int = 4
    """chunks between checkpoints (one is also written at the end of every stage)"""
    demo_episodes: int = 256
    """episodes the runner records for a stage's demonstrations (only the successful ones kept)"""
    demo_noise: float = 0.2
    """std of the noise added to the executed actions while recording (labels stay clean)"""
    demo_seed: int = 2_000_003
    """seed of the recorded episodes' lifts (stage i uses demo_seed + i)"""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """the PPO settings common to every stage"""
    stages: dict = field(default_factory=lambda: dict(DEFAULT_STAGES))
    """stage name -> StageConfig"""

    def stage_ppo(self, stage: str) -> PPOConfig:
        """The PPO config of one stage (common settings with the stage's overrides)."""
        overrides = dict(self.stages[stage].ppo)
        for name in NESTED:
            if name in overrides:
                overrides[name] = dataclasses.replace(getattr(self.ppo, name), **overrides[name])
        return dataclasses.replace(self.ppo, **overrides)

    def stage_widening(self, stage: str) -> tuple[float, float]:
        """The corridor radius and release tolerance [m] one stage's training lifts start from
        (0: the site's own throughout)."""
        own = self.stages.get(stage, StageConfig())
        radius, d_off = own.corridor_radius_from_m, own.release_distance_from_m
        return (
            self.corridor_radius_from_m if radius is None else radius,
            self.release_distance_from_m if d_off is None else d_off,
        )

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


def _ppo(data: dict, where: str, nested_as_dicts: bool = False) -> dict:
    """PPO fields (a stage's overrides keep ``bc`` and ``gail`` as dicts, merged later)."""
    if not isinstance(data, dict):
        raise LiftpathError(f"{where}: expected a mapping of PPO fields")
    _check_fields(PPOConfig, data, where)
    data = dict(data)
    if "hidden" in data:
        data["hidden"] = tuple(int(x) for x in data["hidden"])
    for name, cls in NESTED.items():
        if name not in data:
            continue
        value = data[name]
        if isinstance(value, cls):
            continue
        if not isinstance(value, dict):
            raise LiftpathError(f"{where}.{name}: expected a mapping of {cls.__name__} fields")
        _check_fields(cls, value, f"{where}.{name}")
        value = dict(value)
        if "hidden" in value:
            value["hidden"] = tuple(int(x) for x in value["hidden"])
        data[name] = value if nested_as_dicts else cls(**value)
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
            overrides = _ppo(
                stage.pop("ppo", {}) or {}, f"{where}: stages.{name}.ppo", nested_as_dicts=True
            )
            for key in SHAPE_FIELDS:
                if key in overrides:
                    raise LiftpathError(
                        f"{where}: stages.{name}.ppo.{key}: the network is shared by every "
                        "stage; set it under ppo"
                    )
            demos = stage.pop("demos", None) or ()
            if not isinstance(demos, list | tuple):
                raise LiftpathError(f"{where}: stages.{name}.demos: expected a list, one per crane")
            stages[name] = StageConfig(**stage, ppo=overrides, demos=tuple(demos))
        config = CurriculumConfig(**data, ppo=ppo, stages=stages)
    except TypeError as e:
        raise LiftpathError(f"{where}: {e}") from e
    _validate(config, where)
    return config


def _validate(c: CurriculumConfig, where: str) -> None:
    p = c.ppo
    if p.num_envs % 2 or (p.num_envs // 2 * p.num_steps) % p.num_minibatches:
        raise LiftpathError(
            f"{where}: ppo: num_envs must be even (C1 and C2 split them between the cranes) and "
            "num_envs / 2 x num_steps must divide into num_minibatches"
        )
    if c.reward not in PRESETS:
        names = ", ".join(PRESETS)
        raise LiftpathError(f"{where}: reward must be one of {names}, not {c.reward!r}")
    unknown = sorted(set(c.reward_changes) - {f.name for f in dataclasses.fields(RewardConfig)})
    if unknown:
        raise LiftpathError(f"{where}: reward_changes: {unknown[0]!r} is not a reward coefficient")
    bad = [k for k, v in c.reward_changes.items() if not isinstance(v, int | float) or v != v]
    if bad:
        raise LiftpathError(f"{where}: reward_changes: {bad[0]} must be a number")
    for name in ("shield", "close_starts_gated"):
        if not isinstance(getattr(c, name), bool):
            raise LiftpathError(f"{where}: {name} must be true or false, not {getattr(c, name)!r}")
    for name in ("mid_lift_starts", "close_starts", "set_neighbours"):
        if not 0 <= getattr(c, name) <= 1:
            raise LiftpathError(f"{where}: {name} must be in [0, 1], not {getattr(c, name)}")
    if not 0 <= c.corridor_narrowed_by <= 1:
        raise LiftpathError(f"{where}: corridor_narrowed_by must be in [0, 1]")
    tolerances = ("corridor_radius_from_m", "release_distance_from_m")
    for name in tolerances:
        if not 0 <= getattr(c, name) <= 20:
            raise LiftpathError(f"{where}: {name} must be in [0, 20] m")
    for stage, s in c.stages.items():
        if not 0 <= s.rehearse < 1:
            raise LiftpathError(f"{where}: stages.{stage}.rehearse must be in [0, 1)")
        for name in tolerances:
            value = getattr(s, name)
            if value is not None and not 0 <= value <= 20:
                raise LiftpathError(f"{where}: stages.{stage}.{name} must be in [0, 20] m")
    if not isinstance(c.demo_episodes, int) or c.demo_episodes < 1:
        raise LiftpathError(f"{where}: demo_episodes must be a positive whole number")
    if not c.demo_noise >= 0:
        raise LiftpathError(f"{where}: demo_noise must be 0 or more, not {c.demo_noise!r}")
    for name in STAGE_ORDER:
        _validate_stage_ppo(c.stage_ppo(name) if name in c.stages else p, f"{where}: {name}: ppo")
        if name in c.stages:
            _validate_imitation(c, name, f"{where}: stages.{name}")
    for name, value in (
        ("n_tasks", c.n_tasks),
        ("eval_episodes", c.eval_episodes),
        ("updates_per_chunk", c.updates_per_chunk),
        ("eval_every_steps", c.eval_every_steps),
        ("checkpoint_every", c.checkpoint_every),
        ("ppo.num_envs", p.num_envs),
        ("ppo.num_steps", p.num_steps),
    ):
        if not isinstance(value, int) or value < 1:
            raise LiftpathError(f"{where}: {name} must be a positive whole number, not {value!r}")


def with_step_budget(config: CurriculumConfig, env_steps: int) -> CurriculumConfig:
    """Every stage trains exactly ``env_steps`` (``liftpath train --max-env-steps``): its budget
    and its minimum both become that."""
    stages = {
        name: dataclasses.replace(stage, min_env_steps=env_steps, max_env_steps=env_steps)
        for name, stage in config.stages.items()
    }
    return dataclasses.replace(config, stages=stages)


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


def _validate_stage_ppo(p: PPOConfig, where: str) -> None:
    """The fields a stage's PPO config may hold that the dataclass cannot check: exploration
    noise and failure replay."""
    rho = p.noise_correlation
    if not (isinstance(rho, int | float) and 0 <= rho < 1):
        raise LiftpathError(f"{where}.noise_correlation: must be in [0, 1), not {rho!r}")
    if not (isinstance(p.failure_replay, int | float) and 0 <= p.failure_replay < 1):
        raise LiftpathError(f"{where}.failure_replay: must be in [0, 1), not {p.failure_replay!r}")
    teacher = p.replay_teacher
    if not (isinstance(teacher, int | float) and teacher >= 0) or (
        teacher and not p.failure_replay
    ):
        raise LiftpathError(
            f"{where}.replay_teacher: must be a number >= 0, and 0 without failure_replay, "
            f"not {teacher!r}"
        )
    for name in ("failure_replay_size", "failure_replay_lead"):
        value = getattr(p, name)
        if not isinstance(value, int) or value < 1:
            raise LiftpathError(f"{where}.{name}: must be a positive whole number, not {value!r}")


def _validate_imitation(c: CurriculumConfig, stage: str, where: str) -> None:
    p = c.stage_ppo(stage)
    for name, value in (
        ("ppo.bc.pretrain_steps", p.bc.pretrain_steps),
        ("ppo.bc.steps", p.bc.steps),
    ):
        if not isinstance(value, int) or value < 0:
            raise LiftpathError(f"{where}.{name}: must be a whole number >= 0, not {value!r}")
    for name, value in (
        ("ppo.bc.batch_size", p.bc.batch_size),
        ("ppo.gail.epochs", p.gail.epochs),
        ("ppo.demo_buffer", p.demo_buffer),
    ):
        if not isinstance(value, int) or value < 1:
            raise LiftpathError(f"{where}.{name}: must be a positive whole number, not {value!r}")
    for name, value in (
        ("ppo.bc.strength", p.bc.strength),
        ("ppo.gail.strength", p.gail.strength),
        ("ppo.gail.gradient_penalty", p.gail.gradient_penalty),
    ):
        if not (isinstance(value, int | float) and value >= 0):
            raise LiftpathError(f"{where}.{name}: must be a number >= 0, not {value!r}")
    for name, value in (("ppo.bc.lr", p.bc.lr), ("ppo.gail.lr", p.gail.lr)):
        if not (isinstance(value, int | float) and value > 0):
            raise LiftpathError(f"{where}.{name}: must be a positive number, not {value!r}")
    if p.bc.loss not in LOSSES:
        raise LiftpathError(f"{where}.ppo.bc.loss: must be one of {', '.join(LOSSES)}")
    demos = c.stages[stage].demos
    if len(demos) > 2:
        raise LiftpathError(f"{where}.demos: one entry per crane (two at most), got {len(demos)}")
    for k, spec in enumerate(demos):
        if spec is None or spec in DEMO_SOURCES:
            continue
        if not isinstance(spec, str):
            raise LiftpathError(
                f"{where}.demos[{k}]: expected a stage, 'scripted', 'operator' or a file"
            )
        if spec in STAGE_ORDER and STAGE_ORDER.index(spec) >= STAGE_ORDER.index(stage):
            raise LiftpathError(f"{where}.demos[{k}]: {spec} is not an earlier stage than {stage}")
