"""ONNX export: the models compute the JAX policy's actions, the sidecar says what they observe,
the shipped models match the shipped policy, and the planner runs them through onnxruntime."""

import hashlib
import json
import shutil

import jax
import numpy as np
import onnx
import onnxruntime as ort
import pytest

import liftpath.env as lenv
from conftest import run_cli
from liftpath.env.observe import OBS_ENTRIES, OBS_LAYOUT, OBS_SIZE
from liftpath.operator import rules as operator
from liftpath.operator.scripted import scripted_action
from liftpath.plan.rl import OnnxPolicy, TrainedPolicy
from liftpath.plan.rl import load_policy as load_plan_policy
from liftpath.policy import networks as nn
from liftpath.policy.io import bundled_folder, load_policy, save_policy
from liftpath.policy.onnx import FORMAT, SIDECAR, export_onnx, sample_observations

# One pytest worker runs this file: its module fixtures export a residual network (about 20 s).
pytestmark = pytest.mark.xdist_group("export")

N = 10_000
CRANES = ("TowerCrane1", "TowerCrane2")


@pytest.fixture(scope="module")
def rollout_obs():
    """Every observation (steps, 2, OBS_SIZE) of the scripted operator lifting both modules."""
    env, params = lenv.make(stage="c3", tasks="casestudy")
    step, act = jax.jit(env.step_no_reset), jax.jit(scripted_action)
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    seen = [np.asarray(obs)]
    for _ in range(params.max_steps):
        obs, state, _, term, trunc, _ = step(state, act(params, state), params)
        seen.append(np.asarray(obs))
        if bool(term | trunc):
            break
    return np.stack(seen)


@pytest.fixture(scope="module")
def observations(rollout_obs):
    """(n, 2, OBS_SIZE): 10,000 random observations per crane, then the rollout's."""
    rng = np.random.default_rng(7)
    random = np.stack([sample_observations(rng, N), sample_observations(rng, N)], 1)
    return np.concatenate([random, rollout_obs.astype(np.float32)])


@pytest.fixture(scope="module")
def shared(tmp_path_factory):
    """A shared-parameter residual policy (untrained, with a loud actor and uneven statistics),
    saved as a policy folder and exported to ONNX."""
    _, params = lenv.make(stage="c3", tasks="casestudy")
    prior = operator.prior_constants(params.cranes)
    nets = nn.init_networks(jax.random.PRNGKey(3), 1, OBS_SIZE, (32, 32), -0.5, prior)
    w, b = nets["actor"][-1]
    nets["actor"][-1] = (w * 80.0, b + 0.1)
    rng = np.random.default_rng(0)
    stats = {
        "mean": rng.uniform(-0.3, 0.3, (1, OBS_SIZE)).astype(np.float32),
        "var": np.where(
            rng.random((1, OBS_SIZE)) < 0.2, 1e-8, rng.uniform(0.01, 0.5, (1, OBS_SIZE))
        ),
        "count": np.full((1,), 500.0, np.float32),
    }
    stats["var"] = stats["var"].astype(np.float32)
    folder = save_policy(tmp_path_factory.mktemp("shared"), nets, stats, {"stage": "c2"})
    out = tmp_path_factory.mktemp("shared-onnx")
    return folder, out, export_onnx(folder, out)


def onnx_actions(folder, observations):
    """Each crane's ONNX actions (n, 2, 3) for its own column of ``observations``."""
    out = []
    for k, name in enumerate(CRANES):
        session = ort.InferenceSession(str(folder / f"{name}.onnx"))
        out.append(session.run(None, {"obs": observations[:, k]})[0])
    return np.stack(out, 1)


def jax_actions(policy_folder, observations):
    nets, stats, _ = load_policy(policy_folder)
    return np.asarray(jax.jit(nn.deterministic_action)(nets, stats, observations))


def test_the_random_observations_reach_the_detour_and_the_gate(observations):
    """The exported residual policies' operator sees its whole range: the long way round and the
    gate fading out over the target."""
    _, params = lenv.make(stage="c3", tasks="casestudy")
    constants = operator.prior_constants(params.cranes)
    for k in range(2):
        prior = {key: v[k] for key, v in constants.items()}
        obs = observations[:N, k]
        slew = np.asarray(jax.jit(operator.detour)(prior, obs))
        detoured = np.abs(slew - obs[:, 7] * np.pi) > 1.0
        gate = np.asarray(jax.jit(operator.gate)(prior, obs))
        assert detoured.mean() > 0.01, "the long way round"
        assert ((gate > 0) & (gate < 1)).mean() > 0.2, "fading out near the target"
        assert (gate < 0.01).mean() > 0.01, "over the target"


def test_the_shipped_onnx_models_act_as_the_shipped_policy(observations):
    got = onnx_actions(bundled_folder(), observations)
    want = jax_actions("bundled", observations)
    diff = np.abs(got - want).max()
    print(f"bundled: max |onnxruntime - JAX| = {diff:.2e} over {len(observations)} per crane")
    assert diff <= 1e-5, "re-export: liftpath export-onnx --policy bundled -o src/liftpath/policies"


def test_the_shipped_sidecar_names_the_shipped_policy_npz():
    folder = bundled_folder()
    sidecar = json.loads((folder / SIDECAR).read_text())
    digest = hashlib.sha256((folder / "policy.npz").read_bytes()).hexdigest()
    assert sidecar["source"] == {
        "policy": "bundled",
        "format": "liftpath-policy/1",
        "sha256": digest,
    }
    assert (sidecar["site"], sidecar["stage"]) == ("casestudy", "c3")


def test_a_shared_network_exports_one_model_per_crane_with_its_own_prior(shared, observations):
    folder, out, _ = shared
    got = onnx_actions(out, observations)
    want = jax_actions(folder, observations)
    diff = np.abs(got - want).max()
    print(f"shared: max |onnxruntime - JAX| = {diff:.2e} over {len(observations)} per crane")
    assert diff <= 1e-5
    nets, _, _ = load_policy(folder)
    prior = jax.jit(jax.vmap(operator.scripted_prior, in_axes=(0, 1), out_axes=1))(
        nets["prior"], observations
    )
    assert np.abs(want - np.asarray(prior)).mean() > 0.05, "the network, not only the prior, acts"


def test_a_plain_network_round_trips_and_exports_as_a_small_graph(tmp_path, observations):
    """A plain network (nothing scripted inside): saved and loaded it acts the same, and its ONNX
    models match JAX with a graph of a few dozen nodes (the bundled policies' target is 150)."""
    nets = nn.init_networks(jax.random.PRNGKey(5), 2, OBS_SIZE, (32, 32), -0.5)
    w, b = nets["actor"][-1]
    nets["actor"][-1] = (w * 80.0, b)
    stats = nn.init_stats(2, OBS_SIZE)
    folder = save_policy(tmp_path / "plain", nets, stats, {"stage": "c1"})
    assert not load_policy(folder)[2]["residual"]
    obs = observations[:2048]
    want = np.clip(np.asarray(nn.apply(nets, stats, obs)[0]), -1, 1)
    np.testing.assert_allclose(jax_actions(folder, obs), want, rtol=1e-5, atol=1e-7)
    export_onnx(folder, tmp_path / "onnx")
    np.testing.assert_allclose(onnx_actions(tmp_path / "onnx", obs), want, atol=1e-5)
    for name in CRANES:
        assert len(onnx.load(tmp_path / "onnx" / f"{name}.onnx").graph.node) <= 150


@pytest.mark.parametrize("where", ["shipped", "exported"])
def test_the_models_pass_the_onnx_checker_with_a_dynamic_batch(shared, where):
    folder = bundled_folder() if where == "shipped" else shared[1]
    for name in CRANES:
        model = onnx.load(folder / f"{name}.onnx")
        onnx.checker.check_model(model, full_check=True)
        (inp,), (outp,) = model.graph.input, model.graph.output
        dims = [
            [d.dim_param or d.dim_value for d in v.type.tensor_type.shape.dim] for v in (inp, outp)
        ]
        assert (inp.name, outp.name, dims) == ("obs", "action", [["batch", OBS_SIZE], ["batch", 3]])
        assert {p.key: p.value for p in model.metadata_props} == {"format": FORMAT, "crane": name}


def test_the_sidecar_describes_layout_scaling_site_stage_and_source(shared):
    folder, out, returned = shared
    sidecar = json.loads((out / SIDECAR).read_text())
    assert sidecar == returned and sidecar["format"] == FORMAT
    assert sidecar["cranes"] == list(CRANES)
    assert sidecar["networks"] == {"TowerCrane1": "shared", "TowerCrane2": "shared"}
    assert sidecar["files"] == {n: f"{n}.onnx" for n in CRANES}
    assert sidecar["observation"] == {
        "layout": OBS_LAYOUT,
        "size": OBS_SIZE,
        "entries": list(OBS_ENTRIES),
    }
    assert sidecar["input"] == {"name": "obs", "shape": ["batch", OBS_SIZE], "dtype": "float32"}
    assert sidecar["action"]["entries"] == ["slew", "trolley", "hoist"]
    assert sidecar["action"]["range"] == [-1.0, 1.0]
    nets, _, _ = load_policy(folder)
    for k, name in enumerate(CRANES):
        limits = sidecar["action"]["limits"][name]
        np.testing.assert_allclose(limits["v_max"], nets["prior"]["v_max"][k], rtol=1e-5)
        np.testing.assert_allclose(limits["a_max"], nets["prior"]["a_max"][k], rtol=1e-5)
    assert (sidecar["stage"], sidecar["site"]) == ("c2", None)
    digest = hashlib.sha256((folder / "policy.npz").read_bytes()).hexdigest()
    assert sidecar["source"] == {
        "policy": str(folder),
        "format": "liftpath-policy/1",
        "sha256": digest,
    }
    assert sidecar["check"]["max_abs_diff"] <= 1e-5


def test_export_onnx_writes_the_three_files_from_the_cli(monkeypatch, capsys, tmp_path):
    code, out, err = run_cli(
        monkeypatch, capsys, "export-onnx", "--policy", "bundled", "-o", str(tmp_path)
    )
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "TowerCrane1.onnx",
        "TowerCrane2.onnx",
        SIDECAR,
    ]
    assert "onnxruntime matches JAX" in out


def test_export_onnx_of_a_missing_policy_folder_is_one_line_and_exit_2(
    monkeypatch, capsys, tmp_path
):
    missing = tmp_path / "nope"
    code, _, err = run_cli(
        monkeypatch, capsys, "export-onnx", "--policy", str(missing), "-o", str(tmp_path / "o")
    )
    assert code == 2 and "nope" in err and "policy.npz is missing" in err
    assert err.strip().count("\n") == 0 and not (tmp_path / "o").exists()


def test_bundled_and_onnx_folders_run_on_onnxruntime_and_policy_npz_on_jax(tmp_path, rollout_obs):
    bundled = load_plan_policy("bundled", 2)
    assert isinstance(bundled, OnnxPolicy)
    onnx_only = tmp_path / "onnx"
    npz_only = tmp_path / "npz"
    for name in (*[f"{c}.onnx" for c in CRANES], SIDECAR):
        onnx_only.mkdir(exist_ok=True)
        shutil.copy(bundled_folder() / name, onnx_only)
    for name in ("policy.npz", "policy.json"):
        npz_only.mkdir(exist_ok=True)
        shutil.copy(bundled_folder() / name, npz_only)
    from_folder, on_jax = load_plan_policy(onnx_only, 2), load_plan_policy(npz_only, 2)
    assert isinstance(from_folder, OnnxPolicy) and isinstance(on_jax, TrainedPolicy)
    for obs in rollout_obs[::25]:
        np.testing.assert_allclose(from_folder(obs), on_jax(obs), atol=1e-5)
        assert from_folder(obs).shape == (2, 3)


def _onnx_folder(tmp_path, **sidecar_changes):
    folder = tmp_path / "policy"
    shutil.copytree(bundled_folder(), folder, ignore=shutil.ignore_patterns("policy.*"))
    sidecar = json.loads((folder / SIDECAR).read_text())
    sidecar.update(sidecar_changes)
    (folder / SIDECAR).write_text(json.dumps(sidecar))
    return folder


def _wide_model(path, width):
    """A model that takes (batch, width) observations and returns (batch, 3)."""
    h = onnx.helper
    w = h.make_tensor("w", onnx.TensorProto.FLOAT, (width, 3), np.zeros(width * 3, np.float32))
    graph = h.make_graph(
        [h.make_node("MatMul", ["obs", "w"], ["action"])],
        "wide",
        [h.make_tensor_value_info("obs", onnx.TensorProto.FLOAT, ["batch", width])],
        [h.make_tensor_value_info("action", onnx.TensorProto.FLOAT, ["batch", 3])],
        [w],
    )
    onnx.save(h.make_model(graph, opset_imports=[h.make_opsetid("", 21)], ir_version=10), path)


def _plan(monkeypatch, capsys, tmp_path, folder):
    out = tmp_path / "plan.json"
    code, _, err = run_cli(
        monkeypatch, capsys, "plan", "--method", "rl", "--policy", str(folder), "-o", str(out)
    )
    return code, err.strip(), out


@pytest.mark.parametrize(
    "change, message",
    [
        (
            {"observation": {"layout": "other-obs/2", "size": OBS_SIZE}},
            "observation: the policy observes 'other-obs/2'",
        ),
        ({"observation": {"layout": OBS_LAYOUT, "size": 30}}, "of size 30, liftpath gives"),
        ({"format": "liftpath-onnx/9"}, "format: expected 'liftpath-onnx/1'"),
        ({"cranes": ["TowerCrane1"]}, "cranes: no model for TowerCrane2"),
    ],
)
def test_plan_refuses_a_sidecar_for_another_observation(
    monkeypatch, capsys, tmp_path, change, message
):
    folder = _onnx_folder(tmp_path, **change)
    code, err, out = _plan(monkeypatch, capsys, tmp_path, folder)
    assert code == 2 and message in err and SIDECAR in err, err
    assert err.count("\n") == 0 and not out.exists()


def test_plan_refuses_a_model_whose_input_is_not_28_wide(monkeypatch, capsys, tmp_path):
    folder = _onnx_folder(tmp_path)
    _wide_model(folder / "TowerCrane2.onnx", 30)
    code, err, out = _plan(monkeypatch, capsys, tmp_path, folder)
    assert code == 2 and "TowerCrane2.onnx: input 'obs'" in err and "['batch', 30]" in err, err
    assert err.count("\n") == 0 and not out.exists()


@pytest.mark.parametrize("broken", ["no sidecar", "no model", "not onnx"])
def test_plan_refuses_an_incomplete_or_broken_onnx_folder(monkeypatch, capsys, tmp_path, broken):
    folder = _onnx_folder(tmp_path)
    if broken == "no sidecar":
        (folder / SIDECAR).unlink()
    elif broken == "no model":
        (folder / "TowerCrane2.onnx").unlink()
    else:
        (folder / "TowerCrane1.onnx").write_text("not a model")
    code, err, out = _plan(monkeypatch, capsys, tmp_path, folder)
    expected = {"no sidecar": f"{SIDECAR}: missing", "no model": "TowerCrane2.onnx: missing"}
    assert code == 2 and expected.get(broken, "TowerCrane1.onnx: not a model") in err, err
    assert err.count("\n") == 0 and not out.exists()


def test_plan_with_an_exported_folder_lifts_both_modules(monkeypatch, capsys, tmp_path):
    code, err, out = _plan(monkeypatch, capsys, tmp_path, _onnx_folder(tmp_path))
    assert code == 0, err
    plan = json.loads(out.read_text())
    assert plan["method"] == "rl" and plan["metrics"]["rules_ok"]
