"""Random sites: valid, varied, reproducible, and liftable."""

import jax
import jax.numpy as jnp
import numpy as np

import liftpath.env as lenv
from liftpath.env.core import initial_state
from liftpath.env.sites import random_site, random_sites
from liftpath.operator.scripted import scripted_action
from liftpath.site import site_to_dict, validate_site


def test_random_sites_are_valid_and_reproducible():
    sites = random_sites(5, seed=3)
    for site in sites:
        validate_site(site)
        assert len(site.current_lifts) == 2
    assert site_to_dict(random_site(3000)) == site_to_dict(sites[0])


def test_random_sites_vary_storey_footprint_and_crane_layout():
    sites = random_sites(8, seed=1)
    storeys = {s.modules[0].storey for s in sites}
    bases = np.array([s.cranes[0].base for s in sites])
    heights = {round(s.cranes[1].jib_height - s.cranes[0].jib_height, 2) for s in sites}
    footprints = {len([o for o in s.obstacles if o.kind == "module"]) for s in sites}
    assert len(storeys) > 2 and len(heights) > 2 and len(footprints) > 2
    assert np.ptp(bases[:, 0]) > 5 and np.ptp(bases[:, 1]) > 5


def test_the_scripted_operator_sets_both_modules_of_a_random_site_down():
    env, params = lenv.make(site=random_site(1), stage="c1", tasks="casestudy")
    step, act = jax.jit(env.step_no_reset), jax.jit(scripted_action)
    for task in range(2):
        state = initial_state(params, jnp.int32(task))
        for _ in range(800):
            _, state, _, term, trunc, info = step(state, act(params, state), params)
            if term or trunc:
                break
        assert bool(info["success"]) and not bool(info["collision"])
