"""Demonstrations (liftpath-demos/1), behavioural cloning, GAIL and the curriculum's transfer."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import liftpath.env as lenv
from conftest import run_cli
from liftpath.env.observe import OBS_SIZE
from liftpath.errors import LiftpathError
from liftpath.evaluate.run import plan_or_none
from liftpath.learn import gail
from liftpath.learn.config import config_from_dict
from liftpath.learn.demos import ARRAYS, META, load_demos, make_demos, save_demos
from liftpath.learn.evaluate import evaluate, network_policy, scripted_policy
from liftpath.learn.imitation import demo_buffer
from liftpath.learn.ppo import PPO, PPOConfig
from liftpath.learn.record import record_planner, rollout_demos
from liftpath.learn.runner import Curriculum


def synthetic_demos(rows=40, seed=0):
    rng = np.random.default_rng(seed)
    episode = np.repeat(np.arange(4), rows // 4)
    arrays = {
        "obs": rng.uniform(-1, 1, (rows, OBS_SIZE)),
        "action": rng.uniform(-1, 1, (rows, 3)),
        "crane": episode % 2,
        "episode": episode,
        "done": np.r_[np.diff(episode) != 0, True],
        "reward": rng.normal(size=rows),
    }
    return make_demos(arrays, {"site": "casestudy", "stage": "c1", "source": "scripted"})


@pytest.fixture(scope="module")
def case_study_c1():
    return lenv.make(stage="c1", tasks="casestudy", max_steps=500)


@pytest.fixture(scope="module")
def scripted_demos(case_study_c1):
    """64 noisy scripted episodes of the two case-study C1 lifts (labels: the clean operator)."""
    env, params = case_study_c1
    meta = {"site": "casestudy", "stage": "c1", "source": "scripted"}
    return rollout_demos(env, params, scripted_policy, params, 64, meta, noise=0.3, seed=1)


def test_a_dataset_round_trips_exactly(tmp_path):
    demos = synthetic_demos()
    back = load_demos(save_demos(tmp_path / "d.npz", demos))
    for name, (_, dtype) in ARRAYS.items():
        a, b = getattr(demos, name), getattr(back, name)
        assert b.dtype == dtype and np.array_equal(a, b), name
    assert back.meta == demos.meta
    assert back.meta["counts"]["per_crane"] == [
        {"rows": 20, "episodes": 2},
        {"rows": 20, "episodes": 2},
    ]


def _write(path, arrays, meta):
    payload = dict(arrays)
    payload[META] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    np.savez(path, **payload)
    return path


def _arrays(demos):
    return {name: getattr(demos, name) for name in ARRAYS}


def test_a_dataset_with_the_wrong_observation_layout_is_refused_in_one_line(
    monkeypatch, capsys, tmp_path
):
    demos = synthetic_demos()
    arrays = _arrays(demos) | {"obs": demos.obs[:, :20]}
    path = _write(tmp_path / "old.npz", arrays, demos.meta | {"obs_size": 20})
    code, out, err = run_cli(monkeypatch, capsys, "demos", "info", str(path))
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "old.npz" in err and "size 20" in err and str(OBS_SIZE) in err
    path = _write(tmp_path / "lies.npz", arrays, demos.meta)  # header and array disagree
    with pytest.raises(
        LiftpathError, match=rf"'obs' has shape \[40, 20\], expected \[40, {OBS_SIZE}\]"
    ):
        load_demos(path)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda a, m: ({k: v for k, v in a.items() if k != "action"}, m), "'action' is missing"),
        (lambda a, m: (a | {"obs": np.where(a["obs"] > 0.9, np.nan, a["obs"])}, m), "NaN"),
        (lambda a, m: (a | {"action": a["action"] * 3}, m), "outside"),
        (lambda a, m: (a, m | {"format": "liftpath-demos/0"}), "not a liftpath-demos/1"),
        (lambda a, m: (a, m | {"obs_layout": "unity"}), "observation layout 'unity'"),
    ],
)
def test_a_dataset_with_missing_or_bad_arrays_is_refused(tmp_path, change, message):
    demos = synthetic_demos()
    arrays, meta = change(_arrays(demos), demos.meta)
    with pytest.raises(LiftpathError, match=message):
        load_demos(_write(tmp_path / "d.npz", arrays, meta))


def test_a_corrupt_dataset_is_refused(tmp_path):
    path = tmp_path / "d.npz"
    path.write_bytes(b"PK\x03\x04 not a zip archive at all")
    with pytest.raises(LiftpathError, match="not a readable liftpath-demos/1 file"):
        load_demos(path)


def test_recorded_actions_replay_to_the_recorded_observations(case_study_c1):
    env, params = case_study_c1
    meta = {"site": "casestudy", "stage": "c1", "source": "scripted"}
    demos = rollout_demos(env, params, scripted_policy, params, 2, meta)
    assert demos.meta["success_rate"] == 1.0 and demos.meta["counts"]["episodes"] == 2
    step = jax.jit(env.step_no_reset)
    for episode in range(2):
        rows = demos.episode == episode
        obs, action, k = demos.obs[rows], demos.action[rows], int(demos.crane[rows][0])
        assert demos.done[rows].sum() == 1 and demos.done[rows][-1]
        state = lenv.core.initial_state(params, episode)
        np.testing.assert_allclose(obs[0], np.asarray(params.tasks.start_obs[episode, k]))
        for i in range(len(obs) - 1):
            out, state, *_ = step(state, jnp.zeros((2, 3)).at[k].set(action[i]), params)
            np.testing.assert_allclose(obs[i + 1], np.asarray(out[k]), atol=1e-5)


def test_a_policy_that_never_succeeds_records_an_empty_valid_dataset(tmp_path, case_study_c1):
    env, params = case_study_c1
    params = params.replace(max_steps=8)  # too short to finish any lift

    def still(theta, obs, state):
        return jnp.zeros((*obs.shape[:-1], 3))

    meta = {"site": "casestudy", "stage": "c1", "source": "policy"}
    demos = rollout_demos(env, params, still, None, 2, meta)
    assert demos.meta["success_rate"] == 0.0 and demos.obs.shape == (0, OBS_SIZE)
    assert len(load_demos(save_demos(tmp_path / "empty.npz", demos)).obs) == 0


def test_behavioural_cloning_of_the_scripted_operator_does_the_c1_lift(
    case_study_c1, scripted_demos
):
    env, params = case_study_c1
    config = PPOConfig(
        num_envs=8,
        num_steps=8,
        hidden=(64, 64),
        residual=False,
        demo_buffer=16384,
        bc=dataclasses.replace(PPOConfig().bc, pretrain_steps=20_000, batch_size=256),
    )
    ppo = PPO(config, env)
    buffer = demo_buffer([scripted_demos, scripted_demos], config.demo_buffer)
    ts = ppo.init(jax.random.PRNGKey(0), params, None, buffer)
    untrained = evaluate(env, params, network_policy, (ts.nets, ts.stats), 2)
    ts, losses = jax.jit(ppo.pretrain)(ts)
    losses = np.asarray(losses)
    assert np.mean(losses[-100:]) < 0.05 < np.mean(losses[:100]), losses[[0, -1]]
    cloned = evaluate(env, params, network_policy, (ts.nets, ts.stats), 2)
    assert untrained["success_rate"] == 0.0
    assert cloned["success_rate"] == 1.0 and cloned["collision_rate"] == 0.0, cloned


def test_the_discriminator_separates_expert_from_random_pairs(scripted_demos):
    config = gail.GAILConfig(strength=1.0, epochs=20, lr=1e-3)
    buffer = demo_buffer([scripted_demos, scripted_demos], 4096)
    rng = np.random.default_rng(0)

    def random_pairs(n):  # demonstrated states, random actions
        rows = rng.integers(0, 4096, n)
        obs = np.asarray(buffer["obs"])[:, rows].swapaxes(0, 1)
        action = rng.uniform(-1, 1, (n, 2, 3))
        return {"obs": jnp.asarray(obs), "action": jnp.asarray(action), "weight": jnp.ones((n, 2))}

    disc = gail.init_discriminators(jax.random.PRNGKey(0), config, 2)
    state = {"disc": disc, "disc_opt": gail.optimizer(config).init(disc)}
    stats = {
        "mean": jnp.zeros((2, OBS_SIZE)),
        "var": jnp.zeros((2, OBS_SIZE)),
        "count": jnp.ones(2),
    }
    train = jax.jit(lambda s, p, k: gail.train_discriminators(config, s, stats, p, buffer, k, 4))
    for i in range(20):
        state, _ = train(state, random_pairs(2048), jax.random.PRNGKey(i))
    unseen = random_pairs(1024)
    policy = (unseen["obs"], unseen["action"])
    expert = (buffer["obs"].swapaxes(0, 1), buffer["action"].swapaxes(0, 1))
    d_policy = jax.nn.sigmoid(gail.logits(config, state["disc"], stats, *policy))
    d_expert = jax.nn.sigmoid(gail.logits(config, state["disc"], stats, *expert))
    accuracy = 0.5 * (np.mean(np.asarray(d_policy) < 0.5) + np.mean(np.asarray(d_expert) > 0.5))
    assert accuracy > 0.8, accuracy
    reward_policy = gail.gail_reward(config, state["disc"], stats, *policy)
    reward_expert = gail.gail_reward(config, state["disc"], stats, *expert)
    assert float(jnp.mean(reward_expert)) > float(jnp.mean(reward_policy)) + 1.0


def test_the_gail_reward_is_mixed_in_with_its_strength(case_study_c1, scripted_demos):
    env, params = case_study_c1
    base = PPOConfig(num_envs=8, num_steps=16, hidden=(16, 16), normalize_reward=False)
    buffer = demo_buffer([scripted_demos, scripted_demos], 1024)
    traj = {}
    for strength in (0.0, 0.5):
        config = dataclasses.replace(base, gail=gail.GAILConfig(strength=strength))
        ppo = PPO(config, env)
        ts = ppo.init(jax.random.PRNGKey(0), params, None, buffer)
        if strength:
            disc = ts.imitation["disc"]
            stats = ts.stats
        _, traj[strength] = jax.jit(ppo._rollout, static_argnums=3)(
            ts, params, jnp.float32(0.0), False
        )
    assert "disc" not in PPO(base, env).init(jax.random.PRNGKey(0), params, None, buffer).imitation
    plain, mixed = traj[0.0], traj[0.5]
    np.testing.assert_array_equal(plain["action"], mixed["action"])
    bonus = gail.gail_reward(gail.GAILConfig(), disc, stats, plain["obs"], plain["action"])
    working = plain["mask"] & (plain["obs"][..., 11] < 0.5)
    assert np.asarray(working).sum() > 0
    expected = plain["reward"] + 0.5 * bonus * working
    np.testing.assert_allclose(mixed["reward"], expected, rtol=1e-5, atol=1e-5)
    assert np.all(np.asarray(mixed["reward"] - plain["reward"])[~np.asarray(working)] == 0)


def _config(**stage_c2):
    return {"stages": {"c2": stage_c2}}


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (_config(ppo={"bc": {"loss": "l1"}}), "bc.loss: must be one of mse, loglik"),
        (_config(ppo={"gail": {"strength": -1}}), "gail.strength: must be a number >= 0"),
        (_config(ppo={"gail": {"strenght": 1}}), "unknown field 'strenght'"),
        (_config(ppo={"bc": {"pretrain_steps": 1.5}}), "bc.pretrain_steps: must be a whole"),
        (_config(demos=["c3", None]), "c3 is not an earlier stage than c2"),
        (_config(demos="c1"), "demos: expected a list"),
        ({"demo_noise": -0.1}, "demo_noise must be 0 or more"),
        ({"ppo": {"demo_buffer": 0}}, "demo_buffer: must be a positive whole number"),
    ],
)
def test_bad_imitation_fields_are_refused(data, message):
    with pytest.raises(LiftpathError, match=message):
        config_from_dict(data)


def test_a_stage_overrides_some_imitation_fields_and_keeps_the_others():
    config = config_from_dict(
        {
            "ppo": {"bc": {"strength": 0.5, "steps": 1000}, "gail": {"hidden": [32, 32]}},
            "stages": {"c3": {"demos": ["c1", "c2"], "ppo": {"gail": {"strength": 0.1}}}},
        }
    )
    c3 = config.stage_ppo("c3")
    assert c3.gail.strength == 0.1 and c3.gail.hidden == (32, 32)
    assert c3.bc.strength == 0.5 and c3.bc.steps == 1000
    assert config.stage_ppo("c2").gail.strength == 0.0
    assert config.stages["c3"].demos == ("c1", "c2")
    again = config_from_dict(json.loads(json.dumps(config.to_dict())))
    assert again == config and again.fingerprint() == config.fingerprint()


@pytest.mark.slow
def test_planner_demos_drive_the_environment_to_the_lift(site):
    # A* returns as soon as it has a certified path: the generous budget only keeps a loaded
    # machine from cutting the search short (a plan found in a hurry is long and slow)
    demos = record_planner(
        "c1", 1, None, plan_or_none, "astar", budget_s=30.0, seed=0, max_steps=800
    )
    assert demos.meta["unplanned"] == 0 and demos.meta["success_rate"] == 1.0
    assert len(demos) > 50 and np.abs(demos.action).max() <= 1.0
    env, params = lenv.make(stage="c1", n_tasks=1, seed=0, max_steps=800)
    k = int(demos.crane[0])
    state = lenv.core.initial_state(params, 0)
    step = jax.jit(env.step_no_reset)
    for i in range(len(demos)):  # the recorded actions replay to the recorded observations
        obs_before = demos.obs[i]
        action = jnp.zeros((2, 3)).at[k].set(demos.action[i])
        obs, state, *_, info = step(state, action, params)
        if i + 1 < len(demos):
            np.testing.assert_allclose(demos.obs[i + 1], np.asarray(obs)[k], atol=1e-5)
        assert obs_before.shape == (OBS_SIZE,)
    assert bool(info["success"])


def test_demos_record_writes_a_dataset_that_info_describes(monkeypatch, capsys, tmp_path):
    path = tmp_path / "d.npz"
    code, _, err = run_cli(
        monkeypatch, capsys, "demos", "record", "--source", "scripted", "--stage", "c1",
        "--episodes", "3", "--max-steps", "40", "--keep-failed", "-o", str(path),
    )  # fmt: skip
    assert code == 0, err
    demos = load_demos(path)
    assert demos.meta["source"] == "scripted" and demos.meta["counts"]["episodes"] == 3
    assert len(demos) == 3 * 40
    code, out, _ = run_cli(monkeypatch, capsys, "demos", "info", str(path))
    assert code == 0 and "liftpath-demos/1" in out and "120" in out
    code, _, err = run_cli(
        monkeypatch, capsys, "demos", "record", "--source", "policy", "-o", str(path)
    )
    assert code == 2 and "--policy" in err and err.count("\n") == 1


def test_operator_demos_lift_past_the_parked_crane_that_the_plain_scripted_one_hits(
    monkeypatch, capsys, tmp_path
):
    rates = {}
    for source in ("operator", "scripted"):
        path = tmp_path / f"{source}.npz"
        code, _, err = run_cli(
            monkeypatch, capsys, "demos", "record", "--source", source, "--stage", "c2",
            "--episodes", "16", "--seed", "3", "--keep-failed", "-o", str(path),
        )  # fmt: skip
        assert code == 0, err
        rates[source] = load_demos(path).meta["success_rate"]
    assert load_demos(tmp_path / "operator.npz").meta["source"] == "operator"
    assert rates["operator"] >= 0.9 and rates["scripted"] <= 0.5, rates


TRANSFER_RUN = {
    "n_tasks": 8,
    "eval_episodes": 4,
    "max_steps": 500,
    "updates_per_chunk": 2,
    "checkpoint_every": 1,
    "demo_episodes": 4,
    "ppo": {
        "residual": True,  # the operator inside: a C1 policy that succeeds in 128 steps
        "num_envs": 8,
        "num_steps": 8,
        "num_minibatches": 2,
        "update_epochs": 1,
        "hidden": [8, 8],
        "demo_buffer": 512,
        "bc": {"pretrain_steps": 50, "strength": 0.5, "steps": 64, "batch_size": 64},
        "gail": {"strength": 0.1, "hidden": [8, 8]},
    },
    "stages": {
        "c1": {"success": 1.01, "max_env_steps": 128},
        "c2": {"success": 1.01, "max_env_steps": 128, "demos": ["c1", "c1"]},
    },
}


def test_a_stage_without_the_demonstrations_it_names_is_refused(tmp_path):
    run = Curriculum(config_from_dict(TRANSFER_RUN), tmp_path, ["c2"])
    with pytest.raises(LiftpathError, match="stage c1 has no trained policy"):
        run.run()


@pytest.mark.slow
def test_the_curriculum_records_c1_demonstrations_and_pretrains_c2_with_them(tmp_path):
    events = []
    results = Curriculum(config_from_dict(TRANSFER_RUN), tmp_path, ["c1", "c2"], None,
                         events.append).run()  # fmt: skip
    demos = load_demos(tmp_path / "c1" / "demos.npz")
    assert demos.meta["stage"] == "c1" and demos.meta["source"] == "policy"
    assert demos.meta["attempted"] == 4 and len(demos) > 0
    imitation = results["c2"]["imitation"]
    rows = [int(np.sum(demos.crane == k)) for k in range(2)]
    assert imitation["demos"] == ["c1", "c1"] and imitation["demo_rows"] == rows
    first, last = imitation["bc_pretrain_loss"]
    assert last < first
    assert any(e["event"] == "note" and "c1/demos.npz" in e["text"] for e in events)
    assert "imitation" not in results["c1"]
    again = Curriculum.resume(tmp_path).run(resume=True)  # a finished run resumes to itself
    assert again["c2"]["held_out"] == results["c2"]["held_out"]
