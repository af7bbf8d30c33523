"""The sweep tables are exact below their cap: the same clearances as the full scene query."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from liftpath.scene import Scene, clearance
from liftpath.site.model import Obstacle
from liftpath.sweep import INTERNAL_CAP, capped_clearance, sweep_plan, sweep_tables

CAP = 5.0


def random_configurations(site, n, seed):
    rng = np.random.default_rng(seed)
    lo = np.array([[-np.pi, c.trolley_range[0], c.hook_range[0]] for c in site.cranes])
    hi = np.array([[np.pi, c.trolley_range[1], c.hook_range[1]] for c in site.cranes])
    return rng.uniform(lo, hi, (n, len(site.cranes), 3)).astype(np.float32), rng.random(
        (n, 2)
    ) < 0.6


def compare(site, resting, resting_here, n=4000, seed=0, installed=None):
    """Capped query on the tables vs the full query on a site holding the resting modules (and
    the ``installed`` ones, obstacles for every crane)."""
    scene = Scene.from_site(site)
    a = scene.arrays
    installed = jnp.zeros((0, 7)) if installed is None else installed
    tables = sweep_tables(site.cranes, site.obstacles, (8.0, 3.6, 3.0), cap=CAP)
    boxes = np.concatenate([np.asarray(resting), np.asarray(installed)])
    plan = sweep_plan(site.cranes, (8.0, 3.6, 3.0), boxes, cap=CAP)
    here = np.concatenate([resting_here, np.ones(len(installed), bool)])
    extra = [
        Obstacle(id=f"R{k}", kind="module", center=tuple(map(float, b[:3])),
                 size=tuple(map(float, 2 * b[3:6])), yaw=float(b[6]))
        for k, b in enumerate(boxes) if here[k]
    ]  # fmt: skip
    full_site = dataclasses.replace(site, obstacles=site.obstacles + tuple(extra))
    full = Scene.from_site(full_site).arrays
    q, loaded = random_configurations(site, n, seed)
    present = jnp.ones(2, bool)

    def fast(q, loaded):
        return capped_clearance(tables, plan, a.cranes, a.rules, q, loaded, present, a.load_size,
                                a.corridors, resting, jnp.asarray(resting_here),
                                installed)  # fmt: skip

    got = jax.jit(jax.vmap(fast))(q, loaded)
    want = jax.jit(jax.vmap(clearance, in_axes=(None, 0, 0)))(full, q, loaded)
    return got, want


def test_capped_clearances_equal_the_full_query_below_the_cap(site):
    far = jnp.array([[1e5, 1e5, 1e5, 0.1, 0.1, 0.1, 0.0]] * 2)
    got, want = compare(site, far, np.array([False, False]))
    external = np.minimum(np.asarray(want.external), CAP)
    assert 0.2 < np.mean(external < CAP) < 0.9  # both sides of the cap are exercised
    np.testing.assert_allclose(np.asarray(got.external), external, atol=2e-5)
    internal = np.minimum(np.asarray(want.internal), INTERNAL_CAP)
    assert np.any((internal > CAP) & (internal < INTERNAL_CAP))  # exact beyond the external cap
    np.testing.assert_allclose(np.asarray(got.internal), internal, atol=2e-5)
    np.testing.assert_array_equal(np.asarray(got.external_ok), np.asarray(want.external_ok))
    np.testing.assert_array_equal(np.asarray(got.internal_ok), np.asarray(want.internal_ok))


def test_modules_waiting_on_their_trucks_are_obstacles_like_any_other(site):
    module = site.module("9578")
    x, y, z = module.pick.position
    length, w, h = module.size
    waiting = jnp.array(
        [
            [x, y, z + h / 2, length / 2, w / 2, h / 2, module.pick.yaw],
            [1e5, 1e5, 1e5, 0.1, 0.1, 0.1, 0],
        ]
    )
    got, want = compare(site, waiting, np.array([True, False]), seed=1)
    np.testing.assert_allclose(
        np.asarray(got.external), np.minimum(np.asarray(want.external), CAP), atol=2e-5
    )


def test_modules_installed_beside_a_place_are_obstacles_for_every_crane(site):
    set_down = [site.module(m) for m in ("M07-N00", "M07-S17")]  # one in each crane's reach
    installed = jnp.array(
        [[*m.place.position[:2], m.place.position[2] + m.size[2] / 2,
          *(s / 2 for s in m.size), m.place.yaw] for m in set_down]
    )  # fmt: skip
    far = jnp.array([[1e5, 1e5, 1e5, 0.1, 0.1, 0.1, 0.0]] * 2)
    got, want = compare(site, far, np.array([False, False]), seed=3, installed=installed)
    external = np.minimum(np.asarray(want.external), CAP)
    np.testing.assert_allclose(np.asarray(got.external), external, atol=2e-5)
    np.testing.assert_array_equal(np.asarray(got.external_ok), np.asarray(want.external_ok))
    alone, _ = compare(site, far, np.array([False, False]), seed=3)
    assert np.any(np.asarray(got.external) < np.asarray(alone.external) - 0.1)  # they count


def test_the_nearest_obstacle_id_points_at_an_obstacle_that_close(site):
    far = jnp.array([[1e5, 1e5, 1e5, 0.1, 0.1, 0.1, 0.0]] * 2)
    got, want = compare(site, far, np.array([False, False]), n=500, seed=2)
    near = np.asarray(got.external) < CAP
    ids = np.asarray(got.external_id)[near]
    assert np.all((ids >= 0) | (ids == -1))
    want_ids = np.asarray(want.external_obstacle)[near]
    np.testing.assert_array_equal(ids, np.where(want_ids < 0, -1, want_ids))


def test_upper_parts_too_high_for_anything_get_an_empty_list(site):
    tables = sweep_tables(site.cranes, site.obstacles, (8.0, 3.6, 3.0), cap=CAP)
    assert tables.upper.shape[-1] == 0  # the jibs clear the core by more than the cap
    assert tables.load.shape[-1] <= 24 and tables.hook.shape[-1] <= tables.load.shape[-1]


def test_the_plan_skips_crane_pairs_that_can_never_meet(site):
    plan = sweep_plan(site.cranes, (8.0, 3.6, 3.0), np.zeros((1, 7)), cap=CAP, internal_cap=CAP)
    pairs = {(a, b) for _, _, a, b in plan.internal_pairs}
    assert (0, 0) not in pairs  # the masts stand 48 m apart
    assert (6, 1) not in pairs  # TC1's load hangs below TC2's jib by more than the cap
    assert (1, 6) in pairs  # TC2's load can pass under TC1's jib
    assert not plan.upper_meets_modules
    wider = sweep_plan(site.cranes, (8.0, 3.6, 3.0), np.zeros((1, 7)), cap=CAP)
    assert set(plan.internal_pairs) < set(wider.internal_pairs)  # the internal cap is its own


@pytest.mark.parametrize("cap", [2.0, 5.0])
def test_a_larger_cap_keeps_more_obstacles(site, cap):
    small = sweep_tables(site.cranes, site.obstacles, (8.0, 3.6, 3.0), cap=2.0)
    large = sweep_tables(site.cranes, site.obstacles, (8.0, 3.6, 3.0), cap=cap)
    assert large.load.shape[-1] >= small.load.shape[-1]


def test_sites_a_few_obstacles_apart_get_tables_of_one_shape(site):
    from liftpath.scene import module_obstacle

    shapes = set()
    for k in range(3):  # a storey's lifts, each beside one more set module
        placed = tuple(module_obstacle(site, m.id, "place") for m in site.modules[:k])
        more = dataclasses.replace(site, obstacles=site.obstacles + placed)
        tables = sweep_tables(more.cranes, more.obstacles, (8.0, 3.6, 3.0), cap=CAP)
        shapes.add(tables.obstacles.shape)
        assert tables.obstacles.shape[1] > len(more.obstacles)  # the far-away padding row
    assert len(shapes) == 1
