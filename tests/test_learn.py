"""PPO, the curriculum runner, checkpoints and evaluation."""

import dataclasses
import json

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import liftpath.env as lenv
from conftest import run_cli
from liftpath.crane.motion import axis_time, corridor_bound_time, lower_bound_time, move_time
from liftpath.env.core import make_env
from liftpath.env.observe import OBS_SIZE
from liftpath.env.tasks import random_lift_tasks
from liftpath.errors import LiftpathError
from liftpath.learn.config import config_from_dict, load_config
from liftpath.learn.evaluate import run_episodes, scripted_policy, summarise
from liftpath.learn.plots import learning_curve
from liftpath.learn.ppo import PPO, PPOConfig
from liftpath.learn.replay import init_replay, replayed_lately
from liftpath.learn.replay import step_replay as replay_step
from liftpath.learn.runner import Curriculum
from liftpath.learn.tensorboard import SummaryWriter, read_scalars
from liftpath.operator import rules as operator
from liftpath.operator.scripted import scripted_action
from liftpath.policy import checkpoint

TINY = PPOConfig(
    num_envs=16,
    num_steps=16,
    num_minibatches=2,
    update_epochs=1,
    hidden=(16, 16),
    residual=True,  # the residual baseline's settings, which these tests were sized for
    share_params=False,
    normalize_reward=True,
    init_log_std=-1.6,
    min_log_std=-5.0,
)
TINY_RUN = {
    "n_tasks": 8,
    "eval_episodes": 8,
    "max_steps": 80,
    "updates_per_chunk": 2,
    "eval_every_steps": 1,
    "checkpoint_every": 1,
    "ppo": {
        "num_envs": 8,
        "num_steps": 8,
        "num_minibatches": 2,
        "update_epochs": 1,
        "hidden": [8, 8],
    },
    "stages": {"c1": {"success": 1.01, "max_env_steps": 320}},
}


@pytest.fixture(scope="module")
def c1():
    return lenv.make(stage="c1", n_tasks=16, seed=3, max_steps=80)


def test_the_update_step_is_traced_once(c1):
    env, params = c1
    ppo = PPO(TINY, env)

    @jax.jit
    @chex.assert_max_traces(n=1)
    def update(ts, p):
        return ppo.update(ts, p)

    ts = ppo.init(jax.random.PRNGKey(0), params)
    for _ in range(3):
        ts, metrics = update(ts, params)
    assert int(ts.update) == 3
    assert all(np.isfinite(np.asarray(v)).all() for v in metrics.values())


@pytest.mark.parametrize("n_nets", [1, 2])
def test_observation_statistics_merged_batch_by_batch_are_those_of_every_observed_row(n_nets):
    from liftpath.policy import networks as nn

    rng = np.random.default_rng(0)
    obs = rng.normal(3.0, 2.0, (3, 16, 8, 2, 5)).astype(np.float32)  # batches, steps, envs, cranes
    obs[..., 1, :] += 10.0  # the second crane's rows far from the first's
    mask = rng.random((3, 16, 8, 2)) < 0.7
    stats = nn.init_stats(n_nets, 5)
    for x, m in zip(obs, mask, strict=True):
        stats = nn.update_stats(stats, jnp.asarray(x), jnp.asarray(m))
    rows, seen = obs.reshape(-1, n_nets, 5), mask.reshape(-1, n_nets)  # one network: both cranes'
    for k in range(n_nets):
        mine = rows[seen[:, k], k]
        np.testing.assert_allclose(stats["mean"][k], mine.mean(0), rtol=1e-4)
        np.testing.assert_allclose(stats["var"][k], mine.var(0), rtol=1e-3)
        np.testing.assert_allclose(stats["count"][k], len(mine), rtol=1e-6)


def test_a_stage_takes_the_other_cranes_statistics_from_its_own_observations(c1):
    from liftpath.env.observe import OTHER_FROM, OTHER_TO
    from liftpath.policy import networks as nn

    config = dataclasses.replace(TINY, residual=False)
    env, params = c1
    ts = PPO(config, env).init(jax.random.PRNGKey(0), params)
    for _ in range(2):
        ts, _ = PPO(config, env).update(ts, params)
    env2, params2 = lenv.make(stage="c2", n_tasks=16, seed=3, max_steps=80)
    ppo2 = PPO(config, env2)
    ts2 = ppo2.init(jax.random.PRNGKey(1), params2, carry=(ts.nets, ts.stats))
    kept, adopted = ts.stats, ts2.stats
    zero = (np.asarray(kept["var"]) == 0) & (np.asarray(kept["mean"]) == 0)
    assert zero[:, OTHER_FROM:OTHER_TO].all()  # C1 sees the other crane's entries at zero only
    for k in ("mean", "var"):  # the rest as C1 left them
        np.testing.assert_array_equal(np.asarray(adopted[k])[~zero], np.asarray(kept[k])[~zero])
    present = np.asarray(adopted["mean"])[:, OTHER_FROM]
    np.testing.assert_allclose(present, 1.0, rtol=1e-4)  # the other crane is always there ...
    assert np.all(np.asarray(adopted["var"])[:, OTHER_FROM] <= nn.VAR_FLOOR)  # ... a constant
    parked = np.asarray(adopted["var"])[:, OTHER_FROM + 1 : OTHER_FROM + 4]  # its slew, trolley
    assert np.all(parked > 1e-3)  # their scales: C2's own, not shrunk by C1's count
    obs, lifting = ts2.obs, np.asarray(ppo2._mask(ts2.env_state))  # the first C2 steps:
    np.testing.assert_allclose(  # the lifting cranes act as they would have with C1's statistics
        np.asarray(nn.deterministic_action(ts2.nets, adopted, obs))[lifting],
        np.asarray(nn.deterministic_action(ts2.nets, kept, obs))[lifting],
        atol=1e-6,
    )


def test_the_bound_penalty_brings_saturated_action_means_back_to_the_drives_range(c1):
    from liftpath.policy import networks as nn

    env, params = c1
    beyond = {}
    for coef in (0.0, 1.0):
        config = dataclasses.replace(TINY, residual=False, bound_coef=coef, lr=0.05)
        ppo = PPO(config, env)
        ts = ppo.init(jax.random.PRNGKey(0), params)
        (w, b), *rest = ts.nets["actor"][::-1]  # the last layer: every mean at +4
        ts = ts.replace(nets=ts.nets | {"actor": [*rest[::-1], (w, b + 4.0)]})
        update = jax.jit(ppo.update)
        for _ in range(40):  # 80 Adam steps of about lr each
            ts, _ = update(ts, params)
        mean, _, _ = nn.apply(ts.nets, ts.stats, ts.obs)
        beyond[coef] = float(np.mean(np.asarray(mean)))
    assert beyond[1.0] < 1.5 < 3.0 < beyond[0.0]  # without it the means stay saturated


def test_the_noise_floor_falls_linearly_between_its_two_step_counts(c1):
    env, _ = c1
    cfg = dataclasses.replace(
        TINY, min_log_std=-1.0, min_log_std_final=-3.0, floor_falls_from=2560, floor_falls_to=5120
    )
    ppo = PPO(cfg, env)  # 256 env steps an update
    floors = [float(ppo._floor(jnp.int32(u))) for u in (0, 10, 15, 20, 40)]
    assert floors == pytest.approx([-1.0, -1.0, -2.0, -3.0, -3.0])
    assert float(PPO(TINY, env)._floor(jnp.int32(40))) == TINY.min_log_std


def test_exploration_noise_keeps_its_spread_and_lasts_as_long_as_asked(c1):
    env, params = c1
    rho = 0.9
    ppo = PPO(dataclasses.replace(TINY, num_envs=64, num_steps=32, noise_correlation=rho), env)
    ts = ppo.init(jax.random.PRNGKey(0), params)
    after, traj = jax.jit(ppo._rollout, static_argnums=3)(ts, params, jnp.float32(0.0), False)
    mean, log_std, _ = ppo._apply(ts.nets, ts.stats, traj["obs"], ppo._floor(ts.update))
    noise = np.asarray((traj["action"] - mean) / jnp.exp(log_std))  # (steps, envs, cranes, 3)
    assert noise.var() == pytest.approx(1.0, abs=0.15)
    lag_one = np.corrcoef(noise[1:].ravel(), noise[:-1].ravel())[0, 1]
    assert lag_one == pytest.approx(rho, abs=0.05)  # independent noise (standard PPO) gives 0
    np.testing.assert_allclose(np.asarray(after.noise), noise[-1], atol=1e-4)  # goes on from it


def test_a_noise_correlation_out_of_range_is_refused(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("ppo: {noise_correlation: 1.0}\n")
    with pytest.raises(LiftpathError, match=r"c1: ppo\.noise_correlation: must be in"):
        load_config(path)


@pytest.mark.parametrize("num_envs", [16, 12])  # 12: environments that do not split in 4 groups
def test_minibatches_split_the_rollout_into_equal_parts_with_every_step_in_each(c1, num_envs):
    env, _ = c1
    cfg = dataclasses.replace(TINY, num_envs=num_envs, num_steps=6, num_minibatches=4)
    ppo = PPO(cfg, env)
    first, second = (np.asarray(ppo._minibatch_rows(jax.random.PRNGKey(k))) for k in (0, 1))
    assert first.shape == (4, ppo.rows // 4)
    assert sorted(first.ravel()) == list(range(ppo.rows))
    assert not np.array_equal(first, second)
    if num_envs % 4 == 0:
        steps = first // num_envs
        assert all(sorted(row) == sorted(np.repeat(np.arange(6), num_envs // 4)) for row in steps)


def test_a_data_parallel_update_computes_what_one_device_computes():
    """Two devices, each with half the environments of a rollout, reach the networks, losses
    and statistics one device reaches with all of them (the batch as one minibatch)."""
    from functools import partial

    from jax.sharding import Mesh
    from jax.sharding import PartitionSpec as P

    from liftpath.learn.lanes import stage_lanes
    from liftpath.learn.ppo import AXIS

    assert jax.local_device_count() >= 2, "conftest asks for two CPU devices"
    lanes, params = stage_lanes(None, "c3", 16, 0, max_steps=80)
    cfg = dataclasses.replace(TINY, num_envs=16, num_minibatches=1, normalize_reward=True)
    one, two = PPO(cfg, lanes), PPO(cfg, lanes, devices=2)
    ts = one.init(jax.random.PRNGKey(0), params)
    for _ in range(3):  # episodes end, the statistics move
        ts, _ = one.update(ts, params)
    _, traj = one._rollout(ts, params, jnp.float32(0.0), teacher=False)
    discounted = traj["value"] + 3.0  # any returns (steps, environments, cranes) to merge

    def step(ppo, ts, traj, discounted):
        adv, ret = ppo._gae(ts, traj)
        batch = {k: traj[k] for k in ("obs", "action", "logp", "mask")} | {"adv": adv, "ret": ret}
        loss = partial(ppo._ppo_loss, floor=ppo._floor(ts.update))
        ts, aux = ppo._epochs(ts, batch, loss, ppo.tx)
        stats = ppo._return_stats(ts.ret_stats, discounted, traj["mask"])
        return ts.replace(ret_stats=stats), aux | ppo._episode_metrics(traj)

    envs = P(None, AXIS)  # (steps, environments, ...)
    spread = jax.shard_map(
        partial(step, two),
        mesh=Mesh(np.array(jax.devices()[:2]), (AXIS,)),
        in_specs=(two._specs(ts), envs, envs),
        out_specs=(two._specs(ts), P()),
        check_vma=False,
    )
    a = jax.jit(partial(step, one))(ts, traj, discounted)
    b = jax.jit(spread)(ts, traj, discounted)
    leaves = zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True)
    for x, y in leaves:
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=2e-4, atol=1e-6)
    assert not np.allclose(ts.nets["actor"][0][0], a[0].nets["actor"][0][0])  # it learned


def test_the_residual_prior_acts_as_the_scripted_operator(c1):
    env, params = c1
    prior = operator.prior_constants(params.cranes)
    keys = jax.random.split(jax.random.PRNGKey(1), 64)
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)

    def walk(carry, key):
        obs, state = carry
        action = jax.random.uniform(key, (64, 2, 3), minval=-1, maxval=1)
        obs, state, *_ = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
            jax.random.split(key, 64), state, action, params
        )
        return (obs, state), (obs, state)

    _, (obs, states) = jax.lax.scan(walk, (obs, state), jax.random.split(keys[0], 20))
    flat = jax.tree_util.tree_map(lambda x: x.reshape(-1, *x.shape[2:]), states)
    expected = jax.jit(jax.vmap(scripted_action, in_axes=(None, 0)))(params, flat)
    active = np.asarray(
        jax.vmap(lambda r: lenv.types.unpack_task(r, 2).active)(flat.task_row)
    ) & ~np.asarray(flat.done)
    each_crane = jax.vmap(operator.scripted_prior, in_axes=(0, 0))
    got = jax.jit(jax.vmap(each_crane, in_axes=(None, 0)))(prior, obs.reshape(-1, 2, obs.shape[-1]))
    # in the final approach the prior's speed is proportional to the error (FINAL_GAIN), the
    # scripted operator's the square root of it: they agree wherever an axis is not on its last
    # few centimetres (actions of at least 0.4)
    compared = active[..., None] & (np.abs(np.asarray(expected)) >= 0.4)
    assert compared.sum() > 1000
    np.testing.assert_allclose(np.asarray(got)[compared], np.asarray(expected)[compared], atol=2e-3)


def test_a_short_training_on_a_reaching_task_improves_the_return(site):
    tasks = random_lift_tasks(site, "c1", 8, seed=5)
    offset = jnp.array([0.12, 2.0, -3.0])
    start = jnp.where(tasks.active[..., None], tasks.pick_q + offset, tasks.start_q)
    env, params = make_env(site, tasks.replace(start_q=start), max_steps=40)
    config = dataclasses.replace(
        TINY, num_envs=32, num_steps=40, hidden=(32, 32), residual=False, lr=3e-3, init_log_std=-0.5
    )
    ppo = PPO(config, env)
    updates = jax.jit(lambda ts: ppo.updates(ts, params, 40))
    ts = ppo.init(jax.random.PRNGKey(0), params)
    ts, first = updates(ts)
    ts, later = updates(ts)
    before = np.mean(np.asarray(first["return"])[:5])
    after = np.mean(np.asarray(later["return"])[-5:])
    assert after > before + 200, (before, after)


def test_a_policy_of_the_earlier_observation_layout_loads_and_acts_as_it_did(tmp_path):
    from liftpath.policy import networks as nn
    from liftpath.policy.io import load_policy
    from liftpath.policy.onnx import sample_observations

    config = dataclasses.replace(TINY, residual=False)
    nets = nn.init_networks(jax.random.PRNGKey(4), 2, 37, config.hidden, -0.5)
    stats = nn.init_stats(2, 37) | {"mean": jnp.full((2, 37), 0.1), "var": jnp.full((2, 37), 0.2)}
    sidecar = {"format": "liftpath-policy/1", "networks": ["TowerCrane1", "TowerCrane2"]}
    sidecar |= {"obs_size": 37, "hidden": list(config.hidden), "residual": False}
    checkpoint.save(tmp_path / "policy.npz", {"nets": nets, "stats": stats}, sidecar)
    grown, grown_stats, _ = load_policy(tmp_path)
    obs = jnp.asarray(sample_observations(np.random.default_rng(0), 256))[:, None].repeat(2, 1)
    np.testing.assert_allclose(  # the new entries reach it with zero weights
        nn.deterministic_action(grown, grown_stats, obs),
        nn.deterministic_action(nets, stats, obs[..., :37]),
        atol=1e-7,
    )


def test_a_checkpoint_round_trips_bit_exactly(c1, tmp_path):
    env, params = c1
    ppo = PPO(dataclasses.replace(TINY, noise_correlation=0.9), env)  # the noise travels too
    ts, _ = jax.jit(ppo.update)(ppo.init(jax.random.PRNGKey(2), params), params)
    path = checkpoint.save(tmp_path / "c.npz", ts, {"note": "x"}, {"h": np.arange(3.0)})
    meta, arrays = checkpoint.read(path)
    back = checkpoint.restore(path, ppo.init(jax.random.PRNGKey(9), params), arrays)
    assert meta["note"] == "x" and np.array_equal(checkpoint.extras(arrays)["h"], np.arange(3.0))
    for a, b in zip(jax.tree_util.tree_leaves(ts), jax.tree_util.tree_leaves(back), strict=True):
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape
        assert a.tobytes() == b.tobytes()


def test_a_mismatched_checkpoint_is_refused_in_one_line(c1, tmp_path):
    env, params = c1
    ts = PPO(TINY, env).init(jax.random.PRNGKey(0), params)
    path = checkpoint.save(tmp_path / "c.npz", ts, {})
    other = PPO(dataclasses.replace(TINY, hidden=(8, 8)), env).init(jax.random.PRNGKey(0), params)
    with pytest.raises(LiftpathError, match="does not match this run"):
        checkpoint.restore(path, other, checkpoint.read(path)[1])


def _final_arrays(folder):
    _, arrays = checkpoint.read(folder / "policy" / "policy.npz")
    return arrays


@pytest.mark.slow
def test_a_resumed_run_ends_as_one_left_alone(tmp_path):
    config = config_from_dict(TINY_RUN)
    alone = tmp_path / "alone"
    Curriculum(config, alone, ["c1"]).run()

    class KilledError(Exception):
        pass

    seen = []

    def kill_after_two(event):
        seen.append(event)
        if len(seen) == 3:
            raise KilledError

    killed = tmp_path / "killed"
    with pytest.raises(KilledError):
        Curriculum(config, killed, ["c1"], report=kill_after_two).run()
    assert not (killed / "c1" / "summary.json").exists()
    Curriculum.resume(killed).run(resume=True)
    a, b = _final_arrays(alone), _final_arrays(killed)
    assert a.keys() == b.keys()
    for k in a:
        if k != "__meta__":
            assert a[k].tobytes() == b[k].tobytes(), k
    sa = json.loads((alone / "c1" / "summary.json").read_text())
    sb = json.loads((killed / "c1" / "summary.json").read_text())
    assert (
        sa["held_out"] == sb["held_out"] and sa["env_steps"] == sb["env_steps"] == 384
    )  # 3 chunks of 2 x 64
    assert (alone / "c1" / "curve.png").read_bytes()[:4] == b"\x89PNG"
    events = list((alone / "tb").glob("events.out.tfevents.*"))
    tags = {tag for _, tag, _ in read_scalars(events[0])}
    assert "c1/held_out/success" in tags and "c1/steps_per_second" in tags


def test_a_corrupt_checkpoint_exits_2_with_one_line(monkeypatch, capsys, tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"config": TINY_RUN, "stages": ["c1"]}))
    (folder / "checkpoint.npz").write_bytes(b"PK\x03\x04 this is not a zip file")
    code, _, err = run_cli(monkeypatch, capsys, "train", "--resume", str(folder))
    assert code == 2
    assert err.count("\n") == 1 and "checkpoint.npz" in err and "not a readable" in err


def test_a_config_with_an_unknown_field_is_refused(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("ppo:\n  num_env: 3\n")
    with pytest.raises(LiftpathError, match="unknown field 'num_env'"):
        load_config(path)


@pytest.mark.parametrize(
    "field", ["failure_replay: 1.0", "failure_replay: -0.1", "failure_replay_lead: 0"]
)
def test_a_failure_replay_out_of_range_is_refused(tmp_path, field):
    path = tmp_path / "c.yaml"
    path.write_text(f"stages:\n  c2: {{ppo: {{{field}}}}}\n")
    with pytest.raises(LiftpathError, match=f"c2: ppo.{field.split(':')[0]}: must be"):
        load_config(path)


def test_a_collision_replays_the_state_a_few_steps_before_it(c1):
    env, params = c1
    key = jax.random.PRNGKey(0)
    obs, start = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key, 2), params)
    replay = init_replay(start, obs, size=4)
    never = jnp.zeros(2, bool)
    step_replay = jax.jit(replay_step, static_argnames=("lead",))  # one compilation, not eager ops

    def at(t):  # both environments t steps into their episodes, marked in q and obs
        return start.replace(t=jnp.full(2, t, jnp.int32), q=start.q + t), obs + t

    for t in range(1, 8):  # snapshots every 3 steps: the latest at step 6, the one before at 3
        replay, *_ = step_replay(replay, key, *at(t), never, never, rate=1.0, lead=3)
    # environment 0 collides at step 8, its next episode's first state in hand
    hit = jnp.array([True, False])
    replay, state, seen = step_replay(replay, key, start, obs, hit, hit, rate=1.0, lead=3)
    assert int(replay.stored[0]) == 1
    assert int(replay.ring.t[0]) == 3  # 5 steps before the contact, the older snapshot
    assert int(state.t[0]) == 3  # rate 1: the next episode is the rest of that one
    np.testing.assert_allclose(np.asarray(state.q[0]), np.asarray(start.q[0] + 3))
    np.testing.assert_allclose(np.asarray(seen[0]), np.asarray(obs[0] + 3))
    assert int(state.t[1]) == 0  # environment 1 did not end: untouched

    def lately(t):  # taught by the replay teacher at time t
        return np.asarray(replayed_lately(replay, state.replace(t=jnp.array([t, t])), 3)).tolist()

    assert lately(8) == [True, False]  # 5 steps into the replay
    assert lately(9) == [False, False]  # 6: past the stretch in which the contact came

    # a replayed episode that collides at once puts its own start back, not the last episode's
    replay, *_ = step_replay(replay, key, *at(4), hit, hit, rate=0.0, lead=3)
    assert int(replay.stored[0]) == 2 and int(replay.ring.t[1]) == 3


def test_a_replay_teacher_without_failure_replay_is_refused(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("ppo: {replay_teacher: 1.0}\n")
    with pytest.raises(LiftpathError, match="replay_teacher: must be"):
        load_config(path)


def test_the_replay_teacher_pulls_only_replayed_steps_towards_the_operator(c1):
    from liftpath.policy import networks as nn

    env, params = c1
    cfg = dataclasses.replace(TINY, normalize_reward=False, failure_replay=0.5, replay_teacher=1.0)
    ppo = PPO(cfg, env)
    nets = nn.init_networks(jax.random.PRNGKey(0), cfg.n_nets, OBS_SIZE, cfg.hidden, -0.5, None)
    stats = nn.init_stats(cfg.n_nets, OBS_SIZE)
    obs = params.tasks.start_obs  # (16, n, OBS_SIZE) the pool's first observations
    mean, log_std, _ = nn.apply(nets, stats, obs)
    rows = obs.shape[:2]
    zeros = jnp.zeros(rows)
    mb = {  # no advantage and no penalty: only the cloning term moves the actor
        "obs": obs,
        "action": mean,
        "logp": nn.log_prob(mean, log_std, mean),
        "mask": jnp.ones(rows, bool),
        "adv": zeros,
        "ret": zeros,
        "weight": jnp.full(rows[1:], float(rows[0])),
        "teacher": mean + 0.5,  # the operator commands more on every axis
    }

    @jax.jit
    def actor_bias_grad(replayed):
        def loss(nets):
            return ppo._ppo_loss(nets, stats, mb | {"replayed": replayed}, -5.0)[0]

        return jax.grad(loss)(nets)["actor"][-1][1]

    np.testing.assert_array_equal(np.asarray(actor_bias_grad(zeros)), 0.0)
    assert np.all(np.asarray(actor_bias_grad(jnp.ones(rows))) < 0)  # descent raises the means


def test_the_bundled_configs_load():
    from pathlib import Path

    for path in sorted(Path(__file__).parent.parent.glob("configs/*.yaml")):
        load_config(path)


def test_the_default_config_file_is_the_default_and_trains_the_plain_network():
    from pathlib import Path

    configs = Path(__file__).parent.parent / "configs"
    default = load_config(None)
    assert load_config(configs / "default.yaml") == default
    assert (default.reward, default.ppo.residual, default.ppo.share_params) == (
        "shaped",
        False,
        True,
    )
    assert load_config(configs / "residual.yaml").ppo.residual


def test_evaluation_of_the_scripted_operator_matches_a_hand_computation(site):
    env, params = lenv.make(stage="c1", tasks="casestudy")
    episodes = run_episodes(env, params, scripted_policy, params, 2)
    result = summarise(params, episodes)
    step, act = jax.jit(env.step_no_reset), jax.jit(scripted_action)
    times, ratios, corridor_ratios, lifting, slewed, legs = [], [], [], [], [], []
    least, outside = np.inf, np.inf
    for task in range(2):
        state = lenv.core.initial_state(params, task)
        k = int(np.flatnonzero(np.asarray(params.tasks.active[task]))[0])
        slewed.append(0.0)
        lifting.append(k)
        for _ in range(params.max_steps):
            before = state
            _, state, _, term, trunc, info = step(state, act(params, state), params)
            if bool(before.loaded[k]):
                slewed[-1] += abs(np.angle(np.exp(1j * float(state.q[k, 0] - before.q[k, 0]))))
            elif bool(state.loaded[k]):
                picked = float(state.t) * params.dt
            least = min(least, float(info["external_clearance"][k]))
            if not bool(info["in_corridor"][k]):
                outside = min(outside, float(info["external_clearance"][k]))
            if bool(term | trunc):
                break
        assert bool(info["success"])
        t = float(state.t) * params.dt
        crane = site.cranes[k]
        q = [np.asarray(x[task, k]) for x in (params.tasks.start_q, params.tasks.pick_q)]
        place = np.asarray(params.tasks.place_q[task, k])
        bound = lower_bound_time(crane, q[0], q[1], place)
        rules = site.rules
        corridor = corridor_bound_time(
            crane, q[0], q[1], place, rules.corridor_height_m, rules.corridor_radius_m
        )
        times.append(t)
        halves = move_time(crane, q[0], q[1]), move_time(crane, q[1], place)
        legs.append((picked / halves[0], (t - picked) / halves[1]))
        ratios.append(t / bound)
        corridor_ratios.append(t / corridor)
    assert result["success_rate"] == 1.0 and result["collision_rate"] == 0.0
    assert result["mean_lift_time_s"] == pytest.approx(np.mean(times))
    assert result["lift_time_ratio"] == pytest.approx(np.mean(ratios), rel=1e-5)
    assert result["corridor_time_ratio"] == pytest.approx(np.mean(corridor_ratios), rel=1e-5)
    assert 1.0 <= result["corridor_time_ratio"] < result["lift_time_ratio"]
    assert result["pick_leg_ratio"] == pytest.approx(np.mean([x[0] for x in legs]), rel=1e-5)
    assert result["place_leg_ratio"] == pytest.approx(np.mean([x[1] for x in legs]), rel=1e-5)
    assert min(result["pick_leg_ratio"], result["place_leg_ratio"]) > 1.0
    np.testing.assert_allclose(episodes["loaded_slew"][[0, 1], lifting], slewed, rtol=1e-5)
    assert min(slewed) > 0.1 and result["long_way_rate"] == np.mean(np.array(slewed) > np.pi)
    assert result["success_by_crane"] == [1.0, 1.0]  # one case-study lift each
    assert result["min_external_clearance_m"] == pytest.approx(least)
    assert result["min_external_clearance_outside_m"] == pytest.approx(outside)
    assert outside >= 0.6 > least  # the set-down corridor's exemption is used, and only there
    assert result["min_internal_clearance_m"] is None  # C1: the other crane is not on site


def canned_episodes(success):
    """Per-episode figures as ``evaluate.run_episodes`` gives them: episode i on task i, every one
    100 steps long (the module attached at step 40), with the successes given and no collision."""
    n = len(success)
    return {
        "task": np.arange(n),
        "success": np.asarray(success),
        "attached_at": np.full((n, 2), 40),
        "released_at": np.full((n, 2), 100),
        "loaded_slew": np.full((n, 2), 1.0),
        "collision": np.zeros(n, bool),
        **{k: np.ones(n) for k in ("min_external", "min_external_outside")},
        "min_internal": np.full(n, np.inf),
        "interventions": np.zeros(n),
        "length": np.full(n, 100),
    }


def test_success_by_crane_counts_each_crane_over_its_own_lifts(c1):
    _, params = c1
    active = np.asarray(params.tasks.active)
    first = active[:, 0]
    assert first.any() and (~first).any()
    episodes = canned_episodes(~first)  # every lift of TowerCrane2 succeeds, none of TowerCrane1's
    assert summarise(params, episodes)["success_by_crane"] == [0.0, 1.0]
    only_first = {k: v[first] for k, v in episodes.items()}
    assert summarise(params, only_first)["success_by_crane"] == [0.0, None]


def test_a_loaded_slew_of_over_half_a_turn_counts_as_the_long_way_round(c1):
    _, params = c1
    episodes = canned_episodes(np.ones(len(params.tasks.active), bool))
    assert summarise(params, episodes)["long_way_rate"] == 0.0  # one radian each
    episodes["loaded_slew"][:4] = np.pi + 0.01  # the long way round, in the first four lifts
    rate = summarise(params, episodes)["long_way_rate"]
    assert rate == pytest.approx(4 / len(episodes["task"]))
    episodes["success"][:] = False  # failed lifts are not counted
    assert summarise(params, episodes)["long_way_rate"] is None


def test_the_time_optimal_bound_uses_trapezoidal_and_triangular_profiles():
    assert axis_time(10.0, 1.0, 0.5) == pytest.approx(10.0 + 2.0)  # reaches top speed
    assert axis_time(1.0, 1.0, 0.5) == pytest.approx(2.0 * np.sqrt(2.0))  # never does
    assert axis_time(-4.0, 2.0, 1.0) == pytest.approx(4.0)  # at the boundary both agree
    limits = ((0.1, 1.0, 1.0), (0.05, 0.5, 0.5))
    slew = lower_bound_time(limits, (0, 10, 5), (np.pi / 2, 10, 5), (np.pi / 2, 10, 5))
    assert slew == pytest.approx(np.pi / 2 / 0.1 + 0.1 / 0.05)
    wrap = lower_bound_time(limits, (3.0, 10, 5), (-3.0, 10, 5), (-3.0, 10, 5))
    assert wrap == pytest.approx((2 * np.pi - 6.0) / 0.1 + 0.1 / 0.05)  # the short way round


def test_the_tensorboard_writer_writes_readable_scalars(tmp_path):
    writer = SummaryWriter(tmp_path)
    writer.scalars(5, {"a/b": 1.5, "c": -2.0})
    writer.close()
    assert read_scalars(writer.path) == [(5, "a/b", 1.5), (5, "c", -2.0)]


def test_evaluate_json_reports_every_metric_of_the_bundled_policies(monkeypatch, capsys):
    from liftpath.policy.io import bundled_folder

    assert (bundled_folder() / "policy.npz").exists(), "the bundled policies ship with liftpath"
    code, out, _ = run_cli(
        monkeypatch, capsys, "evaluate", "--policy", "bundled", "--stage", "c1",
        "--episodes", "8", "--seed", "4", "--json",
    )  # fmt: skip
    assert code == 0
    result = json.loads(out)
    for key in (
        "success_rate",
        "collision_rate",
        "min_external_clearance_m",
        "min_external_clearance_outside_m",
        "min_internal_clearance_m",
        "mean_lift_time_s",
        "lift_time_ratio",
        "corridor_time_ratio",
        "pick_leg_ratio",
        "place_leg_ratio",
        "long_way_rate",
    ):
        assert key in result
    code, out, _ = run_cli(
        monkeypatch, capsys, "evaluate", "--policy", "bundled", "--stage", "c1",
        "--episodes", "8", "--seed", "4",
    )  # fmt: skip
    assert code == 0 and "least external clearance [m]" in out and "mean lift time [s]" in out


def test_reward_changes_reach_the_training_environments_and_bad_names_are_refused(tmp_path):
    config = config_from_dict({"reward": "shaped", "reward_changes": {"c_time": 0.03}})
    curriculum = Curriculum(config, tmp_path, ["c1"])
    _, params = curriculum._env("c1", 0, 4)
    assert float(params.reward.c_time) == pytest.approx(0.03)
    assert float(params.reward.pick) == 5.0  # the rest is the shaped preset's
    with pytest.raises(LiftpathError, match="not a reward coefficient"):
        config_from_dict({"reward_changes": {"c_tiem": 0.03}})
    with pytest.raises(LiftpathError, match="must be a number"):
        config_from_dict({"reward_changes": {"c_time": "fast"}})


def test_training_corridors_narrow_to_the_sites_as_the_budget_is_spent(tmp_path):
    config = config_from_dict({"corridor_radius_from_m": 1.5, "corridor_narrowed_by": 0.5})
    curriculum = Curriculum(config, tmp_path, ["c1"])
    _, pools = curriculum._lanes("c1", 0, 8)
    site = float(pools.lanes[0].rules[2])

    def radius(progress):
        return [float(p.rules[2]) for p in curriculum._corridors(pools, "c1", progress).lanes]

    assert radius(0.0) == pytest.approx([1.5] * len(pools.lanes))
    assert radius(0.25) == pytest.approx([0.5 * (1.5 + site)] * len(pools.lanes))
    assert radius(0.5) == radius(0.9) == pytest.approx([site] * len(pools.lanes))


def test_the_training_release_tolerance_narrows_to_the_cranes_own(tmp_path):
    config = config_from_dict(
        {"release_distance_from_m": 1.1, "corridor_radius_from_m": 0, "corridor_narrowed_by": 0.5}
    )
    curriculum = Curriculum(config, tmp_path, ["c1"])
    _, pools = curriculum._lanes("c1", 0, 8)
    own = float(pools.lanes[0].cranes.release_distance[0])
    site = float(pools.lanes[0].rules[2])

    def d_off(progress):
        lanes = curriculum._corridors(pools, "c1", progress).lanes
        return [float(p.cranes.release_distance[0]) for p in lanes], float(lanes[0].rules[2])

    assert d_off(0.0) == (pytest.approx([1.1] * len(pools.lanes)), pytest.approx(site))
    assert d_off(0.25)[0] == pytest.approx([0.5 * (1.1 + own)] * len(pools.lanes))
    assert d_off(0.75)[0] == pytest.approx([own] * len(pools.lanes))


def test_a_stage_run_alone_trains_and_checks_on_the_lifts_of_the_whole_curriculum(tmp_path):
    config = config_from_dict({"n_tasks": 8})
    alone = Curriculum(config, tmp_path / "alone", ["c2"])
    whole = Curriculum(config, tmp_path / "whole", ["c1", "c2", "c3"])
    seeds = (config.task_seed + 1, config.eval_seed + 1, config.demo_seed + 1)
    assert alone._seeds("c2") == whole._seeds("c2") == seeds
    assert alone._seeds("c2") != whole._seeds("c1")


def test_a_stage_may_keep_the_sites_tolerances_while_another_widens_them(tmp_path):
    config = config_from_dict(
        {
            "corridor_radius_from_m": 2.0,
            "release_distance_from_m": 1.0,
            "stages": {
                "c2": {"corridor_radius_from_m": 0, "release_distance_from_m": 0},
                "c3": {},  # the common tolerances (the default c3 keeps the site's)
            },
        }
    )
    assert config.stage_widening("c1") == (2.0, 1.0)
    assert config.stage_widening("c2") == (0.0, 0.0)
    assert config.stage_widening("c3") == (2.0, 1.0)
    curriculum = Curriculum(config, tmp_path, ["c2"])
    _, pools = curriculum._lanes("c2", 0, 8)
    same = curriculum._corridors(pools, "c2", 0.0)
    wide = curriculum._corridors(pools, "c1", 0.0)
    site = float(pools.lanes[0].rules[2])
    assert [float(p.rules[2]) for p in same.lanes] == pytest.approx([site] * len(pools.lanes))
    assert [float(p.rules[2]) for p in wide.lanes] == pytest.approx([2.0] * len(pools.lanes))
    with pytest.raises(LiftpathError, match=r"stages\.c3\.release_distance_from_m"):
        config_from_dict({"stages": {"c3": {"release_distance_from_m": -1}}})


def test_the_learning_rate_falls_between_the_env_steps_the_config_names():
    cfg = PPOConfig(
        num_envs=64, num_steps=16, update_epochs=2, num_minibatches=4, lr=1e-3,
        lr_final=1e-4, lr_falls_from=10_240, lr_falls_to=20_480,
    )  # fmt: skip
    env, _ = lenv.make(stage="c3", n_tasks=4, seed=0)
    schedule = PPO(cfg, env)._learning_rate()
    per_update = cfg.update_epochs * cfg.num_minibatches  # gradient steps per 1,024 env steps
    at = {
        steps: float(schedule(steps // 1024 * per_update)) for steps in (0, 10_240, 15_360, 30_720)
    }
    assert at[0] == pytest.approx(1e-3) and at[10_240] == pytest.approx(1e-3)
    assert at[15_360] == pytest.approx(5.5e-4)
    assert at[30_720] == pytest.approx(1e-4)
    assert PPO(dataclasses.replace(cfg, lr_final=None), env)._learning_rate() == 1e-3


def test_a_rehearsing_stage_hands_on_the_policy_that_keeps_the_earlier_stages_too(c1, tmp_path):
    from types import SimpleNamespace

    from liftpath.learn.config import StageConfig
    from liftpath.learn.runner import _Clock, _StageRun

    _, params = c1
    own = {"A": 8, "B": 7}  # successes in 8 held-out lifts of the stage itself ...
    earlier = {"A": 0, "B": 8}  # ... and of the stage it rehearses

    def canned(successes):
        return lambda theta, _params: canned_episodes(np.arange(8) < successes[theta[0]])

    curriculum = Curriculum(config_from_dict(TINY_RUN), tmp_path, ["c3"])
    run = _StageRun(stage="c3", results={})
    scfg = StageConfig(success=0.8, max_collision=0.0)
    for name in ("A", "B"):
        run.ts = SimpleNamespace(nets=name, stats=0)
        figures, _ = curriculum._check(
            run, scfg, _Clock(), canned(own), params, steps=1,
            rehearsed={"c1": (canned(earlier), params)},
        )  # fmt: skip
        assert figures["c1_success"] == earlier[name] / 8
    assert run.best[0] == "B"  # both meet the criterion; A forgot C1
    assert run.best_summary["rehearsed"]["c1"]["success_rate"] == 1.0
    assert run.evals["c1_success"] == [0.0, 1.0]  # kept for the curve and the checkpoint
    run.evals["env_steps"] = [0, 1]
    assert learning_curve(tmp_path / "curve.png", "c3", {}, run.evals).stat().st_size > 0


def test_a_rehearsing_stage_checks_the_held_out_lifts_of_the_stages_it_rehearses(tmp_path):
    config = config_from_dict(TINY_RUN | {"stages": {"c2": {"rehearse": 0.5}}})
    curriculum = Curriculum(config, tmp_path, ["c2"])
    assert curriculum._rehearsed_checks("c1", config.stages["c1"]) == {}  # nothing to rehearse
    checks = curriculum._rehearsed_checks("c2", config.stages["c2"])
    assert list(checks) == ["c1"]
    _, params = checks["c1"]
    _, c1_params = curriculum._env("c1", config.eval_seed, config.eval_episodes)  # C1's own
    np.testing.assert_array_equal(params.task_table, c1_params.task_table)
    assert not np.asarray(params.tasks.present).all()  # C1 lifts: the other crane off site
