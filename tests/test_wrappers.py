"""The standard-API wrappers (Gymnasium, PettingZoo, Stable-Baselines3) against the core they wrap:
same states and actions, same observations, rewards and episode ends."""

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import liftpath.env as lenv
from liftpath.env.gym import TowerCraneEnv, TowerCraneVectorEnv

ACTIONS = np.random.default_rng(0).uniform(-1, 1, (60, 8, 3)).astype(np.float32)


def test_the_gymnasium_env_steps_as_the_core_from_the_same_state():
    env = TowerCraneEnv(stage="c2", n_tasks=8, max_steps=40)
    obs, info = env.reset(seed=4)
    state, crane = env.state, info["crane"]
    start, _ = env.env.reset(jax.random.PRNGKey(0), env.params)  # any start: shapes only
    assert obs.shape == start[crane].shape and obs.dtype == np.float32
    np.testing.assert_array_equal(obs, np.asarray(env.params.tasks.start_obs[state.task])[crane])
    core_step = jax.jit(env.env.step_no_reset)  # op by op, the core would take a minute here
    for action in ACTIONS[:, 0]:
        full = jnp.zeros((2, 3)).at[crane].set(action)
        want = core_step(state, full, env.params)
        obs, reward, terminated, truncated, info = env.step(action)
        state = want[1]
        np.testing.assert_allclose(obs, np.asarray(want[0][crane]), atol=1e-4)
        assert reward == pytest.approx(float(want[2][crane]), abs=1e-6)
        assert (terminated, truncated) == (bool(want[3]), bool(want[4]))
        assert info["collision"] == bool(want[5]["collision"])
        if terminated or truncated:
            break
    assert terminated or truncated  # 40 steps at most


def test_the_vector_env_steps_as_the_vmapped_core_with_the_lifting_cranes_rows():
    venv = TowerCraneVectorEnv(8, stage="c2", n_tasks=8, max_steps=12)
    venv.reset(seed=1)
    step = jax.jit(jax.vmap(venv.env.step, in_axes=(0, 0, 0, None)))
    ended = 0
    for actions in ACTIONS[:30]:
        key, state = venv.state
        crane = np.argmax(np.asarray(venv.params.tasks.active)[np.asarray(state.task)], -1)
        full = np.zeros((8, 2, 3), np.float32)
        full[np.arange(8), crane] = actions
        keys = jax.random.split(jax.random.split(key)[1], 8)
        obs_c, state_c, reward_c, term_c, trunc_c, info_c = step(keys, state, full, venv.params)
        obs, reward, term, trunc, info = venv.step(actions)
        nxt = np.argmax(np.asarray(venv.params.tasks.active)[np.asarray(state_c.task)], -1)
        rows = np.arange(8)
        np.testing.assert_allclose(obs, np.asarray(obs_c)[rows, nxt], atol=1e-4)
        np.testing.assert_allclose(reward, np.asarray(reward_c)[rows, crane], atol=1e-4)
        np.testing.assert_array_equal(term, np.asarray(term_c))
        np.testing.assert_array_equal(trunc, np.asarray(trunc_c))
        over = info["_final_obs"]
        final = np.asarray(info_c["final_obs"])[rows, crane]
        np.testing.assert_allclose(info["final_obs"][over], final[over], atol=1e-4)
        ended += over.sum()
    assert ended >= 8  # every environment ran out of its 12 steps at least once


def test_the_parallel_env_steps_as_the_core_with_every_agent():
    env = lenv.parallel_env(stage="c3", n_tasks=8, max_steps=30)
    obs, _ = env.reset(seed=2)
    state = env.state
    ids = env.possible_agents
    core_step = jax.jit(env.env.step_no_reset)
    for actions in ACTIONS[:, :2]:
        want = core_step(state, jnp.asarray(actions), env.params)
        state = want[1]
        obs, reward, term, trunc, _ = env.step(dict(zip(env.agents, actions, strict=False)))
        for a in obs:
            i = ids.index(a)
            np.testing.assert_allclose(obs[a], np.asarray(want[0][i]), atol=1e-4)
            assert reward[a] == pytest.approx(float(want[2][i]), abs=1e-6)
            assert term[a] == bool(want[3]) and trunc[a] == bool(want[4])
        if not env.agents:
            break
    assert not env.agents  # the episode ended within 30 steps


def _sb3_env(**kwargs):
    pytest.importorskip("stable_baselines3")
    from liftpath.env.sb3 import LiftpathVecEnv

    return LiftpathVecEnv(8, stage="c1", n_tasks=8, **kwargs)


def test_the_sb3_adapter_hands_back_terminal_observations_and_time_limits():
    venv = _sb3_env(max_steps=6)
    venv.seed(5)
    first = venv.reset()
    venv.seed(5)
    np.testing.assert_array_equal(venv.reset(), first)
    for t, actions in enumerate(ACTIONS[:6]):
        _, state_before = venv.batch.state
        venv.step_async(actions)
        obs, reward, dones, infos = venv.step_wait()
        assert obs.shape == (8, lenv.OBS_SIZE) and reward.dtype == np.float32
        if t < 5:
            continue
        # the 6th step ends every episode: on the time limit unless it ended earlier on its own
        assert dones.all()
        for info in infos:
            assert info["terminal_observation"].shape == (lenv.OBS_SIZE,)
            assert info["TimeLimit.truncated"] == (not info["success"] and not info["collision"])
        assert not np.array_equal(obs, np.stack([i["terminal_observation"] for i in infos]))
        assert int(np.asarray(state_before.t).max()) == 5


def test_stable_baselines3_ppo_trains_on_the_adapter():
    venv = _sb3_env(max_steps=20)
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # SB3's advice on small batches
        model = PPO("MlpPolicy", VecMonitor(venv), n_steps=16, batch_size=64, n_epochs=1)
        model.learn(total_timesteps=256)
    assert model.num_timesteps == 256
    assert len(model.ep_info_buffer) >= 8  # episodes of 20 steps ended and were logged
