"""The curriculum runner: C1 -> C2 -> C3, each stage from the previous stage's weights, each
ending when its held-out success criterion is met (or at its step budget).

A run folder holds ``config.json`` (the resolved config), ``checkpoint.npz`` (the latest
checkpoint), ``tb/`` (TensorBoard events) and per stage ``<stage>/curve.png``,
``<stage>/summary.json`` and ``<stage>/policy/``; ``policy/`` is the last finished stage's.

Knowledge transfer (as the paper): a stage with ``demos`` starts from demonstrations, per crane,
by behavioural-cloning pre-training, cloning alongside PPO and a GAIL reward (``liftpath.learn.bc``,
``liftpath.learn.gail``). A stage whose demonstrations a later stage of the run names is recorded
at its end: ``demo_episodes`` episodes of its trained policy on lifts of its own stage
(``demo_seed``), the successful ones kept, in ``<stage>/demos.npz`` (``liftpath-demos/1``);
``scripted`` demonstrations are recorded into ``<stage>/scripted_demos.npz`` when the stage
starts.

Each stage's ``summary.json`` says where its time went: ``wall_s`` (everything: task pools,
compilation, training, checks, checkpoints, plots), ``train_s`` (inside PPO's update calls),
``eval_s`` (held-out checks) and ``compile_s`` (JAX tracing and XLA compilation, wherever it
happened). Held-out checks run every ``eval_every_steps`` environment steps, after a chunk whose
training episodes met the stage's criterion, and at the stage's end.

Determinism: training advances in chunks of ``updates_per_chunk`` jitted PPO updates, and checks,
logs and checkpoints happen only between chunks, so a run resumed from a checkpoint computes the
same chunks on the same states as one left alone and ends with the same result.
"""

from __future__ import annotations

import contextlib
import functools
import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from liftpath.env.core import DualCraneEnv
from liftpath.env.factory import make, resolve_site
from liftpath.env.reward import PRESETS, RewardConfig
from liftpath.env.tasks import STAGES
from liftpath.errors import LiftpathError
from liftpath.files import atomic_write
from liftpath.learn.config import (
    DEMO_SOURCES,
    STAGE_ORDER,
    CurriculumConfig,
    StageConfig,
    config_from_dict,
)
from liftpath.learn.demos import Demos, load_demos, save_demos
from liftpath.learn.evaluate import (
    baseline,
    episode_runner,
    network_policy,
    summarise,
)
from liftpath.learn.imitation import demo_buffer, empty_buffer
from liftpath.learn.lanes import LaneParams, Lanes, stage_lanes
from liftpath.learn.plots import learning_curve
from liftpath.learn.ppo import PPO, PPOConfig, TrainState
from liftpath.learn.starts import along_the_way
from liftpath.learn.tensorboard import SummaryWriter
from liftpath.policy import checkpoint
from liftpath.policy.io import save_policy
from liftpath.shield import shielded

HISTORY_KEYS = ("env_steps", "episodes", "return", "length", "success", "collision")
EVAL_KEYS = ("env_steps", "success", "collision", "min_external", "min_internal", "weakest_crane")
Reporter = Callable[[dict], None]


def stages_for(stage: str) -> list[str]:
    """``all`` -> every stage in order, else the one named."""
    if stage == "all":
        return list(STAGE_ORDER)
    if stage not in STAGE_ORDER:
        raise LiftpathError(f"--stage: unknown stage {stage!r} (c1, c2, c3 or all)")
    return [stage]


class StageSeeds(NamedTuple):
    """The seeds of one stage's lifts (``CurriculumConfig``'s seeds plus the stage's index)."""

    task: int  # its training lifts
    held_out: int  # its held-out lifts
    demos: int  # the lifts its demonstrations are recorded on


class Curriculum:
    """One curriculum run in a folder. ``Curriculum(config, folder, stages).run()``."""

    def __init__(
        self,
        config: CurriculumConfig,
        folder: str | Path,
        stages: list[str],
        init: tuple[dict, dict] | None = None,
        report: Reporter | None = None,
    ) -> None:
        self.config = config
        self.folder = Path(folder)
        self.stages = stages
        self.init = init
        self.report = report or (lambda _: None)
        self._preloaded: dict | None = None

    def check_resume(self) -> None:
        """Read and check the folder's checkpoint now (a LiftpathError if it is unusable)."""
        self._preloaded = self._load()

    # SETUP

    def _spec(self, stage: str, seed: int, n: int) -> _EnvSpec:
        c = self.config
        return _EnvSpec(
            c.site, stage, n, seed, c.max_steps, c.reward, _changes(c), c.shield,
            neighbours=c.set_neighbours,
        )  # fmt: skip

    def _env(self, stage: str, seed: int, n: int) -> tuple:
        return _make_env(self._spec(stage, seed, n))

    def _lanes(self, stage: str, seed: int, n: int) -> tuple:
        rehearse = self.config.stages.get(stage, StageConfig()).rehearse
        return _make_lanes(self._spec(stage, seed, n)._replace(rehearse=rehearse))

    def _starts(
        self,
        stage: str,
        lanes: Lanes,
        params: LaneParams,
        seed: int,
        chunk: int,
        progress: float = 0.0,
        close_gate: float = 1.0,
    ) -> LaneParams:
        """The training lanes of one chunk: ``mid_lift_starts`` of their lifts start part-way and
        ``close_starts`` times ``close_gate`` close to trouble (``liftpath.learn.starts``), drawn
        afresh for every chunk, in corridors that narrow as the stage's budget is spent
        (``progress`` in [0, 1])."""
        params = self._corridors(params, stage, progress)
        fraction = self.config.mid_lift_starts
        close = self.config.close_starts * close_gate
        if fraction <= 0 and close <= 0:
            return params
        keys = jax.random.split(
            jax.random.fold_in(jax.random.PRNGKey(seed), chunk), len(lanes.lanes)
        )
        moved = tuple(
            along_the_way(lane.env, p, fraction, k, close)
            for lane, p, k in zip(lanes.lanes, params.lanes, keys, strict=True)
        )
        return params.replace(lanes=moved)

    def _corridors(self, params: LaneParams, stage: str, progress: float) -> LaneParams:
        """The training lanes with the corridor radius and release tolerance of this point in
        the stage."""
        c = self.config
        radius_from, d_off_from = c.stage_widening(stage)
        if radius_from <= 0 and d_off_from <= 0:
            return params
        left = max(0.0, 1.0 - progress / max(c.corridor_narrowed_by, 1e-9))

        def wider(own: object, start: float) -> object:
            return own + left * jnp.maximum(start - own, 0.0) if start > 0 else own

        def widened(p: object) -> object:
            radius = wider(p.rules[2], radius_from)
            d_off = wider(p.cranes.release_distance, d_off_from)
            cranes = p.cranes.replace(release_distance=d_off)
            return p.replace(rules=p.rules.at[2].set(radius), cranes=cranes)

        return params.replace(lanes=tuple(widened(p) for p in params.lanes))

    @classmethod
    def resume(cls, folder: str | Path, report: Reporter | None = None) -> Curriculum:
        """The run of a folder written by an earlier ``run`` (interrupted or not)."""
        folder = Path(folder)
        path = folder / "config.json"
        try:
            saved = json.loads(path.read_text())
        except FileNotFoundError as e:
            raise LiftpathError(f"{path}: no run to resume there (config.json is missing)") from e
        except (OSError, ValueError) as e:
            raise LiftpathError(f"{path}: not a readable run config ({e})") from e
        if not isinstance(saved, dict) or "config" not in saved or "stages" not in saved:
            raise LiftpathError(f"{path}: not a liftpath run config")
        run = cls(
            config_from_dict(saved["config"], str(path)), folder, saved["stages"], None, report
        )
        return run

    # RUN

    def run(self, resume: bool = False) -> dict:
        """Train every stage; returns {stage: summary}."""
        cfg = self.config
        self.folder.mkdir(parents=True, exist_ok=True)
        state = (self._preloaded or self._load()) if resume else None
        if state is None:
            config_text = json.dumps({"config": cfg.to_dict(), "stages": self.stages}, indent=2)
            atomic_write(self.folder / "config.json", config_text + "\n")
        writer = SummaryWriter(self.folder / "tb")
        results = dict(state["meta"]["results"]) if state else {}
        carry = self.init
        try:
            for stage in self.stages:
                if stage in results:
                    carry = state["carry"] if state and state["meta"]["stage"] == stage else carry
                    continue
                here = state if state and state["meta"]["stage"] == stage else None
                results[stage], carry = self._stage(stage, carry, here, results, writer)
                state = None
        finally:
            writer.close()
        return results

    def _seeds(self, stage: str) -> StageSeeds:
        """The seeds of a stage's lifts. They follow the stage's place in the curriculum, not in
        this run, so that ``--stage c2 --init DIR`` trains and checks on the lifts of a whole
        run's C2."""
        index, cfg = STAGES.index(stage), self.config
        return StageSeeds(cfg.task_seed + index, cfg.eval_seed + index, cfg.demo_seed + index)

    def _stage(
        self,
        stage: str,
        carry: tuple | None,
        resumed: dict | None,
        results: dict,
        writer: SummaryWriter,
    ) -> tuple[dict, tuple]:
        cfg = self.config
        clock = _Clock()
        scfg = cfg.stages.get(stage, StageConfig())
        pcfg = cfg.stage_ppo(stage) if stage in cfg.stages else cfg.ppo
        task_seed, eval_seed, _ = self._seeds(stage)
        lanes, pools = self._lanes(stage, task_seed, cfg.n_tasks)
        devices = _devices(pcfg, lanes)
        gated = cfg.close_starts_gated and carry is None and resumed is None
        run = _StageRun(stage=stage, results=results, devices=devices, gated=gated)
        params = self._starts(stage, lanes, pools, task_seed, 0, close_gate=run.gate())
        eval_env, eval_params = self._env(stage, eval_seed, cfg.eval_episodes)
        jitted = _compiled(pcfg, lanes, eval_env, cfg.eval_episodes, cfg.updates_per_chunk, devices)
        check = functools.partial(
            self._check,
            scfg=scfg,
            clock=clock,
            eval_fn=jitted.evaluate,
            params=eval_params,
            rehearsed=self._rehearsed_checks(stage, scfg),
        )
        key = jax.random.fold_in(jax.random.PRNGKey(cfg.seed), STAGES.index(stage))
        if resumed is None:
            demos, run.imitation = self._stage_demos(stage, pcfg.demo_buffer)
            run.ts = jitted.init(key, params, carry, demos)
            if pcfg.bc_updates:
                run.ts, _ = jitted.bc(run.ts, params)
                run.bc_steps = pcfg.bc_updates * pcfg.batch_size
            if demos is not None and pcfg.bc.pretrain_steps:
                run.ts, losses = jitted.pretrain(run.ts)
                losses = np.asarray(losses)
                run.imitation["bc_pretrain_loss"] = [float(losses[0]), float(losses[-1])]
            start, _ = check(run, steps=run.bc_steps)
            if "bc_pretrain_loss" in run.imitation:
                run.imitation["held_out_after_pretrain"] = {
                    k: start[k] for k in ("success", "collision")
                }
        else:
            run.ts = resumed["ts"]
            meta = resumed["meta"]
            run.chunk, run.bc_steps, run.imitation, run.gated = (
                meta[k] for k in ("chunk", "bc_steps", "imitation", "gated")
            )
            clock.add(meta["timing"])
            for k in HISTORY_KEYS:
                run.history[k] = list(resumed["extra"][f"history/{k}"])
            for key, values in resumed["extra"].items():
                if key.startswith("evals/"):  # EVAL_KEYS, and the rehearsed stages' success
                    run.evals[key.removeprefix("evals/")] = list(values)
            run.best, run.best_summary = resumed["best"], meta["best_summary"]
            run.best_score = tuple(meta["best_score"])
        per_chunk = cfg.updates_per_chunk * pcfg.batch_size
        max_chunks = max(1, -(-(scfg.max_env_steps - run.bc_steps) // per_chunk))
        last_eval = {k: v[-1] for k, v in run.evals.items()} if run.evals["env_steps"] else None
        passed = False
        while run.chunk < max_chunks and not passed:
            with clock.measure("train_s"):
                params = self._starts(
                    stage, lanes, pools, task_seed, run.chunk, run.chunk / max_chunks, run.gate()
                )
                run.ts, metrics = jitted.chunk(run.ts, params)
                metrics = jax.device_get(metrics)
            run.chunk += 1
            steps = run.bc_steps + run.chunk * per_chunk
            for u in range(cfg.updates_per_chunk):
                run.history["env_steps"].append(steps - per_chunk + (u + 1) * pcfg.batch_size)
                for k in HISTORY_KEYS[1:]:
                    run.history[k].append(float(metrics[k][u]))
            if self._check_due(run, scfg, metrics, steps, run.chunk == max_chunks):
                last_eval, passed = check(run, steps=steps)
            self._log(writer, stage, metrics, steps, last_eval, clock, scfg.max_env_steps)
            if run.chunk % cfg.checkpoint_every == 0 and not passed and run.chunk < max_chunks:
                self._save(run, clock, finished=False)
        run.passed = passed
        run.steps = run.bc_steps + run.chunk * per_chunk
        return self._finish(run, scfg, clock)

    def _check_due(
        self, run: _StageRun, scfg: StageConfig, metrics: dict, steps: int, last: bool
    ) -> bool:
        """Whether a held-out check follows this chunk: ``eval_every_steps`` since the last one,
        the stage's last chunk, or training episodes that met the criterion once the stage may
        end."""
        since = steps - (run.evals["env_steps"][-1] if run.evals["env_steps"] else 0)
        ended = np.asarray(metrics["episodes"]).sum()
        weights = np.asarray(metrics["episodes"]) / max(ended, 1)
        success = float(np.sum(np.asarray(metrics["success"]) * weights))
        collision = float(np.sum(np.asarray(metrics["collision"]) * weights))
        met = ended > 0 and success >= scfg.success and collision <= scfg.max_collision
        return (
            last or since >= self.config.eval_every_steps or (met and steps >= scfg.min_env_steps)
        )

    def _rehearsed_checks(self, stage: str, scfg: StageConfig) -> dict[str, tuple]:
        """(episode runner, held-out params) of each earlier stage a stage rehearses: the same
        held-out lifts those stages checked on in a whole curriculum."""
        if not scfg.rehearse:
            return {}
        cfg, checks = self.config, {}
        for earlier in STAGES[: STAGES.index(stage)]:
            env, params = self._env(earlier, self._seeds(earlier).held_out, cfg.eval_episodes)
            checks[earlier] = (episode_runner(env, network_policy, cfg.eval_episodes), params)
        return checks

    def _check(
        self,
        run: _StageRun,
        scfg: StageConfig,
        clock: _Clock,
        eval_fn: Callable,
        params: object,
        steps: int,
        rehearsed: dict[str, tuple] | None = None,
    ) -> tuple[dict, bool]:
        """One held-out success check: its figures, whether the stage may end (it has trained
        ``min_env_steps`` and the best policy so far meets the criterion), and the policy kept
        if it is the best so far (criterion met, then success, then fewer collisions; the earlier
        policy on a tie). A stage that rehearses earlier stages also checks their held-out lifts
        (``rehearsed``) and ranks by the mean success over its own and theirs: the network it
        hands on must keep them (ranked on C3 lifts alone, a C3 stage handed on a policy that
        did 0.3 % of C1's, where its last one did 98.6 %)."""
        theta = jax.device_get((run.ts.nets, run.ts.stats))  # off the training's devices
        with clock.measure("eval_s"):
            summary = summarise(params, jax.device_get(eval_fn(theta, params)))
            earlier = {
                s: summarise(p, jax.device_get(fn(theta, p)))
                for s, (fn, p) in (rehearsed or {}).items()
            }
        if earlier:
            summary = summary | {"rehearsed": earlier}
        figures = {
            "env_steps": steps,
            "success": summary["success_rate"],
            "collision": summary["collision_rate"],
            "min_external": _num(summary["min_external_clearance_m"]),
            "min_internal": _num(summary["min_internal_clearance_m"]),
            "weakest_crane": _weakest_crane(summary),
        }
        for k in EVAL_KEYS:
            run.evals[k].append(figures[k])
        for s, e in earlier.items():
            figures[f"{s}_success"] = e["success_rate"]
            run.evals.setdefault(f"{s}_success", []).append(e["success_rate"])
        meets = (
            summary["success_rate"] >= scfg.success
            and summary["collision_rate"] <= scfg.max_collision
        )
        kept = [summary["success_rate"], *(e["success_rate"] for e in earlier.values())]
        score = (float(meets), float(np.mean(kept)), -summary["collision_rate"])
        if score > run.best_score:
            run.best, run.best_score, run.best_summary = theta, score, summary
        return figures, run.best_score[0] == 1.0 and steps >= scfg.min_env_steps

    def _finish(self, run: _StageRun, scfg: StageConfig, clock: _Clock) -> tuple[dict, tuple]:
        """Held-out figures of the stage's policy (the best held-out check's), curve, summary and
        checkpoint."""
        cfg = self.config
        folder = self.folder / run.stage
        theta = run.best
        final = run.best_summary
        timing = clock.figures()
        summary = {
            "stage": run.stage,
            "passed": bool(run.passed),
            "criterion": {"success": scfg.success, "max_collision": scfg.max_collision},
            "env_steps": int(run.steps),
            "bc_env_steps": int(run.bc_steps),
            "devices": run.devices,
            **timing,
            "steps_per_second": round(run.steps / max(timing["wall_s"], 1e-9), 1),
            "train_steps_per_second": round(run.steps / max(timing["train_s"], 1e-9), 1),
            "held_out": final,
        }
        if run.imitation:
            summary["imitation"] = run.imitation
        info = {"stage": run.stage, "site": cfg.site or "casestudy", "held_out": final}
        save_policy(folder / "policy", *theta, info)
        save_policy(self.folder / "policy", *theta, info)
        learning_curve(folder / "curve.png", run.stage, run.history, run.evals)
        run.results = dict(run.results) | {run.stage: summary}
        self._save(run, clock, finished=True)
        summary["wall_s"] = round(clock.figures()["wall_s"], 2)  # plots and checkpoint included
        summary["steps_per_second"] = round(run.steps / max(summary["wall_s"], 1e-9), 1)
        atomic_write(folder / "summary.json", json.dumps(summary, indent=2) + "\n")
        self.report({"event": "stage_end", "stage": run.stage, "summary": summary})
        if self._needed_later(run.stage):
            self._record_stage_demos(run.stage, theta)
        return summary, theta

    # DEMONSTRATIONS

    def _needed_later(self, stage: str) -> bool:
        later = self.stages[self.stages.index(stage) + 1 :]
        return any(stage in self.config.stages[s].demos for s in later if s in self.config.stages)

    def _record(self, stage: str, source: str, theta: object) -> Demos:
        """Record ``demo_episodes`` episodes of stage ``stage`` (a scripted source, or the network
        theta)."""
        from liftpath.learn.record import rollout_demos

        cfg, seed = self.config, self._seeds(stage).demos
        env, params = self._env(stage, seed, cfg.demo_episodes)
        if source in DEMO_SOURCES:
            policy, theta, detail = baseline(source, params)
        else:
            policy, detail = network_policy, f"{stage}/policy (this run)"
        self.report({"event": "note", "stage": stage, "text": f"recording {stage} {source} demos"})
        meta = {"site": cfg.site or "casestudy", "stage": stage, "source": source}
        return rollout_demos(
            env, params, policy, theta, cfg.demo_episodes, meta | {"source_detail": detail},
            cfg.demo_noise, seed,
        )  # fmt: skip

    def _record_stage_demos(self, stage: str, theta: tuple) -> Path:
        path = self.folder / stage / "demos.npz"
        demos = self._record(stage, "policy", theta)
        save_demos(path, demos)
        c = demos.meta["counts"]
        self.report(
            {
                "event": "note",
                "stage": stage,
                "text": f"{stage}: wrote {path} ({c['episodes']} successful episodes of "
                f"{demos.meta['attempted']}, {c['rows']:,} rows)",
            }
        )
        return path

    def _demos_of(self, spec: str, stage: str) -> Demos:
        """The demonstrations one ``demos`` entry of ``stage`` names."""
        if spec in DEMO_SOURCES:
            path = self.folder / stage / f"{spec}_demos.npz"
            if not path.exists():
                save_demos(path, self._record(stage, spec, None))
            return load_demos(path)
        if spec in STAGE_ORDER:
            path = self.folder / spec / "demos.npz"
            if not path.exists():
                policy = self.folder / spec / "policy"
                if not (policy / "policy.npz").exists():
                    raise LiftpathError(
                        f"stages.{stage}.demos: stage {spec} has no trained policy in "
                        f"{self.folder} to record demonstrations from (train {spec} in this run "
                        "or name a liftpath-demos/1 file)"
                    )
                from liftpath.policy.io import load_policy

                nets, stats, _ = load_policy(policy)
                self._record_stage_demos(spec, (nets, stats))
            return load_demos(path)
        return load_demos(spec)

    def _stage_demos(self, stage: str, size: int) -> tuple[dict | None, dict]:
        """The stage's demonstration buffer (None without demos) and what went into it."""
        specs = self.config.stages[stage].demos if stage in self.config.stages else ()
        if not any(s is not None for s in specs):
            return None, {}
        per_crane = [None if s is None else self._demos_of(s, stage) for s in specs]
        per_crane += [None] * (2 - len(per_crane))
        rows = [0 if d is None else int(np.sum(d.crane == k)) for k, d in enumerate(per_crane)]
        info = {"demos": list(specs), "demo_rows": rows}
        return demo_buffer(per_crane, size, self._seeds(stage).demos), info

    # LOGS AND CHECKPOINTS

    def _log(
        self,
        writer: SummaryWriter,
        stage: str,
        metrics: dict,
        steps: int,
        last_eval: dict | None,
        clock: _Clock,
        max_steps: int,
    ) -> None:
        seen = np.asarray(metrics["episodes"]) > 0
        mean = {
            k: float(np.mean(np.asarray(metrics[k])[seen])) if seen.any() else float("nan")
            for k in ("return", "success", "collision", "length")
        }
        scalars = {f"{stage}/train/{k}": v for k, v in mean.items() if np.isfinite(v)}
        for k, v in metrics.items():
            if (
                "loss" in k
                or k in ("entropy", "approx_kl", "mean_beyond")
                or k.startswith(("gail_", "bc_"))
            ):
                scalars[f"{stage}/loss/{k}"] = float(np.asarray(v)[-1])
        if last_eval is not None:
            for k, v in last_eval.items():
                if k != "env_steps" and np.isfinite(v):
                    scalars[f"{stage}/held_out/{k}"] = v
        timing = clock.figures()
        sps = steps / max(timing["wall_s"], 1e-9)
        train_sps = steps / max(timing["train_s"], 1e-9)
        scalars[f"{stage}/steps_per_second"] = sps
        scalars[f"{stage}/train_steps_per_second"] = train_sps
        writer.scalars(steps, scalars)
        self.report(
            {
                "event": "progress",
                "stage": stage,
                "steps": steps,
                "max_steps": max_steps,
                "sps": sps,
                "train_sps": train_sps,
                "train": mean,
                "held_out": last_eval,
            }
        )

    def _save(self, run: _StageRun, clock: _Clock, finished: bool) -> None:
        extra = {f"history/{k}": np.asarray(v, np.float64) for k, v in run.history.items()}
        extra |= {f"evals/{k}": np.asarray(v, np.float64) for k, v in run.evals.items()}
        best = run.best if run.best is not None else (run.ts.nets, run.ts.stats)
        extra |= {f"best/{i}": np.asarray(x) for i, x in enumerate(jax.tree_util.tree_leaves(best))}
        meta = {
            "fingerprint": self.config.fingerprint(),
            "stages": self.stages,
            "stage": run.stage,
            "chunk": run.chunk,
            "timing": clock.figures(),
            "bc_steps": run.bc_steps,
            "imitation": run.imitation,
            "gated": run.gated,
            "finished": finished,
            "results": run.results,
            "best_score": list(run.best_score),
            "best_summary": run.best_summary,
        }
        checkpoint.save(self.folder / "checkpoint.npz", run.ts, meta, extra)

    def _load(self) -> dict | None:
        path = self.folder / "checkpoint.npz"
        if not path.exists():
            return None
        meta, arrays = checkpoint.read(path)
        if meta.get("fingerprint") != self.config.fingerprint():
            raise LiftpathError(f"{path}: checkpoint was written by a different config")
        stage = meta.get("stage")
        if stage not in self.stages:
            raise LiftpathError(f"{path}: checkpoint is of stage {stage!r}, not of this run")
        pcfg = self.config.stage_ppo(stage)
        lanes, params = self._lanes(stage, self._seeds(stage).task, self.config.n_tasks)
        demos = None
        if meta.get("imitation", {}).get("demos"):
            demos = empty_buffer(lanes.n_slots, pcfg.demo_buffer)
        template = PPO(pcfg, lanes).init(jax.random.PRNGKey(0), params, None, demos)
        ts: TrainState = checkpoint.restore(path, template, arrays)
        ts = jax.tree_util.tree_map(jnp.asarray, ts)
        extra = checkpoint.extras(arrays)
        structure = jax.tree_util.tree_structure((ts.nets, ts.stats))
        n_leaves = structure.num_leaves
        if any(f"best/{i}" not in extra for i in range(n_leaves)):
            raise LiftpathError(f"{path}: checkpoint does not match this run: no best policy")
        best = jax.tree_util.tree_unflatten(
            structure, [jnp.asarray(extra[f"best/{i}"]) for i in range(n_leaves)]
        )
        carry = best if meta["finished"] else (ts.nets, ts.stats)
        return {"meta": meta, "ts": ts, "extra": extra, "best": best, "carry": carry}


def _changes(c: CurriculumConfig) -> tuple:
    """The config's reward changes as a hashable key."""
    return tuple(sorted(c.reward_changes.items()))


class _EnvSpec(NamedTuple):
    """What a stage's environments are made from (hashable: runs in one process share them)."""

    site: str | None
    stage: str
    n_tasks: int
    seed: int
    max_steps: int
    reward: str
    changes: tuple
    shield: bool
    rehearse: float = 0.0
    neighbours: float = 0.0

    def reward_config(self) -> RewardConfig:
        return PRESETS[self.reward].replace(**dict(self.changes))


@functools.lru_cache(maxsize=16)
def _make_env(spec: _EnvSpec) -> tuple:
    """Environments are immutable: runs in one process share them."""
    site = resolve_site(spec.site)
    env, params = make(
        site=site,
        stage=spec.stage,
        n_tasks=spec.n_tasks,
        seed=spec.seed,
        neighbours=spec.neighbours,
        max_steps=spec.max_steps,
        reward=spec.reward_config(),
    )
    return (shielded(env, site, float(params.dt)) if spec.shield else env), params


@functools.lru_cache(maxsize=16)
def _make_lanes(spec: _EnvSpec) -> tuple:
    """A stage's training lanes (``liftpath.learn.lanes``), shared by runs in one process."""
    return stage_lanes(
        spec.site,
        spec.stage,
        spec.n_tasks,
        spec.seed,
        spec.shield,
        spec.rehearse,
        spec.neighbours,
        max_steps=spec.max_steps,
        reward=spec.reward_config(),
    )


def _devices(config: PPOConfig, lanes: Lanes) -> int:
    """How many devices PPO splits its environments over: the most of the local ones
    (``liftpath train`` makes one a CPU core) that share them evenly; one where GAIL trains."""
    if config.gail.strength > 0:
        return 1
    envs = lanes.per_lane(config.num_envs)
    return max(n for n in range(1, jax.local_device_count() + 1) if envs % n == 0)


@functools.lru_cache(maxsize=16)
def _compiled(
    config: PPOConfig,
    lanes: Lanes,
    eval_env: DualCraneEnv,
    n_eval: int,
    per_chunk: int,
    devices: int = 1,
) -> _Programs:
    """The jitted programs of one PPO config (environment values are arguments, so stages with
    the same shapes share one compilation)."""
    ppo = PPO(config, lanes, devices)
    return _Programs(
        init=ppo.init,  # not jitted: jitted, a C1 run of seed 1 hung in XLA at its first check
        chunk=ppo.data_parallel(lambda ts, p: ppo.updates(ts, p, per_chunk)),
        bc=ppo.data_parallel(lambda ts, p: ppo.bc_updates(ts, p, config.bc_updates)),
        pretrain=jax.jit(ppo.pretrain),
        evaluate=episode_runner(eval_env, network_policy, n_eval),
    )


class _Programs(NamedTuple):
    init: Callable  # (key, lane params, carry, demos) -> TrainState
    chunk: Callable  # (TrainState, lane params) -> (TrainState, metrics of each update)
    bc: Callable  # (TrainState, lane params) -> (TrainState, metrics): the cloning warm start
    pretrain: Callable  # TrainState -> (TrainState, losses): cloning of demonstrations
    evaluate: Callable  # ((nets, stats), held-out params) -> episode figures


COMPILE_EVENTS = (
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "/jax/core/compile/backend_compile_duration",
    "/jax/compilation_cache/cache_retrieval_time_sec",
)
"""JAX's monitoring events of tracing, lowering, XLA compilation and loading compiled programs
from the persistent cache"""
_compiled_for_s = [0.0]
"""seconds spent compiling in this process so far"""


def _count_compilation(event: str, duration: float, **_: object) -> None:
    if event in COMPILE_EVENTS:
        _compiled_for_s[0] += duration


jax.monitoring.register_event_duration_secs_listener(_count_compilation)


class _Clock:
    """A stage's wall time, split: time inside named phases, less the JAX compilation that
    happened in them (counted apart, in ``compile_s``, wherever it happened)."""

    def __init__(self) -> None:
        self.start = time.perf_counter()
        self.compile_start = _compiled_for_s[0]
        self.phases = {"train_s": 0.0, "eval_s": 0.0}
        self.before = {"wall_s": 0.0, "compile_s": 0.0}

    def add(self, figures: dict) -> None:
        """Carry on from the figures of an earlier process (a resumed stage)."""
        for k in self.phases:
            self.phases[k] += figures[k]
        for k in self.before:
            self.before[k] += figures[k]

    @contextlib.contextmanager
    def measure(self, phase: str) -> Iterator[None]:
        t0, c0 = time.perf_counter(), _compiled_for_s[0]
        yield
        elapsed = time.perf_counter() - t0
        # JAX's events may overlap (a trace inside a trace): never count more than elapsed
        self.phases[phase] += elapsed - min(_compiled_for_s[0] - c0, elapsed)

    def figures(self) -> dict:
        wall = self.before["wall_s"] + time.perf_counter() - self.start
        compiling = self.before["compile_s"] + _compiled_for_s[0] - self.compile_start
        train, evals = self.phases["train_s"], self.phases["eval_s"]
        return {
            "wall_s": round(wall, 3),
            "train_s": round(train, 3),
            "eval_s": round(evals, 3),
            "compile_s": round(min(compiling, wall - train - evals), 3),
        }


@dataclass
class _StageRun:
    """Where one stage stands (what a checkpoint holds besides the train state)."""

    stage: str
    results: dict
    devices: int = 1
    """devices PPO split the environments over"""
    ts: TrainState | None = None
    chunk: int = 0
    bc_steps: int = 0
    steps: int = 0
    passed: bool = False
    imitation: dict = field(default_factory=dict)
    history: dict = field(default_factory=lambda: {k: [] for k in HISTORY_KEYS})
    evals: dict = field(default_factory=lambda: {k: [] for k in EVAL_KEYS})
    best: tuple | None = None
    """(nets, stats) of the best held-out check so far: what the stage hands on"""
    best_score: tuple = (-1.0,)
    best_summary: dict | None = None
    """the held-out figures of that best policy"""
    gated: bool = False
    """whether close starts wait for the weakest crane (``close_starts_gated``, from scratch)"""

    def gate(self) -> float:
        """The share of ``close_starts`` the next chunk draws: the weakest crane's held-out
        success at the last check where gated (0 before any), else all of them."""
        if not self.gated:
            return 1.0
        return self.evals["weakest_crane"][-1] if self.evals["weakest_crane"] else 0.0


def _weakest_crane(summary: dict) -> float:
    """The least success rate of a crane that has lifts in a held-out check."""
    rates = [r for r in summary["success_by_crane"] if r is not None]
    return min(rates, default=summary["success_rate"])


def _num(x: float | None) -> float:
    return float("nan") if x is None else float(x)
