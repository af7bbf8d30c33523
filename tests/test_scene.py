"""Crane parts as boxes and the scene query: clearances, names, verdicts and the exemption."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from liftpath.crane.parts import HOOK, JIB, LOAD, MAST, PART_NAMES, crane_boxes
from liftpath.scene import clearance, clearance_report
from liftpath.site.reach import forward_kinematics, hook_point_for, inverse_kinematics


def start(site):
    return np.array([c.start for c in site.cranes])


def test_the_hook_block_bottom_is_the_hook_point_and_the_load_hangs_below_along_the_jib(
    site, scene
):
    q = np.array([[0.7, 25.0, 12.0], [2.0, 30.0, 20.0]], np.float32)
    boxes = np.asarray(crane_boxes(scene.arrays.cranes, jnp.asarray(q), scene.arrays.load_size))
    for k, crane in enumerate(site.cranes):
        hook = forward_kinematics(crane, q[k])
        np.testing.assert_allclose(boxes[k, HOOK, 2] - boxes[k, HOOK, 5], hook[2], atol=1e-4)
        load = boxes[k, LOAD]
        top = load[2] + load[5]
        np.testing.assert_allclose(top, hook[2] - crane.geometry.rigging_height, atol=1e-4)
        assert load[6] == pytest.approx(q[k, 0])
        assert load[3] == pytest.approx(4.0)  # half of the 8 m long axis, along the jib
        jib = boxes[k, JIB]
        tip = jib[:2] + jib[3] * np.array([np.cos(jib[6]), np.sin(jib[6])])
        np.testing.assert_allclose(np.hypot(*(tip - crane.base)), crane.jib_length, rtol=1e-5)
        assert boxes[k, MAST, 5] * 2 == pytest.approx(crane.jib_height)


def test_the_start_configuration_of_the_case_study_passes_every_rule(site, scene):
    report = clearance_report(scene, start(site))
    assert report["verdict"] == "pass"
    assert all(c["external_clearance_m"] > 0.6 for c in report["cranes"])
    assert report["internal"][0]["clearance_m"] > 2.0


def test_a_load_driven_into_the_core_is_a_violation_named_after_the_core(site, scene):
    crane = site.cranes[0]
    q = start(site)
    q[0] = inverse_kinematics(crane, (0.0, 0.0, 25.0))  # load 5 m below the hook, inside the core
    report = clearance_report(scene, q, np.array([True, False]))
    c = report["cranes"][0]
    assert c["nearest_obstacle"] == "CORE" and c["closest_part"] == "load"
    assert c["external_clearance_m"] < 0 and not c["external_ok"]
    assert report["verdict"] == "fail"


def test_a_load_swung_into_its_own_mast_is_caught_as_the_mast(site, scene):
    crane = site.cranes[0]
    q = start(site)
    q[0] = (q[0, 0], 2.5, 20.0)  # trolley at its inner stop: the 8 m load reaches past the mast
    report = clearance_report(scene, q, np.array([True, False]))
    assert report["cranes"][0]["nearest_obstacle"] == "TC1.mast"
    assert report["cranes"][0]["external_clearance_m"] < 0
    assert crane.id == "TC1"


def test_the_upper_cranes_rope_under_the_lower_jib_breaks_the_separation_rule(site, scene):
    tc1, tc2 = site.cranes
    q = start(site)
    q[0] = (np.arctan2(10.0 - tc1.base[1], 0.0 - tc1.base[0]), 20.0, 5.0)
    # TC2's hook hangs right below TC1's jib axis, 10 m under it
    on_jib = np.array(tc1.base) + 30.0 * np.array([np.cos(q[0, 0]), np.sin(q[0, 0])])
    q[1] = inverse_kinematics(tc2, (*on_jib, tc1.jib_height - 10.0))
    report = clearance_report(scene, q)
    pair = report["internal"][0]
    assert pair["clearance_m"] < 0.5 and not pair["ok"]
    assert pair["parts"] == ["jib", "rope"]


def test_setting_a_module_down_between_its_neighbours_is_exempt_only_inside_the_corridor(
    site, scene
):
    module = site.module("9578")
    crane = site.crane(module.crane)
    place = hook_point_for(crane, module, module.place)
    q = start(site)
    loaded = np.array([True, False])

    q[0] = inverse_kinematics(
        crane, place + np.array([0, 0, 0.02])
    )  # 2 cm above its bed, neighbours 5 cm off
    exempt = clearance_report(scene, q, loaded)["cranes"][0]
    assert 0 <= exempt["external_clearance_m"] < 0.6 and exempt["external_ok"]

    q[0] = inverse_kinematics(
        crane, place + np.array([0, 0, -0.15])
    )  # pushed 5 cm into the storey below (10 cm pads)
    assert not clearance_report(scene, q, loaded)["cranes"][0]["external_ok"]

    q[0] = inverse_kinematics(
        crane, place + np.array([0.0, 1.2, 3.2])
    )  # beside the corridor, just above
    beside = clearance_report(scene, q, loaded)["cranes"][0]
    assert 0 <= beside["external_clearance_m"] < 0.6 and not beside["external_ok"]


def test_the_query_vmaps_over_a_batch_of_configurations(site, scene):
    rng = np.random.default_rng(0)
    lo = np.array([[-np.pi, 3.0, 4.0]] * 2)
    hi = np.array([[np.pi, 40.0, 30.0]] * 2)
    q = rng.uniform(lo, hi, (32, 2, 3)).astype(np.float32)
    loaded = rng.random((32, 2)) < 0.5
    batched = jax.jit(jax.vmap(clearance, in_axes=(None, 0, 0)))(scene.arrays, q, loaded)
    for b in (0, 7, 31):
        one = scene.query(q[b], loaded[b])
        np.testing.assert_allclose(
            np.asarray(batched.external[b]), np.asarray(one.external), atol=1e-5
        )
        np.testing.assert_allclose(
            np.asarray(batched.internal[b]), np.asarray(one.internal), atol=1e-5
        )


def test_part_names_cover_every_part():
    assert PART_NAMES == ("mast", "jib", "counter_jib", "trolley", "rope", "hook", "load")
