"""Files from elsewhere run no code unless the user says so (issue 16 §3): SB3's pickled ``.zip`` / ``.pkl`` load
only with ``trust_pickle=True``; the pickle-free export (``policy.json`` + ``policy.pt`` + ``vecnormalize.npz``)
loads without trust and matches SB3's own predictions; weights files are checked against their declared sizes
before anything is allocated; ``train_reference`` leaves the package alone unless ``install=true``.

Crafted files are real SB3 files with one extra pickled entry whose ``__reduce__`` creates a marker file: a
refused load must leave no marker. Real SB3 and torch, small sizes."""

import base64
import contextlib
import json
import os
import pathlib
import pickle
import shutil
import subprocess
import sys
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_module
from stable_baselines3 import A2C, DDPG, DQN, PPO, SAC, TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import VecNormalize
from torch import nn

import soppi_gym  # noqa: F401  (registers the envs)
import soppi_gym.agents.sb3 as sb3
import soppi_gym.agents.sb3_files as sb3_files
from soppi_gym import MPPIAgent
from soppi_gym.agents.reference import REFERENCE_DIR, ReferenceTracker, as_reference_policy, default_reference_path
from soppi_gym.agents.sb3 import SB3Agent
from soppi_gym.agents.sb3_files import vecnormalize_path
from soppi_gym.experiments.app import build_agent
from soppi_gym.models.learned import RecurrentDynamicsModel, WeightsError
from soppi_gym.train_dynamics import train as train_dynamics
from soppi_gym.train_reference import install_reference

REPO = pathlib.Path(__file__).resolve().parent.parent
SUBPROCESS_ENV = {**os.environ, "OMP_NUM_THREADS": "1"}
SHIPPED_SB3_COMMIT = "16a7526ff009db586eb98457e748727b65cce6db"  # the last commit that shipped SB3's own files


class WriteMarker:
    """Unpickling this creates ``path`` (what a crafted file could do instead: anything)."""

    def __init__(self, path):
        self.path = pathlib.Path(path)

    def __reduce__(self):
        return (pathlib.Path.touch, (self.path,))


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A small PPO on Pendulum-v1 with VecNormalize statistics, saved the way SB3 and train_sb3 save it, plus a
    crafted copy of its zip and a crafted statistics pickle."""
    folder = tmp_path_factory.mktemp("sb3")
    venv = VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=0))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [16]})
    model.learn(64)
    legit = folder / "model.zip"
    model.save(legit)
    venv.save(vecnormalize_path(legit))
    marker = folder / "marker"
    crafted = folder / "crafted.zip"
    with zipfile.ZipFile(legit) as source, zipfile.ZipFile(crafted, "w") as target:
        for item in source.infolist():
            content = source.read(item)
            if item.filename == "data":
                data = json.loads(content)
                payload = base64.b64encode(pickle.dumps(WriteMarker(marker))).decode()
                data["extra_entry"] = {":type:": "<class 'object'>", ":serialized:": payload}
                content = json.dumps(data).encode()
            target.writestr(item, content)
    crafted_pkl = folder / "crafted_vecnormalize.pkl"
    crafted_pkl.write_bytes(pickle.dumps(WriteMarker(marker)))
    export = sb3_files.export_safe(model, folder / "export", venv)
    return {"model": model, "venv": venv, "legit": legit, "crafted": crafted, "crafted_pkl": crafted_pkl,
            "marker": marker, "export": export}


@pytest.fixture
def marker(files):
    files["marker"].unlink(missing_ok=True)
    yield files["marker"]
    files["marker"].unlink(missing_ok=True)


# -- SB3's pickles are refused unless trusted ---------------------------------------------------------------------
def test_a_crafted_sb3_zip_is_refused_and_runs_no_code(files, marker):
    with pytest.raises(ValueError, match=r"crafted\.zip.*runs code.*trust_pickle=True.*convert_sb3"):
        SB3Agent.load(files["crafted"])
    assert not marker.exists()
    # the algorithm is read from the zip's JSON without decoding its pickled entries
    assert sb3_files.algorithm_from_zip(files["crafted"]) == "ppo" and not marker.exists()
    # the file is live: trusting it runs its code (which is why trust is needed)
    with contextlib.suppress(Exception):
        SB3Agent.load(files["crafted"], trust_pickle=True)
    assert marker.exists()


def test_a_crafted_vecnormalize_pickle_is_refused_and_runs_no_code(files, marker):
    with pytest.raises(ValueError, match=r"vecnormalize '.*crafted_vecnormalize\.pkl'.*trust_pickle=True"):
        SB3Agent.load(files["legit"], vecnormalize=files["crafted_pkl"])
    with pytest.raises(ValueError, match=r"crafted_vecnormalize\.pkl.*trust_pickle=True"):
        SB3Agent.load(files["export"], vecnormalize=files["crafted_pkl"])
    assert not marker.exists()
    # a statistics file of the export format holding a pickled object array is refused too
    crafted_npz = files["marker"].parent / "crafted.npz"
    with open(crafted_npz, "wb") as handle:
        np.savez(handle, mean=np.array([WriteMarker(marker)], dtype=object), var=np.ones(3), count=1.0,
                 clip_obs=10.0, epsilon=1e-8, norm_obs=True)
    with pytest.raises(ValueError, match=r"crafted\.npz"):
        SB3Agent.load(files["export"], vecnormalize=crafted_npz)
    assert not marker.exists()


def test_references_planners_and_the_app_refuse_a_pickled_file(files, marker):
    with pytest.raises(ValueError, match="trust_pickle"):
        as_reference_policy(str(files["crafted"]))
    with pytest.raises(ValueError, match="trust_pickle"):
        ReferenceTracker(files["crafted"], lambda x: x, 0.1)
    with pytest.raises(ValueError, match="trust_pickle"):
        MPPIAgent(gym.make("Walker2d-v5"), reference=str(files["crafted"]), num_samples=4, horizon=3, nthread=1)
    env = gym.make("Pendulum-v1")
    with pytest.raises(ValueError, match="trust_pickle"):
        build_agent({"name": "sb3", "path": str(files["crafted"])}, env)  # agent=sb3 agent.path=crafted.zip
    assert not marker.exists()
    # trusted on purpose, a real SB3 zip still loads everywhere
    assert as_reference_policy(files["legit"], trust_pickle=True) is not None
    assert build_agent({"name": "sb3", "path": str(files["legit"]), "trust_pickle": True}, env).algorithm == "PPO"


def test_train_dynamics_refuses_a_pickled_policy_before_collecting(files, marker, tmp_path):
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        cfg = compose("train_dynamics", overrides=[f"policy={files['crafted']}", "num_steps=20", "progress=false"])
    assert cfg.trust_pickle is False
    with pytest.raises(ValueError, match="trust_pickle"):
        train_dynamics(cfg, tmp_path)
    assert not marker.exists() and not (tmp_path / "dynamics.pt").exists()


def test_train_dynamics_collects_with_an_exported_policy(tmp_path):
    model = PPO("MlpPolicy", "InvertedPendulum-v5", n_steps=32, batch_size=32, seed=0, device="cpu",
                policy_kwargs={"net_arch": [8]})
    export = sb3_files.export_safe(model, tmp_path / "policy")
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        cfg = compose("train_dynamics", overrides=["env=inverted_pendulum", f"policy={export}", "num_steps=60",
                                                   "epochs=1", "hidden_size=8", "history=2", "progress=false"])
    summary = train_dynamics(cfg, tmp_path / "run")
    assert summary["num_transitions"] == 60 and (tmp_path / "run" / "dynamics.pt").is_file()


# -- the pickle-free export ---------------------------------------------------------------------------------------
def test_export_predicts_exactly_like_sb3_with_its_statistics(files):
    trusted = SB3Agent.load(files["legit"], trust_pickle=True)
    exported = SB3Agent.load(files["export"])
    assert isinstance(exported.model, ActorCriticPolicy) and exported.algorithm == "PPO"
    np.testing.assert_array_equal(exported.obs_rms.mean, files["venv"].obs_rms.mean)
    np.testing.assert_array_equal(exported.obs_rms.var, files["venv"].obs_rms.var)
    observations = np.random.default_rng(0).normal(size=(256, 3)) * 3
    np.testing.assert_array_equal(exported.predict(observations)[0], trusted.predict(observations)[0])
    np.testing.assert_array_equal(exported.predict(observations[0])[0], trusted.predict(observations[0])[0])
    # the converter writes the same export from the trusted files
    converted = sb3.convert_sb3_model(files["legit"], files["marker"].parent / "converted")
    np.testing.assert_array_equal(SB3Agent.load(converted).predict(observations)[0], trusted.predict(observations)[0])


@pytest.mark.parametrize(("algorithm", "env_id", "kwargs"), [
    (A2C, "Pendulum-v1", {}),
    (SAC, "Pendulum-v1", {"buffer_size": 64}),
    (TD3, "Pendulum-v1", {"buffer_size": 64}),
    (DDPG, "Pendulum-v1", {"buffer_size": 64}),
    (DQN, "CartPole-v1", {"buffer_size": 64}),
    (PPO, "CartPole-v1", {"n_steps": 32, "batch_size": 32, "policy_kwargs": {"net_arch": {"pi": [8], "vf": [4]},
                                                                              "activation_fn": nn.ReLU}}),
])
def test_every_algorithm_round_trips_through_the_export(algorithm, env_id, kwargs, tmp_path):
    kwargs = {"policy_kwargs": {"net_arch": [12, 8]}, **kwargs}
    model = algorithm("MlpPolicy", env_id, seed=0, device="cpu", **kwargs)
    agent = SB3Agent.load(sb3_files.export_safe(model, tmp_path))
    assert agent.algorithm == algorithm.__name__ and agent.obs_rms is None
    env = gym.make(env_id)
    observations = np.stack([env.observation_space.sample() for _ in range(64)])
    np.testing.assert_array_equal(agent.predict(observations)[0], model.predict(observations, deterministic=True)[0])


def test_export_refuses_what_it_cannot_rebuild_safely(tmp_path):
    model = PPO("MlpPolicy", "Pendulum-v1", n_steps=32, batch_size=32, device="cpu",
                policy_kwargs={"activation_fn": nn.Hardswish})
    with pytest.raises(ValueError, match="activation_fn must be one of"):
        sb3_files.export_safe(model, tmp_path)
    with pytest.raises(ValueError, match="algo must be one of"):
        sb3_files.export_safe(PPO("MlpPolicy", "Pendulum-v1", n_steps=32, batch_size=32, device="cpu"), tmp_path,
                        algo="os.system")


def _tampered(export, tmp_path, change=None, weights=None):
    folder = tmp_path / "tampered"
    shutil.copytree(export, folder, dirs_exist_ok=True)
    if change is not None:
        data = json.loads((folder / "policy.json").read_text())
        change(data)
        (folder / "policy.json").write_text(json.dumps(data))
    if weights is not None:
        state_dict = torch.load(folder / "policy.pt", weights_only=True)
        weights(state_dict)
        torch.save(state_dict, folder / "policy.pt")
    return folder


def test_a_tampered_export_is_refused_naming_the_file_and_field(files, tmp_path):
    export = files["export"]
    cases = [
        (lambda d: d.update(policy_class="builtins.eval"), ValueError, r"policy\.json: policy_class must be one of"),
        (lambda d: d["policy_kwargs"].update(activation_fn="os.system"), ValueError, r"activation_fn must be one of"),
        (lambda d: d["policy_kwargs"].update(features_extractor_class="x"), ValueError, r"features_extractor_class"),
        (lambda d: d["observation_space"].update(shape=[4]), ValueError, r"observation_space\.low holds 3 numbers"),
        (lambda d: d.update(format="other"), ValueError, r"format must be 'soppi_gym\.sb3_policy/1'"),
        (lambda d: d.update(algorithm="sac"), ValueError, r"policy_class of sac must be 'SACPolicy'"),
        (lambda d: d["policy_kwargs"].update(net_arch={"pi": [8000, 8000], "vf": [16]}), WeightsError,
         r"policy\.pt does not fit .*needs at least 64\d{6} weights"),
        (lambda d: d["policy_kwargs"].update(net_arch=[17]), WeightsError, r"policy\.pt does not fit .*'mlp_extractor"),
    ]
    for change, error, message in cases:
        with pytest.raises(error, match=message):
            SB3Agent.load(_tampered(export, tmp_path, change))
    with pytest.raises(WeightsError, match=r"policy\.pt: tensor 'action_net\.weight' holds NaN"):
        SB3Agent.load(_tampered(export, tmp_path, weights=lambda s: s["action_net.weight"].fill_(float("nan"))))
    with pytest.raises(WeightsError, match=r"policy\.pt does not fit .*missing tensors \['value_net\.bias'\]"):
        SB3Agent.load(_tampered(export, tmp_path, weights=lambda s: s.pop("value_net.bias")))


# -- the shipped reference ----------------------------------------------------------------------------------------
def test_the_shipped_reference_is_a_pickle_free_export():
    path = default_reference_path("walker2d")
    assert sb3_files.is_safe_export(path) and path == REFERENCE_DIR / "walker2d"
    assert not list(path.glob("*.zip")) and not list(path.glob("*.pkl"))
    agent = SB3Agent.load(path)
    assert agent.algorithm == "PPO" and agent.obs_rms is not None


def _git_blob(commit, path):
    result = subprocess.run(["git", "-C", str(REPO), "show", f"{commit}:{path}"], capture_output=True, timeout=60)
    return result.stdout if result.returncode == 0 else None


def test_the_shipped_export_acts_exactly_like_the_sb3_files_it_was_converted_from(tmp_path):
    old = {name: _git_blob(SHIPPED_SB3_COMMIT, f"soppi_gym/assets/reference/walker2d/{name}")
           for name in ("model.zip", "model_vecnormalize.pkl")}
    if None in old.values():
        pytest.skip("the git history with the original SB3 files is not available")
    for name, content in old.items():
        (tmp_path / name).write_bytes(content)
    original = SB3Agent.load(tmp_path / "model.zip", trust_pickle=True)  # the project's own files: trusted
    shipped = SB3Agent.load(default_reference_path("walker2d"))
    observations = np.random.default_rng(0).normal(size=(1024, 17)) * 2
    np.testing.assert_array_equal(shipped.predict(observations)[0], original.predict(observations)[0])
    env = gym.make("Walker2d-v5")
    observation, _ = env.reset(seed=10_000)
    for _ in range(100):
        action = original.predict(observation)[0]
        np.testing.assert_array_equal(shipped.predict(observation)[0], action)
        observation, *_ = env.step(action)


# -- weights files: declared sizes against the tensors, before allocating ------------------------------------------
_LOAD_UNDER_A_MEMORY_LIMIT = """
import json, resource, sys
import torch
from soppi_gym.agents.sb3_files import load_safe_policy
from soppi_gym.models.learned import RecurrentDynamicsModel
size = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmSize")) * 1024
limit = size + (512 << 20)  # the interpreter and torch as loaded, plus 512 MiB
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
results = {}
for argument in sys.argv[1:]:
    kind, path = argument.split(":", 1)
    try:
        RecurrentDynamicsModel.load(path) if kind == "learned" else load_safe_policy(path)
        results[argument] = ["loaded", ""]
    except BaseException as error:
        results[argument] = [type(error).__name__, str(error)]
print(json.dumps(results))
"""


def _learned_file(tmp_path, name, change=None, weights=None):
    model = RecurrentDynamicsModel(4, 1, hidden_size=8, history=2)
    path = model.save(tmp_path / name)
    payload = torch.load(path, weights_only=True)
    if change is not None:
        payload["metadata"].update(change)
    if weights is not None:
        weights(payload["state_dict"])
    torch.save(payload, path)
    return path


def test_declared_sizes_are_checked_before_allocating(files, tmp_path):
    """A 1.5 KB file declaring hidden_size 8000 (1.3 GB) or 100000 (120 GB), or a policy.json declaring two
    8000-wide layers over 16-wide weights, fails with WeightsError naming the file under a 512 MiB limit."""
    huge = _learned_file(tmp_path, "huge.pt", {"hidden_size": 100_000})
    large = _learned_file(tmp_path, "large.pt", {"hidden_size": 8000})
    wide = _tampered(files["export"], tmp_path, lambda d: d["policy_kwargs"].update(
        net_arch={"pi": [8000, 8000], "vf": [8000, 8000]}))
    arguments = [f"learned:{huge}", f"learned:{large}", f"policy:{wide}"]
    run = subprocess.run([sys.executable, "-c", _LOAD_UNDER_A_MEMORY_LIMIT, *arguments], capture_output=True,
                         text=True, timeout=300, env=SUBPROCESS_ENV)
    assert run.returncode == 0, run.stderr[-3000:]
    results = json.loads(run.stdout.strip().splitlines()[-1])
    for argument, path, field in ((arguments[0], huge, "hidden_size"), (arguments[1], large, "hidden_size"),
                                  (arguments[2], wide / "policy.pt", "net_arch")):
        kind, message = results[argument]
        assert kind == "WeightsError", results
        assert str(path) in message and field in message, message


def test_learned_weights_with_nan_or_bad_metadata_are_refused(tmp_path):
    nan = _learned_file(tmp_path, "nan.pt", weights=lambda s: s["head.0.weight"].fill_(float("nan")))
    with pytest.raises(WeightsError, match=r"nan\.pt: tensor 'head\.0\.weight' holds NaN"):
        RecurrentDynamicsModel.load(nan)
    inf = _learned_file(tmp_path, "inf.pt", weights=lambda s: s["x_std"].fill_(float("inf")))
    with pytest.raises(WeightsError, match=r"inf\.pt: tensor 'x_std' holds NaN or infinite"):
        RecurrentDynamicsModel.load(inf)
    for change, field in (({"num_layers": "2"}, "num_layers"), ({"cell": "rnn"}, "cell"), ({"nx": 0}, "nx"),
                          ({"history": True}, "history")):
        path = _learned_file(tmp_path, f"{field}.pt", change)
        with pytest.raises(WeightsError, match=rf"{field}\.pt: metadata field {field} must be"):
            RecurrentDynamicsModel.load(path)
    deeper = _learned_file(tmp_path, "deeper.pt", {"num_layers": 3})
    with pytest.raises(WeightsError, match=r"deeper\.pt does not fit its metadata .*num_layers=3.*missing tensors"):
        RecurrentDynamicsModel.load(deeper)


# -- commands ------------------------------------------------------------------------------------------------------
def _snapshot(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_train_reference_writes_to_the_run_folder_and_leaves_the_package_alone(tmp_path):
    before = _snapshot(REFERENCE_DIR)
    run = subprocess.run([sys.executable, "-m", "soppi_gym.train_reference", "env=inverted_pendulum",
                          "total_timesteps=64", "algo_kwargs={n_steps: 64, batch_size: 32, n_epochs: 1}",
                          "eval_episodes=1", "progress=false"],
                         cwd=tmp_path, env=SUBPROCESS_ENV, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert _snapshot(REFERENCE_DIR) == before and not (REFERENCE_DIR / "inverted_pendulum").exists()
    run_dir = tmp_path / "logs" / "train_reference" / "inverted_pendulum_0"
    assert sb3_files.is_safe_export(run_dir) and (run_dir / "vecnormalize.npz").is_file()
    assert "package's shipped reference is unchanged (install=true replaces it)" in run.stdout
    # installing (what install=true does, here into a scratch folder) copies the export, never a pickle
    target = install_reference(run_dir, "pendulum", tmp_path / "pkg")
    assert sorted(p.name for p in target.iterdir()) == ["policy.json", "policy.pt", "train_result.json",
                                                         "vecnormalize.npz"]
    assert SB3Agent.load(target).obs_rms is not None


def test_the_converter_command_writes_an_export(files, tmp_path):
    run = subprocess.run([sys.executable, "-m", "soppi_gym.convert_sb3", str(files["legit"]), str(tmp_path / "out")],
                         env=SUBPROCESS_ENV, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "RuntimeWarning" not in run.stderr and "policy.json" in run.stdout
    observations = np.random.default_rng(1).normal(size=(32, 3))
    np.testing.assert_array_equal(SB3Agent.load(tmp_path / "out").predict(observations)[0],
                                  SB3Agent.load(files["export"]).predict(observations)[0])
