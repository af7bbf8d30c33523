"""Site -> Scene: the arrays the clearance engine, the environment and the planners work on.

``clearance`` is the scene query: for a configuration of all cranes it returns each crane's
external clearance (moving parts against obstacles, and hanging parts against its own mast) with
the nearest obstacle, the internal clearance of every pair of cranes with the two closest parts,
and the rule verdicts. It is pure JAX, so it jits and vmaps.

The set-down exemption: a loaded crane's load may come within ``corridor_clearance_m`` (default 0:
touching, never penetrating) of its neighbours, instead of ``min_clearance_m``, only while its hook
is within ``corridor_radius_m`` in plan of the pick or place point and the load's bottom is less
than ``corridor_height_m`` above the module's bottom there. Inside that corridor the riggers turn
the load to the module's pose there (instead of along the jib). Nothing else is relaxed.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from dataclasses import dataclass

import chex
import jax
import jax.numpy as jnp
import numpy as np

from liftpath.crane.kinematics import hook_position
from liftpath.crane.params import CraneParams, crane_params
from liftpath.crane.parts import (
    HANGING_PARTS,
    LOAD,
    MAST,
    PART_NAMES,
    crane_boxes,
    guided_load_yaw,
    in_corridors,
    part_mask,
)
from liftpath.geometry.kernels import ROUNDING, box_distance
from liftpath.site.model import Obstacle, Site
from liftpath.site.reach import hook_point_for

FAR = 1.0e6
OBSTACLE_PAD = 32
"""obstacle counts of ``lift_scene`` are padded to a multiple of this, so that the scenes of every
leg and every span of a plan share one compiled query"""
"""distance reported where nothing is there to measure against [m]"""


def obstacle_box(o: Obstacle) -> np.ndarray:
    """An obstacle as a kernel box (7,)."""
    return np.array([*o.center, *(0.5 * np.asarray(o.size)), o.yaw], np.float32)


@chex.dataclass(frozen=True)
class SceneArrays:
    obstacles: chex.Array  # (m, 7) obstacle boxes
    cranes: CraneParams  # (n, ...) crane parameters
    load_size: chex.Array  # (n, 3) size of each crane's current module [m]
    corridors: chex.Array  # (n, 2, 4) pick and place corridors: hook x, y, module bottom z, yaw
    rules: chex.Array  # (5,) min clearance, min separation, corridor radius, height, clearance


@chex.dataclass(frozen=True)
class Clearance:
    external: chex.Array  # (n,) least distance of each crane to the environment [m]
    external_obstacle: chex.Array  # (n,) index of the nearest obstacle, -1 for the own mast
    external_part: chex.Array  # (n,) index into PART_NAMES of the crane's closest part
    external_ok: chex.Array  # (n,) bool, the clearance rule holds (exemption applied)
    internal: chex.Array  # (n_pairs,) least distance between the two cranes of each pair [m]
    internal_parts: chex.Array  # (n_pairs, 2) closest part of each crane of the pair
    internal_ok: chex.Array  # (n_pairs,) bool, the separation rule holds


def crane_pairs(n_cranes: int) -> tuple[tuple[int, int], ...]:
    """Every pair of cranes (i < j), the order of the internal clearances."""
    return tuple(itertools.combinations(range(n_cranes), 2))


def clearance(scene: SceneArrays, q: chex.Array, loaded: chex.Array) -> Clearance:
    """The scene query for configurations q (n, 3) and loaded flags (n,)."""
    r = scene.rules
    inside = in_corridors(scene.cranes, q, scene.load_size, scene.corridors, r[2], r[3])
    boxes = crane_boxes(
        scene.cranes, q, scene.load_size, guided_load_yaw(q, inside, scene.corridors)
    )
    present = part_mask(loaded)  # (n, P)
    n, n_parts = present.shape

    # EXTERNAL: moving parts against obstacles, hanging parts also against the crane's own mast
    moving = boxes[:, 1:]  # (n, P-1, 7): every part but the mast
    d_obst = box_distance(moving[:, :, None, :], scene.obstacles[None, None])  # (n, P-1, m)
    d_mast = box_distance(moving, boxes[:, MAST][:, None])  # (n, P-1)
    is_hanging = jnp.isin(jnp.arange(1, n_parts), jnp.array(HANGING_PARTS))
    d_mast = jnp.where(is_hanging, d_mast, FAR)
    d_env = jnp.concatenate([d_obst, d_mast[..., None]], -1)  # own mast is the last column
    d_env = jnp.where(present[:, 1:, None], d_env, FAR).reshape(n, -1)
    nearest = jnp.argmin(d_env, -1)
    n_env = d_obst.shape[-1] + 1
    obstacle = nearest % n_env
    part_dist = jnp.min(d_env.reshape(n, n_parts - 1, n_env), -1)  # (n, P-1)
    relaxed = jnp.any(inside, -1) & loaded
    required = jnp.full((n, n_parts - 1), scene.rules[0])
    required = required.at[:, LOAD - 1].set(jnp.where(relaxed, scene.rules[4], scene.rules[0]))
    external_ok = jnp.all(part_dist >= required - ROUNDING, -1)

    # INTERNAL: every part of one crane against every part of the other
    pairs = crane_pairs(n)
    if pairs:
        i, j = (jnp.array(k) for k in zip(*pairs, strict=True))
        d_pair = box_distance(boxes[i][:, :, None], boxes[j][:, None, :])  # (pairs, P, P)
        both = present[i][:, :, None] & present[j][:, None, :]
        d_pair = jnp.where(both, d_pair, FAR).reshape(len(pairs), -1)
        internal = jnp.min(d_pair, -1)
        flat = jnp.argmin(d_pair, -1)
        internal_parts = jnp.stack([flat // n_parts, flat % n_parts], -1)
    else:
        internal = jnp.zeros((0,))
        internal_parts = jnp.zeros((0, 2), jnp.int32)
    return Clearance(
        external=jnp.min(d_env, -1),
        external_obstacle=jnp.where(obstacle == n_env - 1, -1, obstacle),
        external_part=nearest // n_env + 1,
        external_ok=external_ok,
        internal=internal,
        internal_parts=internal_parts,
        internal_ok=internal >= scene.rules[1] - ROUNDING,
    )


@dataclass(frozen=True)
class Scene:
    """A compiled site: arrays for the kernels plus the names that go with their indices."""

    site: Site
    arrays: SceneArrays
    obstacle_ids: tuple[str, ...]
    crane_ids: tuple[str, ...]
    lift_modules: tuple[str | None, ...]
    """the module each crane is lifting now (None where it has none)"""

    @functools.cached_property
    def host(self) -> SceneArrays:
        """The arrays as NumPy arrays, for the planners' arithmetic on the host: each index
        into a device array is a dispatch of its own (about 0.4 ms on the CPU)."""
        return jax.tree_util.tree_map(np.asarray, self.arrays)

    @classmethod
    def from_site(cls, site: Site) -> Scene:
        """Compile a validated site, with each crane lifting its module in ``current_lifts``."""
        lifts: list[str | None] = [None] * len(site.cranes)
        for module_id in site.current_lifts:
            lifts[site.crane_index(site.module(module_id).crane)] = module_id
        load_size = np.zeros((len(site.cranes), 3), np.float32)
        corridors = np.full((len(site.cranes), 2, 4), FAR, np.float32)
        for k, module_id in enumerate(lifts):
            if module_id is None:
                continue
            module = site.module(module_id)
            crane = site.cranes[k]
            load_size[k] = module.size
            for c, pose in enumerate((module.pick, module.place)):
                corridors[k, c, :2] = hook_point_for(crane, module, pose)[:2]
                corridors[k, c, 2:] = pose.position[2], pose.yaw
        obstacles = np.array([obstacle_box(o) for o in site.obstacles], np.float32).reshape(-1, 7)
        r = site.rules
        rules = [
            r.min_clearance_m,
            r.min_crane_separation_m,
            r.corridor_radius_m,
            r.corridor_height_m,
            r.corridor_clearance_m,
        ]
        arrays = SceneArrays(
            obstacles=jnp.asarray(obstacles),
            cranes=crane_params(site.cranes),
            load_size=jnp.asarray(load_size),
            corridors=jnp.asarray(corridors),
            rules=jnp.asarray(np.array(rules, np.float32)),
        )
        return cls(
            site=site,
            arrays=arrays,
            obstacle_ids=tuple(o.id for o in site.obstacles),
            crane_ids=tuple(c.id for c in site.cranes),
            lift_modules=tuple(lifts),
        )

    def query(self, q: np.ndarray, loaded: np.ndarray | None = None) -> Clearance:
        """The scene query at q (n, 3); nothing loaded unless ``loaded`` says so."""
        if loaded is None:
            loaded = np.zeros(len(self.crane_ids), bool)
        return _clearance_jit(self.arrays, jnp.asarray(q, jnp.float32), jnp.asarray(loaded))

    def part_name(self, index: int) -> str:
        return PART_NAMES[int(index)]


_clearance_jit = jax.jit(clearance)


def module_obstacle(site: Site, module_id: str, where: str) -> Obstacle:
    """A module standing at its pick (``pick``) or place (``place``) pose, as an obstacle."""
    m = site.module(module_id)
    pose = m.pick if where == "pick" else m.place
    x, y, z = pose.position
    return Obstacle(
        id=f"{m.id}@{where}",
        kind="module",
        center=(x, y, z + m.size[2] / 2),
        size=m.size,
        yaw=pose.yaw,
    )


def lift_scene(
    site: Site, lifts: tuple[str | None, ...], extra: tuple[Obstacle, ...] = ()
) -> Scene:
    """The scene of ``site`` with its cranes lifting ``lifts`` and ``extra`` obstacles (modules
    waiting or set down), padded with far-away boxes, which change no distance, to a multiple of
    ``OBSTACLE_PAD``."""
    lifts = tuple(m for m in lifts if m is not None)
    scene = Scene.from_site(
        dataclasses.replace(site, obstacles=site.obstacles + tuple(extra), current_lifts=lifts)
    )
    obstacles = np.asarray(scene.arrays.obstacles)
    pad = -len(obstacles) % OBSTACLE_PAD
    far = np.tile(
        np.array([FAR / 10, FAR / 10, FAR / 10, 0.1, 0.1, 0.1, 0.0], np.float32), (pad, 1)
    )
    arrays = scene.arrays.replace(obstacles=jnp.asarray(np.concatenate([obstacles, far])))
    return dataclasses.replace(scene, arrays=arrays)


def clearance_report(scene: Scene, q: np.ndarray, loaded: np.ndarray | None = None) -> dict:
    """The scene query as plain data (names instead of indices), for JSON and text output."""
    loaded = np.zeros(len(scene.crane_ids), bool) if loaded is None else np.asarray(loaded)
    result = jax.device_get(scene.query(q, loaded))
    hooks = np.asarray(hook_position(scene.arrays.cranes, jnp.asarray(q, jnp.float32)))
    cranes = []
    for k, crane_id in enumerate(scene.crane_ids):
        obstacle = int(result.external_obstacle[k])
        cranes.append(
            {
                "id": crane_id,
                "q": {
                    "slew_deg": float(np.degrees(q[k][0])),
                    "trolley_m": float(q[k][1]),
                    "hook_m": float(q[k][2]),
                },
                "hook": [round(float(v), 4) for v in hooks[k]],
                "loaded": bool(loaded[k]),
                "module": scene.lift_modules[k] if loaded[k] else None,
                "external_clearance_m": float(result.external[k]),
                "nearest_obstacle": f"{crane_id}.mast"
                if obstacle < 0
                else scene.obstacle_ids[obstacle],
                "closest_part": PART_NAMES[int(result.external_part[k])],
                "external_ok": bool(result.external_ok[k]),
            }
        )
    internal = [
        {
            "cranes": [scene.crane_ids[i], scene.crane_ids[j]],
            "clearance_m": float(result.internal[p]),
            "parts": [PART_NAMES[int(x)] for x in result.internal_parts[p]],
            "ok": bool(result.internal_ok[p]),
        }
        for p, (i, j) in enumerate(crane_pairs(len(scene.crane_ids)))
    ]
    rules = scene.site.rules
    ok = all(c["external_ok"] for c in cranes) and all(p["ok"] for p in internal)
    return {
        "site": scene.site.name,
        "rules": {
            "min_clearance_m": rules.min_clearance_m,
            "min_crane_separation_m": rules.min_crane_separation_m,
        },
        "cranes": cranes,
        "internal": internal,
        "verdict": "pass" if ok else "fail",
    }
