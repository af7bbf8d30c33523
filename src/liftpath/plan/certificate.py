"""The collision checker of every planner, and the motion certificate that stops tunnelling.

A state is checked with the exact clearance engine (``liftpath.scene.clearance``, jitted once and
vmapped over batches). A straight motion in q between two checked states is certified safe when,
for every pair of consecutive samples i, j along it,

    (c_i + c_j - D_ij) / 2 >= threshold    (and c_i, c_j >= threshold),

where c are the clearances at the samples and D_ij bounds the displacement of any point of the
crane and its load between them: D = R |Δslew| + |Δtrolley| + |Δhook|, with R the largest radius
of any part about the mast axis (jib tip, counter-jib end, load corners at the farthest trolley
position). Any point between the samples lies within s D of sample i and (1 - s) D of sample j,
and a distance moves no faster than the points it measures, so the clearance in between is at
least (c_i + c_j - D) / 2. Samples are placed so that D <= ``delta`` and refined where that is not
enough. A loaded crane whose hook may enter an approach corridor in between gets a further
half-diagonal x π/2 (the riggers turn the load to its pose in there, see ``crane.parts``).

Travel never uses the corridor exemption: the threshold is ``min_clearance_m`` for the crane and
``min_crane_separation_m`` between cranes. The vertical approach into a corridor (slew and trolley
fixed over the pick or place point) is checked instead by its swept volume, exactly: a pure hoist
motion sweeps the rope, hook and load along z, and the swept shape of a VA-OBB moving vertically
is again a VA-OBB; above the corridor's top the load still hangs along the jib and turns about the
rope as it enters, which a square box of its half-diagonal, from the corridor's top up to the
descent's start, covers. Those boxes are measured with the same kernel against the same
obstacles, with the corridor rule for the load inside the corridor and the ordinary rules for
everything else (the turning load's box included).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from liftpath.crane.parts import HOOK, LOAD, MAST, ROPE, crane_boxes, part_mask
from liftpath.geometry.kernels import ROUNDING, box_distance
from liftpath.scene import FAR, Scene, clearance

DELTA = 0.25
"""largest displacement bound between two certificate samples [m]"""


def _batched(scene: object, q: jax.Array, loaded: jax.Array) -> tuple[jax.Array, jax.Array]:
    c = jax.vmap(clearance, in_axes=(None, 0, 0))(scene, q, loaded)
    return c.external, c.internal


_clearances = jax.jit(_batched)


BUCKETS = (1, 256, 1024, 4096, 8192, 16384, 32768)
"""batch sizes the clearance query is compiled for (larger batches go in pieces)"""


def _bucket(n: int) -> int:
    return next((b for b in BUCKETS if b >= n), BUCKETS[-1])


def reach_radius(scene: Scene, k: int, loaded: bool) -> float:
    """R: the largest distance from crane k's mast axis of any point of its slewing parts [m]."""
    crane = scene.site.cranes[k]
    g = crane.geometry
    half = 0.5 * g.jib_width
    size = scene.host.load_size[k].astype(float)
    corner = math.hypot(size[0] / 2, size[1] / 2) if loaded else math.sqrt(2) * 0.4
    return max(
        math.hypot(crane.jib_length, half),
        math.hypot(crane.counter_jib_length, half),
        crane.trolley_range[1] + max(corner, 0.5 * g.trolley_length),
    )


@dataclass
class Checker:
    """Clearances of one scene for batches of configurations of every crane.

    ``q_rest`` (n, 3) holds the cranes that do not move, or (R, n, 3) several poses of them (the
    moving crane must then keep the rules against each); ``loaded`` (n,) their loads.
    """

    scene: Scene
    q_rest: np.ndarray
    loaded: np.ndarray
    calls: int = 0
    states: int = 0

    @property
    def rules(self) -> tuple[float, float]:
        r = self.scene.site.rules
        return r.min_clearance_m, r.min_crane_separation_m

    @property
    def rests(self) -> np.ndarray:
        """(R, n, 3) the poses of the cranes at rest."""
        q = np.asarray(self.q_rest, float)
        return q[None] if q.ndim == 2 else q

    def full(self, k: int, q: np.ndarray) -> np.ndarray:
        """Configurations (R·B, n, 3) with crane k at q (B, 3), the others at each rest pose."""
        out = np.repeat(self.rests, len(q), 0)
        out[:, k] = np.tile(q, (len(self.rests), 1))
        return out

    def query_moving(self, k: int, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """External (B, n) and internal (B, pairs) clearances with crane k at q (B, 3), the least
        over the rest poses."""
        ext, inn = self.query(self.full(k, q))
        r = len(self.rests)
        return ext.reshape(r, len(q), -1).min(0), inn.reshape(r, len(q), -1).min(0)

    def query(self, q_all: np.ndarray, loaded: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """External (B, n) and internal (B, pairs) clearances at configurations (B, n, 3)."""
        if len(q_all) > BUCKETS[-1]:
            parts = [
                self.query(
                    q_all[i : i + BUCKETS[-1]],
                    None if loaded is None else loaded[i : i + BUCKETS[-1]],
                )
                for i in range(0, len(q_all), BUCKETS[-1])
            ]
            return tuple(np.concatenate(x) for x in zip(*parts, strict=True))
        b = len(q_all)
        size = _bucket(b)
        q = np.zeros((size, *q_all.shape[1:]), np.float32)
        q[:b] = q_all
        q[b:] = q_all[-1]
        lo = np.repeat(self.loaded[None], b, 0) if loaded is None else np.asarray(loaded, bool)
        lo = np.concatenate([lo, np.repeat(lo[-1:], size - b, 0)])
        ext, inn = _clearances(self.scene.arrays, jnp.asarray(q), jnp.asarray(lo))
        self.calls += 1
        self.states += b
        return np.asarray(ext, float)[:b], np.asarray(inn, float)[:b]

    def warm_up(self) -> None:
        """Compile the query for every batch size (outside any planner's clock)."""
        for size in BUCKETS:
            self.query(np.repeat(self.rests[:1], size, 0))

    def margins(self, k: int, q: np.ndarray) -> np.ndarray:
        """(B,) least margin of crane k at q (B, 3) over its clearance and separation rules."""
        ext, inn = self.query_moving(k, q)
        clr, sep = self.rules
        m = ext[:, k] - clr
        if inn.shape[1]:
            m = np.minimum(m, inn.min(1) - sep)
        return m

    def in_range(self, k: int, q: np.ndarray) -> np.ndarray:
        crane = self.scene.site.cranes[k]
        (r0, r1), (h0, h1) = crane.trolley_range, crane.hook_range
        return (q[:, 1] >= r0) & (q[:, 1] <= r1) & (q[:, 2] >= h0) & (q[:, 2] <= h1)


def displacement(r: float, dq: np.ndarray) -> np.ndarray:
    """Bound (…,) on the displacement of any point of a crane for configuration steps dq (…, 3)."""
    return r * np.abs(dq[..., 0]) + np.abs(dq[..., 1]) + np.abs(dq[..., 2])


def corridor_risk(scene: Scene, k: int, q: np.ndarray) -> np.ndarray:
    """(B-1,) the load's turn in a corridor (half-diagonal × π/2) where a step of a loaded crane k
    between consecutive samples q (B, 3) may enter one of its corridors, else 0: the hook moves
    in plan by at most r_max |Δslew| + |Δtrolley| and the load's bottom by |Δhook|."""
    p = scene.host
    crane = scene.site.cranes[k]
    rules = scene.site.rules
    size = p.load_size[k].astype(float)
    cor = p.corridors[k].astype(float)  # (2, 4)
    hook = np.stack(
        [
            crane.base[0] + q[:, 1] * np.cos(q[:, 0]),
            crane.base[1] + q[:, 1] * np.sin(q[:, 0]),
            crane.jib_height - q[:, 2],
        ],
        -1,
    )
    bottom = hook[:, 2] - crane.geometry.rigging_height - size[2]
    plan = np.linalg.norm(hook[:, None, :2] - cor[None, :, :2], axis=-1)  # (B, 2)
    above = bottom[:, None] - cor[None, :, 2]
    dq = np.abs(np.diff(q, axis=0))
    moved = crane.trolley_range[1] * dq[:, 0] + dq[:, 1]
    near = np.minimum(plan[:-1], plan[1:]) - moved[:, None] <= rules.corridor_radius_m
    low = np.minimum(above[:-1], above[1:]) - dq[:, 2:3] < rules.corridor_height_m
    risky = np.any(near & low, -1)
    return np.where(risky, math.hypot(size[0] / 2, size[1] / 2) * math.pi / 2, 0.0)


def densify(path: np.ndarray, r: float, delta: float = DELTA) -> tuple[np.ndarray, np.ndarray]:
    """Samples (S, 3) along a path (k, 3), slew unwrapped, so that consecutive samples are at most
    ``delta`` apart in displacement bound; every waypoint is a sample. Also (S-1,) the path
    segment of each step."""
    out, seg = [path[:1]], []
    for i in range(len(path) - 1):
        a, b = path[i], path[i + 1]
        n = max(1, math.ceil(float(displacement(r, b - a)) / delta))
        s = np.linspace(0, 1, n + 1)[1:, None]
        out.append(a + s * (b - a))
        seg += [i] * n
    return np.concatenate(out), np.asarray(seg, int)


@dataclass(frozen=True)
class Certificate:
    ok: bool
    min_external: float
    """least external clearance of the moving crane over the samples [m]"""
    min_internal: float
    """least internal clearance over the samples [m] (FAR with one crane)"""
    samples: int
    reason: str = ""
    bad_segment: int = -1
    """the first path segment that failed (-1: none, or not a path)"""
    bad_time: float = math.nan
    """the time of the first sample or step that failed (timed motions; nan: none)"""


FOURTHS = np.array([0.25, 0.5, 0.75])
"""where a step that is not certified is split for the next refinement"""


def _breaches(values: list[tuple[np.ndarray, float]], d: np.ndarray) -> tuple[np.ndarray, ...]:
    """(S,) samples and (S-1,) steps that break a rule: values are (clearance (S,), rule) pairs
    and d (S-1,) each step's displacement bound; a step passes where (c_i + c_j - d) / 2 keeps
    the rule."""
    bad_state = np.zeros(len(d) + 1, bool)
    bad_step = np.zeros(len(d), bool)
    for c, rule in values:
        bad_state |= c < rule
        bad_step |= 0.5 * (c[:-1] + c[1:] - d) < rule
    return bad_state, bad_step


def _own_rules(checker: Checker, ext: np.ndarray, inn: np.ndarray, k: int) -> list[tuple]:
    """Crane k's clearance rule and every pair's separation rule, as ``_breaches`` takes them."""
    clr, sep = checker.rules
    return [(ext[:, k], clr)] + [(inn[:, p], sep) for p in range(inn.shape[1])]


def _refined_times(t: np.ndarray, bad_step: np.ndarray) -> np.ndarray:
    """The sample times with every failing step split into four."""
    failing = np.flatnonzero(bad_step)
    return np.unique(np.r_[t, (t[failing, None] + np.diff(t)[failing, None] * FOURTHS).ravel()])


def certify_path(
    checker: Checker, k: int, path: np.ndarray, delta: float = DELTA, refine: int = 2
) -> Certificate:
    """Certify crane k's straight-segment path (k, 3) against the checker's scene."""
    loaded = bool(checker.loaded[k])
    r = reach_radius(checker.scene, k, loaded)
    from liftpath.plan.timing import unwrap_path

    q, seg = densify(unwrap_path(path), r, delta)
    total = 0
    for level in range(refine + 1):
        ext, inn = checker.query_moving(k, q)
        total += len(q)
        d = displacement(r, np.diff(q, axis=0))
        if loaded:
            d = d + corridor_risk(checker.scene, k, q)
        bad_state, bad_step = _breaches(_own_rules(checker, ext, inn, k), d)
        min_ext = float(ext[:, k].min())
        min_int = float(inn.min()) if inn.size else FAR
        if bad_state.any():
            i = int(np.argmax(bad_state))
            where = int(seg[min(i, len(seg) - 1)] if i == 0 else seg[i - 1])
            return Certificate(False, min_ext, min_int, total, "a sample breaks a rule", where)
        if not bad_step.any():
            return Certificate(True, min_ext, min_int, total)
        if level == refine:
            where = int(seg[np.argmax(bad_step)])
            return Certificate(False, min_ext, min_int, total, "motion not certified", where)
        # refine the steps that failed: split each into 4
        pieces, new_seg = [q[:1]], []
        for i in range(len(q) - 1):
            n = 4 if bad_step[i] else 1
            s = np.linspace(0, 1, n + 1)[1:, None]
            pieces.append(q[i] + s * (q[i + 1] - q[i]))
            new_seg += [seg[i]] * n
        q, seg = np.concatenate(pieces), np.asarray(new_seg, int)
    raise AssertionError("unreachable")


def certify_segments(
    checker: Checker, k: int, starts: np.ndarray, ends: np.ndarray, delta: float = DELTA
) -> np.ndarray:
    """(m,) which straight motions starts[i] -> ends[i] (m, 3) of crane k are certified, all of
    them in one batched query per refinement level; the same test as ``certify_path``."""
    from liftpath.plan.timing import unwrap_path

    loaded = bool(checker.loaded[k])
    r = reach_radius(checker.scene, k, loaded)
    pieces = [
        densify(unwrap_path(np.stack([a, b])), r, delta)[0]
        for a, b in zip(starts, ends, strict=True)
    ]
    owner = np.repeat(np.arange(len(pieces)), [len(p) for p in pieces])
    q = np.concatenate(pieces)
    ok = np.ones(len(pieces), bool)
    for level in range(3):
        ext, inn = checker.query_moving(k, q)
        d = displacement(r, np.diff(q, axis=0))
        if loaded:
            d = d + corridor_risk(checker.scene, k, q)
        bad_state, bad_step = _breaches(_own_rules(checker, ext, inn, k), d)
        bad_step &= owner[:-1] == owner[1:]
        ok[owner[bad_state]] = False
        unsure = np.zeros(len(pieces), bool)
        unsure[owner[:-1][bad_step]] = True
        unsure &= ok
        if not unsure.any():
            return ok
        if level == 2:
            return ok & ~unsure
        # refine the unsure motions' failing steps (split each into 4), drop the settled ones
        keep = unsure[owner]
        split = bad_step & keep[:-1]
        extra = q[:-1][split, None] + np.diff(q, axis=0)[split, None] * FOURTHS[:, None]
        at = np.r_[np.flatnonzero(keep), (np.flatnonzero(split)[:, None] + FOURTHS).ravel()]
        order = np.argsort(at, kind="stable")
        owner = np.r_[owner[keep], np.repeat(owner[:-1][split], 3)][order]
        q = np.concatenate([q[keep], extra.reshape(-1, 3)])[order]
    raise AssertionError("unreachable")


# TIMED MOTIONS: AS THE CRANE PERFORMS THEM


def travel_bound(
    r: float, dt: np.ndarray, v0: np.ndarray, v1: np.ndarray, v_max: np.ndarray, a_max: np.ndarray
) -> np.ndarray:
    """(S-1,) bound on the displacement of any point of a crane in steps of dt (S-1,) that start
    and end at speeds v0, v1 (S-1, 3): per axis, a speed that changes at most at the axis's
    acceleration limit covers at most dt (|v0| + |v1|) / 2 + a dt² / 4, and never more than its
    top speed times dt; the slew weighted by R."""
    a, top = np.asarray(a_max, float), np.asarray(v_max, float)
    dt = dt[:, None]
    axis = np.minimum(dt * 0.5 * (np.abs(v0) + np.abs(v1)) + a * dt * dt / 4, top * dt)
    return r * axis[:, 0] + axis[:, 1] + axis[:, 2]


def certify_motion(
    checker: Checker,
    k: int,
    motion: object,
    exempt: tuple[tuple[float, float], ...] = (),
    delta: float = DELTA,
    refine: int = 2,
) -> Certificate:
    """Certify crane k's timed motion (``duration``, ``sample(t) -> (q, v)``, ``v_max``,
    ``a_max``) as it is performed, against the checker's scene.

    Samples are placed in time so that no step's displacement bound (``travel_bound``) exceeds
    ``delta`` at top speed, and refined where the bound is not enough, exactly as for straight
    paths: a corner cut into an obstacle between two samples is found whatever shape the motion
    takes. ``exempt`` intervals of time (a vertical approach, certified by its swept boxes) are
    not checked: a step with both ends in one of them is skipped, and so is a sample inside one
    (its ends too where they are the motion's start or end: the pick-up and set-down points).
    """
    loaded = bool(checker.loaded[k])
    r = reach_radius(checker.scene, k, loaded)
    top = r * motion.v_max[0] + motion.v_max[1] + motion.v_max[2]
    n = max(2, math.ceil(motion.duration * top / delta) + 1)
    edges = [t for span in exempt for t in span]
    t = np.unique(np.r_[np.linspace(0.0, motion.duration, n), edges])
    total = 0
    for level in range(refine + 1):
        q, v = motion.sample(t)
        inside = np.zeros(len(t), bool)
        for t0, t1 in exempt:  # its ends are checked, unless they are the motion's own
            after = (t > t0 + 1e-9) | (t0 <= 1e-9)
            before = (t < t1 - 1e-9) | (t1 >= motion.duration - 1e-9)
            inside |= after & before & (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
        ends_in = np.zeros(len(t) - 1, bool)
        for t0, t1 in exempt:
            within = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
            ends_in |= within[:-1] & within[1:]
        ext, inn = checker.query_moving(k, q)
        total += len(q)
        d = travel_bound(r, np.diff(t), v[:-1], v[1:], motion.v_max, motion.a_max)
        if loaded:
            d = d + corridor_risk(checker.scene, k, q)
        bad_state, bad_step = _breaches(_own_rules(checker, ext, inn, k), d)
        bad_state &= ~inside
        bad_step &= ~ends_in
        checked = ~inside
        min_ext = float(ext[checked, k].min())
        min_int = float(inn[checked].min()) if inn.size else FAR
        if bad_state.any():
            at = float(t[np.argmax(bad_state)])
            return Certificate(False, min_ext, min_int, total, "a sample breaks a rule", -1, at)
        if not bad_step.any():
            return Certificate(True, min_ext, min_int, total)
        if level == refine:
            at = float(t[np.argmax(bad_step)])
            return Certificate(False, min_ext, min_int, total, "motion not certified", -1, at)
        t = _refined_times(t, bad_step)
    raise AssertionError("unreachable")


def certify_joint_motion(
    checker: Checker, idx: tuple[int, ...], motion: object, delta: float = DELTA, refine: int = 2
) -> Certificate:
    """Certify the timed motion of several cranes at once (``motion`` over their 3c axes,
    cranes ``idx`` of the site, the others at the checker's first rest pose): each crane's
    clearance with its own displacement bound, the separation with the sum of both."""
    radius = [reach_radius(checker.scene, k, bool(checker.loaded[k])) for k in idx]
    top = sum(
        r * motion.v_max[3 * c] + motion.v_max[3 * c + 1] + motion.v_max[3 * c + 2]
        for c, r in enumerate(radius)
    )
    n = max(2, math.ceil(motion.duration * top / delta) + 1)
    t = np.linspace(0.0, motion.duration, n)
    clr, sep = checker.rules
    total = 0
    for level in range(refine + 1):
        q, v = motion.sample(t)
        full = np.repeat(checker.rests[:1], len(t), 0)
        full[:, list(idx)] = q.reshape(len(t), len(idx), 3)
        ext, inn = checker.query(full)
        total += len(t)
        checks, steps = [], []
        for c, k in enumerate(idx):
            axes = slice(3 * c, 3 * c + 3)
            limits = motion.v_max[axes], motion.a_max[axes]
            d = travel_bound(radius[c], np.diff(t), v[:-1, axes], v[1:, axes], *limits)
            if checker.loaded[k]:
                d = d + corridor_risk(checker.scene, k, q[:, axes])
            steps.append(d)
            checks.append(_breaches([(ext[:, k], clr)], d))
        if inn.shape[1]:
            checks.append(_breaches([(inn.min(1), sep)], sum(steps)))
        bad_state = np.any([b for b, _ in checks], 0)
        bad_step = np.any([b for _, b in checks], 0)
        min_ext = float(ext[:, list(idx)].min())
        min_int = float(inn.min()) if inn.size else FAR
        if bad_state.any() or (bad_step.any() and level == refine):
            at = float(t[np.argmax(bad_state)] if bad_state.any() else t[np.argmax(bad_step)])
            return Certificate(False, min_ext, min_int, total, "joint motion not certified", -1, at)
        if not bad_step.any():
            return Certificate(True, min_ext, min_int, total)
        t = _refined_times(t, bad_step)
    raise AssertionError("unreachable")


# THE VERTICAL APPROACH: SWEPT BOXES


def _z_union(a: jax.Array, b: jax.Array) -> jax.Array:
    lo = jnp.minimum(a[2] - a[5], b[2] - b[5])
    hi = jnp.maximum(a[2] + a[5], b[2] + b[5])
    return a.at[2].set(0.5 * (lo + hi)).at[5].set(0.5 * (hi - lo))


def _descent(
    arrays: object,
    k: jax.Array,
    q_top: jax.Array,
    q_bottom: jax.Array,
    loaded: jax.Array,
    corridor: jax.Array,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Least distances of crane k's swept rope, hook and turning load (ordinary rule), its load
    swept down the corridor (corridor rule) and of all of them to the other cranes."""
    p = arrays.cranes
    size = arrays.load_size
    yaw_top = q_top[:, 0]
    yaw_bottom = yaw_top.at[k].set(arrays.corridors[k, corridor, 3])
    top = crane_boxes(p, q_top, size, yaw_top)
    bottom = crane_boxes(p, q_bottom, size, yaw_bottom)
    rope = _z_union(top[k, ROPE], bottom[k, ROPE])
    hook = _z_union(top[k, HOOK], bottom[k, HOOK])
    load_down = _z_union(top[k, LOAD].at[6].set(bottom[k, LOAD, 6]), bottom[k, LOAD])
    half_diag = jnp.hypot(size[k, 0], size[k, 1]) / 2
    # above the corridor's top the load hangs along the jib and turns as it enters: a square box
    # of its half-diagonal from that height up to where the descent starts covers every yaw
    crossing = arrays.corridors[k, corridor, 2] + arrays.rules[3]
    turn_top = top[k, LOAD, 2] + top[k, LOAD, 5]
    load_turn = (
        top[k, LOAD]
        .at[2]
        .set(0.5 * (crossing + turn_top))
        .at[5]
        .set(jnp.maximum(0.5 * (turn_top - crossing), top[k, LOAD, 5]))
        .at[3]
        .set(half_diag)
        .at[4]
        .set(half_diag)
    )
    strict = jnp.stack([rope, hook, load_turn])  # the ordinary clearance rule
    use_strict = jnp.array([True, True, False]) | loaded[k]
    obstacles = arrays.obstacles
    d_strict = jnp.minimum(
        box_distance(strict[:, None], obstacles[None]).min(-1),
        box_distance(strict, top[k, MAST]),
    )
    d_hang = jnp.where(use_strict, d_strict, FAR).min()
    d_load = jnp.minimum(
        box_distance(load_down[None], obstacles).min(), box_distance(load_down, top[k, MAST])
    )
    d_load = jnp.where(loaded[k], d_load, FAR)
    moving = jnp.concatenate([strict, load_down[None]], 0)  # (4, 7)
    use = jnp.array([True, True, False, False]) | loaded[k]
    n = q_top.shape[0]
    d = box_distance(moving[None, :, None], top[:, None, :])  # (n, 4, P)
    present = part_mask(loaded) & (jnp.arange(n) != k)[:, None]  # (n, P)
    d = jnp.where(use[None, :, None] & present[:, None, :], d, FAR)
    return d_hang, d_load, d.min()


_descent_jit = jax.jit(_descent)


def certify_descent(
    checker: Checker, k: int, q_top: np.ndarray, q_bottom: np.ndarray, corridor: int
) -> Certificate:
    """Certify crane k's vertical move between q_top and q_bottom (same slew and trolley) over
    its pick (corridor 0) or place (1) point, by swept boxes; the other cranes at rest."""
    if abs(q_top[0] - q_bottom[0]) > 1e-9 or abs(q_top[1] - q_bottom[1]) > 1e-9:
        raise ValueError("certify_descent: a descent moves the hook only")
    found = [
        _descent_jit(
            checker.scene.arrays,
            k,
            jnp.asarray(top, jnp.float32),
            jnp.asarray(bottom, jnp.float32),
            jnp.asarray(checker.loaded),
            corridor,
        )
        for top, bottom in zip(
            checker.full(k, q_top[None]), checker.full(k, q_bottom[None]), strict=True
        )
    ]
    d_hang, d_load, d_int = (min(float(x[i]) for x in found) for i in range(3))
    rules = checker.scene.site.rules
    ok = (
        d_hang >= rules.min_clearance_m - ROUNDING
        and d_load >= rules.corridor_clearance_m - ROUNDING
        and d_int >= rules.min_crane_separation_m - ROUNDING
    )
    reason = (
        ""
        if ok
        else (
            f"approach not clear: rope/hook {d_hang:.2f} m, load {d_load:.2f} m, "
            f"cranes {d_int:.2f} m"
        )
    )
    return Certificate(ok, min(d_hang, d_load), d_int, 1, reason)


# TWO CRANES IN TIME


def certify_timed(
    checker: Checker,
    q: np.ndarray,
    loaded: np.ndarray,
    radius: np.ndarray,
) -> tuple[bool, float, np.ndarray]:
    """The internal clearance rule along a timed motion of every crane: q (T, n, 3) at sample
    times, loaded (T, n), radius (n,) each crane's R. Returns (ok, least internal clearance,
    (T-1,) steps that failed)."""
    _, inn = checker.query(q, loaded)
    dq = np.diff(q, axis=0)
    dq[..., 0] = (dq[..., 0] + np.pi) % (2 * np.pi) - np.pi
    d = sum(displacement(radius[i], dq[:, i]) for i in range(q.shape[1]))
    for i in range(q.shape[1]):
        if loaded[:, i].any():
            carried = loaded[:-1, i] | loaded[1:, i]
            d = d + np.where(carried, corridor_risk(checker.scene, i, q[:, i]), 0.0)
    sep = checker.rules[1]
    c = inn.min(1)
    bad = (0.5 * (c[:-1] + c[1:] - d) < sep) | (c[:-1] < sep) | (c[1:] < sep)
    return not bad.any(), float(c.min()), bad
