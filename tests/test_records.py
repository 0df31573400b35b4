"""Trustworthy records: run identity (no silent reuse), the record schema (writer and readers), damaged and
duplicate records in the report, provenance, sweep progress across processes."""

import copy
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from hydra import compose, initialize_config_module

import soppi_gym
from soppi_gym.agents import reference
from soppi_gym.agents.reference import REFERENCE_DIR
from soppi_gym.envs.mujoco_tasks import SHIPPED_WALKER_DYNAMICS
from soppi_gym.envs.panda_push import SHIPPED_PUSH_DYNAMICS
from soppi_gym.experiments.app import execute_run, run_experiment, run_fingerprint
from soppi_gym.experiments.identity import code_version, run_identity, select_run_dir
from soppi_gym.experiments.report import load_runs, write_report
from soppi_gym.experiments.results import RecordError, RunRecord, load_result, write_json_atomic, write_result
from soppi_gym.report import main as report_main

REPO = Path(__file__).resolve().parents[1]
TINY = ["agent=mppi", "agent.num_samples=16", "agent.horizon=5", "progress=false"]


def _compose(overrides):
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def _cli(args, cwd, timeout=300):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "soppi_gym", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def clean_record(tmp_path_factory):
    """A real record of a tiny cart-pole run."""
    folder = tmp_path_factory.mktemp("clean")
    return run_experiment(_compose([*TINY, "episode_steps=4"]), folder)


# -- 1. run identity ----------------------------------------------------------------------------------------------
def test_a_changed_run_never_reuses_an_old_record(tmp_path):
    """Old code: the second command logged "skipping" and left the first run's record beside the second's
    .hydra/config.yaml."""
    first = _cli(["agent=mppi", "episode_steps=6", "agent.num_samples=32", "agent.horizon=5", "progress=false"],
                 tmp_path)
    second = _cli(["agent=mppi", "episode_steps=3", "agent.num_samples=16", "agent.horizon=5", "progress=false"],
                  tmp_path)
    assert first.returncode == 0 and second.returncode == 0, second.stderr[-2000:]
    assert "skipping" not in second.stderr + second.stdout
    logs = tmp_path / "logs" / "mppi"
    folders = sorted(p.name for p in logs.iterdir())
    assert folders == ["cartpole_swingup_0", "cartpole_swingup_0_1"]
    for folder, k, steps in (("cartpole_swingup_0", 32, 6), ("cartpole_swingup_0_1", 16, 3)):
        record = load_result(logs / folder / "result.json")
        hydra_config = yaml.safe_load((logs / folder / ".hydra" / "config.yaml").read_text())
        assert record["config"]["agent"]["num_samples"] == hydra_config["agent"]["num_samples"] == k
        assert len(record["series"]["t"]) == steps == hydra_config["episode_steps"]
    third = _cli(["agent=mppi", "episode_steps=3", "agent.num_samples=16", "agent.horizon=5", "progress=false"],
                 tmp_path)
    assert third.returncode == 0 and "skipping" in third.stderr + third.stdout  # the same run again: skipped
    assert sorted(p.name for p in logs.iterdir()) == folders


def test_run_experiment_compares_the_resolved_planner_config_and_diverts(tmp_path):
    cfg = _compose([*TINY, "episode_steps=3"])
    first = execute_run(cfg, tmp_path / "run")
    assert not first.skipped and first.run_dir == tmp_path / "run"
    assert first.record["identity"] == run_identity(cfg) and first.record["identity_hash"]
    assert execute_run(cfg, tmp_path / "run").skipped
    # same composed config, another resolved planner config (a changed default): a new folder, not a skip
    record = json.loads((tmp_path / "run" / "result.json").read_text())
    record["planner_config"]["temperature"] = 123.0
    (tmp_path / "run" / "result.json").write_text(json.dumps(record))
    second = execute_run(cfg, tmp_path / "run")
    assert not second.skipped and second.run_dir == tmp_path / "run_1"
    # a record of another package version is rerun too
    other = run_identity(cfg, version="0.0.1")
    assert select_run_dir(tmp_path / "run", other) == tmp_path / "run_2"


EXPERIMENT = """# @package _global_
name: mine
episode_steps: {steps}
progress: false
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      agent: mppi
      agent.num_samples: 16
      agent.horizon: 5
      seed: 0,1
"""


def test_a_sweep_with_changed_settings_gets_new_folders_and_redoes_null_metrics(tmp_path):
    """Old code: a sweep rerun after its experiment file changed skipped every job (same folder names)."""
    experiment = tmp_path / "confs" / "experiment" / "mine.yaml"
    experiment.parent.mkdir(parents=True)
    experiment.write_text(EXPERIMENT.format(steps=3))
    args = ["--config-dir", str(tmp_path / "confs"), "+experiment=mine"]
    assert _cli(args, tmp_path).returncode == 0
    sweep = tmp_path / "multirun" / "mine"
    records = sorted(sweep.rglob("result.json"))
    assert len(records) == 2
    damaged = json.loads(records[0].read_text())
    damaged["metrics"]["mse_x"] = None  # a NaN metric, as JSON stores it: not a finished run
    records[0].write_text(json.dumps(damaged))
    again = _cli(args, tmp_path)
    assert again.returncode == 0
    assert (again.stderr + again.stdout).count("skipping") == 1
    assert load_result(records[0])["metrics"]["mse_x"] is not None  # redone in place
    experiment.write_text(EXPERIMENT.format(steps=4))  # a setting outside the folder names changes
    changed = _cli(args, tmp_path)
    assert changed.returncode == 0 and "skipping" not in changed.stderr + changed.stdout
    names = sorted(p.parent.name for p in sweep.rglob("result.json"))
    assert names == sorted([*[p.parent.name for p in records], *[f"{p.parent.name}_1" for p in records]])
    for path in sweep.rglob("result.json"):
        hydra_config = yaml.safe_load((path.parent / ".hydra" / "config.yaml").read_text())
        assert load_result(path)["config"]["episode_steps"] == hydra_config["episode_steps"]
    assert "sweep finished: 2 jobs, 2 ran, 0 skipped, 0 failed" in changed.stderr + changed.stdout


def test_a_bad_path_fails_even_when_an_old_record_exists(tmp_path):
    """Old code: the rerun found result.json and exited 0 without looking at agent.path."""
    from stable_baselines3 import PPO

    from soppi_gym.envs.cartpole_swingup import CartPoleSwingUpEnv

    model_path = tmp_path / "model.zip"
    PPO("MlpPolicy", CartPoleSwingUpEnv(), n_steps=64, batch_size=32, device="cpu").save(model_path)
    cfg = _compose(["agent=sb3", f"agent.path={model_path}", "agent.trust_pickle=true", "episode_steps=2",
                    "progress=false"])
    run_experiment(cfg, tmp_path / "run")
    model_path.unlink()
    with pytest.raises(ValueError, match="does not exist"):
        run_experiment(cfg, tmp_path / "run")


def test_provenance_of_an_installed_copy_is_not_the_users_repository(tmp_path):
    """Old code: a package copied into site-packages inside the user's git repo recorded the user's commit."""
    user_repo = tmp_path / "user"
    site = user_repo / ".venv" / "site-packages"
    shutil.copytree(Path(soppi_gym.__file__).parent, site / "soppi_gym",
                    ignore=shutil.ignore_patterns("__pycache__", "assets"))
    git = ["git", "-C", str(user_repo), "-c", "user.email=u@example.com", "-c", "user.name=u"]
    subprocess.run([*git, "init", "-q"], check=True)
    (user_repo / "notes.txt").write_text("the user's project\n")
    subprocess.run([*git, "add", "notes.txt"], check=True)
    subprocess.run([*git, "commit", "-qm", "user commit"], check=True)
    code = ("import json; from soppi_gym.experiments.identity import code_version; "
            "print(json.dumps(code_version()))")
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(site)},
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    provenance = json.loads(out.stdout.strip().splitlines()[-1])
    assert provenance["git"] is None and provenance["soppi_gym"]
    if (REPO / ".git").exists():  # this checkout records its own commit
        assert code_version()["git"]


# -- 2. the schema, damaged and duplicate records -----------------------------------------------------------------
def _set(path, value):
    def mutate(record):
        node = record
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return mutate


def _delete(path):
    def mutate(record):
        node = record
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
    return mutate


DAMAGES = {  # name: (mutation, the field the error must name)
    "missing seed": (_delete(["seed"]), "seed"),
    "missing label": (_delete(["label"]), "label"),
    "missing config": (_delete(["config"]), "config"),
    "missing metrics": (_delete(["metrics"]), "metrics"),
    "status partial": (_set(["status"], "running"), "status"),
    "metrics null": (_set(["metrics"], None), "metrics"),
    "metrics str": (_set(["metrics"], "1.0"), "metrics"),
    "metrics list": (_set(["metrics"], [1.0]), "metrics"),
    "config null": (_set(["config"], None), "config"),
    "config without agent": (_delete(["config", "agent"]), "config.agent"),
    "agent without name": (_delete(["config", "agent", "name"]), "config.agent"),
    "config without env": (_delete(["config", "env"]), "config.env"),
    "label int": (_set(["label"], 3), "label"),
    "label empty": (_set(["label"], " "), "label"),
    "label list": (_set(["label"], ["MPPI"]), "label"),
    "first_actions str": (_set(["first_actions"], "garbage"), "first_actions"),
    "first_actions list": (_set(["first_actions"], [1, 2]), "first_actions"),
    "first_actions entry": (_set(["first_actions", "0"], {"actions": "x"}), "first_actions.0"),
    "first_actions ragged": (_set(["first_actions", "0", "weights"], [1.0]), "first_actions.0"),
    "first_actions bad weights": (_set(["first_actions", "0", "weights"], "w"), "first_actions.0.weights"),
    "seed str": (_set(["seed"], "abc"), "seed"),
    "seed float": (_set(["seed"], 4.7), "seed"),
    "seed bool": (_set(["seed"], True), "seed"),
    "seed null": (_set(["seed"], None), "seed"),
    "state ragged": (lambda r: r["series"]["state"].__setitem__(1, [1.0]), "series.state"),
    "state str": (lambda r: r["series"]["state"].__setitem__(0, "abc"), "series.state"),
    "series str": (_set(["series"], "x"), "series"),
    "series lengths": (lambda r: r["series"]["t"].pop(), "series"),
    "series scalar": (_set(["series", "cost"], 3.0), "series.cost"),
    "mse true": (_set(["metrics", "mse_x"], True), "metrics.mse_x"),
    "mse negative": (_set(["metrics", "mse_x"], -1.0), "metrics.mse_x"),
    "mse null": (_set(["metrics", "mse_theta"], None), "metrics.mse_theta"),
    "mse str": (_set(["metrics", "mse_x"], "0.5"), "metrics.mse_x"),
    "mse list": (_set(["metrics", "mse_x"], [0.5]), "metrics.mse_x"),
    "settling negative": (_set(["metrics", "ts_x_0.5"], -2.0), "metrics.ts_x_0.5"),
    "ms_per_step null": (_set(["metrics", "ms_per_step"], None), "metrics.ms_per_step"),
    "dt zero": (_set(["dt"], 0.0), "dt"),
    "dt str": (_set(["dt"], "0.02"), "dt"),
    "initial_state length": (_set(["initial_state"], [0.0]), "initial_state"),
    "episode_steps str": (_set(["config", "episode_steps"], "4"), "config.episode_steps"),
    "agent mismatch": (_set(["agent"], "soppi"), "agent"),
    "planner_config str": (_set(["planner_config"], "x"), "planner_config"),
    "unknown field": (_set(["surprise"], 1), "surprise"),
    "wall negative": (_set(["wall_seconds"], -1.0), "wall_seconds"),
}


@pytest.mark.parametrize("name", sorted(DAMAGES))
def test_the_schema_names_the_damaged_field(clean_record, name):
    mutate, field = DAMAGES[name]
    record = json.loads(json.dumps(clean_record))
    mutate(record)
    with pytest.raises(RecordError) as error:
        RunRecord.from_dict(record, "r.json")
    assert error.value.field == field and "r.json" in str(error.value)


def test_the_writer_refuses_what_the_reader_would(tmp_path, clean_record):
    record = copy.deepcopy(clean_record)
    record["metrics"]["mse_x"] = float("nan")  # JSON stores it as null: not a finished run
    with pytest.raises(RecordError, match=r"metrics\.mse_x"):
        write_result(tmp_path / "result.json", record)
    assert not (tmp_path / "result.json").exists()
    (tmp_path / "inf.json").write_text(json.dumps(clean_record).replace('"mse_x": ', '"mse_x": Infinity, "x": ', 1))
    with pytest.raises(RecordError):
        load_result(tmp_path / "inf.json")


def test_the_report_skips_damaged_records_and_counts_duplicates_once(tmp_path, clean_record):
    """Old code: 9 damaged records crashed the report, 3 aborted it naming no file, 11 were averaged."""
    root = tmp_path / "sweep"
    values = {0: 1.0, 1: 2.0, 2: 4.0}
    for seed, value in values.items():
        record = copy.deepcopy(clean_record)
        record.update(seed=seed)
        record["metrics"]["mse_x"] = value
        write_json_atomic(root / f"clean_{seed}" / "result.json", record)
    shutil.copytree(root / "clean_0", root / "clean_0_copy")  # a duplicate of (row, seed 0)
    for i, name in enumerate(sorted(DAMAGES)):
        record = json.loads(json.dumps(clean_record))
        record.update(seed=10 + i)
        DAMAGES[name][0](record)
        write_json_atomic(root / f"damaged_{i:02d}" / "result.json", record)
    (root / "torn" / "result.json").parent.mkdir()
    (root / "torn" / "result.json").write_text('{"status": "comp')
    runs, problems = load_runs(root)
    assert len(runs) == 4 and len(problems) == len(DAMAGES) + 1
    text = write_report(root, figures=True).read_text()
    assert f"Skipped {len(DAMAGES) + 1} unusable record(s)" in text
    for i, name in enumerate(sorted(DAMAGES)):
        line = next(line for line in text.splitlines() if f"damaged_{i:02d}" in line)
        assert f"field '{DAMAGES[name][1]}'" in line, (name, line)
    assert "Ignored 1 duplicate record(s)" in text and "3 complete runs in 1 rows" in text
    row = next(line for line in text.splitlines() if line.startswith(f"| {clean_record['label']} |"))
    cells = [c.strip() for c in row.split("|")[1:-1]]
    assert cells[1] == "3"
    mean, std = np.mean(list(values.values())), np.std(list(values.values()), ddof=1)
    assert cells[2] == f"{mean:.3f} ± {std:.3f}"


def test_report_compare_with_an_unknown_label_exits_non_zero_naming_the_labels(tmp_path, clean_record, capsys):
    """Old code: exit 0 and a "(missing row: …)" line."""
    write_json_atomic(tmp_path / "r" / "result.json", clean_record)
    assert report_main([str(tmp_path), "--compare", "nope", clean_record["label"], "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "'nope'" in err and clean_record["label"] in err
    assert report_main([str(tmp_path), "--no-figures"]) == 0


def test_the_joblib_sweep_counts_its_jobs_and_summarises_failures(tmp_path):
    """Jobs in parallel processes report to one count. Old code: every line said "[1 done …]" (each worker
    counted alone) and no summary was printed."""
    result = _cli(["-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", *TINY, "episode_steps=0,3",
                   "seed=0,1", "name=pool"], tmp_path)
    out = result.stdout + result.stderr
    assert result.returncode != 0
    assert "[4 jobs:" in out and "[1 jobs:" in out
    assert "sweep finished: 4 jobs, 2 ran, 0 skipped, 2 failed" in out
    assert out.count("failed: ") >= 2 and "episode_steps must be a positive integer" in out
    assert len(list((tmp_path / "multirun" / "pool").rglob("result.json"))) == 2  # the two good jobs ran


# -- review findings: no stale or lost record -----------------------------------------------------------------------
def test_a_rerun_under_changed_defaults_is_its_own_row_not_a_duplicate(tmp_path):
    cfg = _compose([*TINY, "episode_steps=3"])
    execute_run(cfg, tmp_path / "run")
    record = json.loads((tmp_path / "run" / "result.json").read_text())
    record["planner_config"]["temperature"] = 123.0  # as if a tuned default had changed since
    (tmp_path / "run" / "result.json").write_text(json.dumps(record))
    assert execute_run(cfg, tmp_path / "run").run_dir == tmp_path / "run_1"
    text = write_report(tmp_path, figures=False).read_text()
    assert "duplicate" not in text and "2 complete runs in 2 rows" in text
    # overwrite=true replaces this run's record, never the one of other settings
    again = execute_run(_compose([*TINY, "episode_steps=3", "overwrite=true"]), tmp_path / "run")
    assert again.run_dir == tmp_path / "run_1" and not again.skipped
    assert json.loads((tmp_path / "run" / "result.json").read_text())["planner_config"]["temperature"] == 123.0


def test_an_infinite_setting_is_not_the_default(tmp_path):
    """Old code: prior_sigma=inf ("no prior") was stored as null and skipped as the default run (prior = σ)."""
    base = ["agent=stein_mpc", "agent.num_samples=8", "agent.horizon=3", "episode_steps=2", "progress=false"]
    execute_run(_compose(base), tmp_path)
    infinite = execute_run(_compose([*base, "agent.prior_sigma=inf"]), tmp_path)
    assert not infinite.skipped and infinite.run_dir == tmp_path.with_name(f"{tmp_path.name}_1")
    assert infinite.record["planner_config"]["prior_sigma"] == "inf"
    assert infinite.record["config"]["agent"]["prior_sigma"] == "inf"


def test_a_damaged_record_of_other_settings_is_never_overwritten(tmp_path):
    cfg = _compose([*TINY, "episode_steps=2"])
    execute_run(cfg, tmp_path / "run")
    record = json.loads((tmp_path / "run" / "result.json").read_text())
    record["schema_version"] = 99  # a record of a newer soppi_gym
    record["identity"]["episode_steps"] = 7
    (tmp_path / "run" / "result.json").write_text(json.dumps(record))
    assert execute_run(cfg, tmp_path / "run").run_dir == tmp_path / "run_1"
    assert json.loads((tmp_path / "run" / "result.json").read_text())["schema_version"] == 99
    legacy = {k: v for k, v in record.items() if k not in ("identity", "schema_version")}
    legacy["config"] = {k: v for k, v in record["config"].items() if k != "seed"}  # no seed to derive one from
    (tmp_path / "legacy" / "result.json").parent.mkdir()
    (tmp_path / "legacy" / "result.json").write_text(json.dumps(legacy))
    assert select_run_dir(tmp_path / "legacy", run_identity(cfg)) == tmp_path / "legacy_1"


def test_a_retrained_file_at_the_same_path_is_another_run(tmp_path):
    weights = tmp_path / "model.pt"
    weights.write_bytes(b"one")
    config = {"agent": {"name": "soppi", "gradient_weights": str(weights)}, "env": {"name": "e"}, "seed": 0}
    first = run_identity(config)
    weights.write_bytes(b"two")
    assert run_identity(config) != first and first["files"]["gradient_weights"]


WALKER_TINY = ["env=walker2d", "agent.num_samples=4", "agent.horizon=2", "episode_steps=1", "progress=false"]


def test_the_task_default_assets_an_agent_loads_are_in_its_identity(tmp_path):
    """Old code: the walker's shipped reference gait and learned gradient model (task defaults, named by no config
    key) were in no identity, so a retrained shipped model silently reused the old records."""
    mppi_config = _compose(["agent=mppi", *WALKER_TINY])
    mppi, _ = run_fingerprint(mppi_config)
    assert set(mppi["assets"]) == {"reference"}
    assert run_identity(mppi_config) != mppi  # the resolvers' view, before the agent is built
    assert mppi["assets"]["reference"] == run_identity(
        mppi_config, assets={"reference": REFERENCE_DIR / "walker2d"})["assets"]["reference"]
    soppi, _ = run_fingerprint(_compose(["agent=soppi", *WALKER_TINY]))
    assert set(soppi["assets"]) == {"reference", "gradient_weights"}
    assert soppi["assets"]["gradient_weights"] == run_identity(
        mppi_config, assets={"gradient_weights": SHIPPED_WALKER_DYNAMICS})["assets"]["gradient_weights"]
    # a file the config names is hashed once, under files
    named, _ = run_fingerprint(_compose(["agent=mppi", *WALKER_TINY, f"agent.reference={REFERENCE_DIR / 'walker2d'}"]))
    assert "assets" not in named and named["files"]["reference"] == mppi["assets"]["reference"]
    with pytest.raises(ValueError, match=r"assets\['reference'\]"):
        run_identity(mppi_config, assets={"reference": tmp_path / "missing"})


def test_a_retrained_shipped_reference_is_another_run(tmp_path, monkeypatch):
    """Old code: the second run logged "skipping" and returned the first gait's record."""
    shipped = tmp_path / "assets" / "walker2d"
    shutil.copytree(reference.REFERENCE_DIR / "walker2d", shipped)
    monkeypatch.setattr(reference, "REFERENCE_DIR", shipped.parent)
    cfg = _compose(["agent=mppi", *WALKER_TINY])
    first = execute_run(cfg, tmp_path / "run")
    assert not first.skipped and execute_run(cfg, tmp_path / "run").skipped
    policy = shipped / "policy.json"
    text = json.loads(policy.read_text())
    text["retrained"] = True  # another export at the same path (any byte changes the digest)
    policy.write_text(json.dumps(text))
    second = execute_run(cfg, tmp_path / "run")
    assert not second.skipped and second.run_dir == tmp_path / "run_1"
    assert second.record["identity"]["assets"] != first.record["identity"]["assets"]
    # the report shows both gaits, each its own row (old code: one row, the retrained gait's run a "duplicate")
    text = write_report(tmp_path, figures=False).read_text()
    assert "duplicate" not in text and "2 complete runs in 2 rows" in text


def test_records_are_readable_by_others_sharing_the_folder(tmp_path):
    path = write_json_atomic(tmp_path / "r.json", {"a": 1})
    assert path.stat().st_mode & 0o044  # group/other read, as the umask allows (mkstemp alone gives 0600)


def test_rendering_a_record_from_elsewhere_does_not_run_its_code(tmp_path, capsys):
    """Old code: a result.json whose env.kwargs held {_target_: builtins.print} printed when rendered."""
    from soppi_gym.experiments.app import check_untrusted_env_config
    from soppi_gym.experiments.render import main as render_main

    evil = {"id": "soppi_gym/Walker2dStairs-v0", "name": "walker2d_stairs",
            "kwargs": {"x": {"_target_": "builtins.print", "_args_": ["PWNED"]}}}
    with pytest.raises(ValueError, match="_target_"):
        check_untrusted_env_config(evil)
    with pytest.raises(ValueError, match="not a registered"):
        check_untrusted_env_config({"id": "os:system"})
    record = {"status": "complete", "label": "x", "seed": 0, "dt": 0.008, "metrics": {},
              "config": {"agent": {"name": "mppi"}, "env": evil}, "series": {"state": [[0.0] * 18]}}
    write_json_atomic(tmp_path / "result.json", record)
    with pytest.raises(ValueError, match="_target_"):
        render_main([str(tmp_path / "result.json"), "--frames", "1"])
    assert "PWNED" not in capsys.readouterr().out


def test_write_atomically_leaves_the_old_file_whole_when_writing_fails(tmp_path):
    from soppi_gym.core.files import write_atomically

    path = write_atomically(tmp_path / "sub" / "f.txt", lambda handle: handle.write("old"))
    assert path.read_text() == "old" and path.stat().st_mode & 0o044

    def fail(handle):
        handle.write("half")
        raise RuntimeError("killed mid-write")

    with pytest.raises(RuntimeError, match="killed"):
        write_atomically(path, fail)
    assert path.read_text() == "old" and sorted(p.name for p in path.parent.iterdir()) == ["f.txt"]
    write_atomically(path, lambda handle: handle.write(b"\x00new"), binary=True, mode=0o600)
    assert path.read_bytes() == b"\x00new" and path.stat().st_mode & 0o777 == 0o600


def test_an_export_is_hashed_by_the_files_its_loader_reads(tmp_path):
    """Old code: a config naming an export's policy.json hashed only that file (re-exported weights beside it were
    the same run), an SB3 zip's <stem>_vecnormalize.pkl was not hashed, and a folder's notes were."""
    export = tmp_path / "export"
    shutil.copytree(REFERENCE_DIR / "walker2d", export)
    config = {"agent": {"name": "sb3", "path": str(export / "policy.json")}, "env": {"name": "e"}, "seed": 0}
    folder_config = {**config, "agent": {"name": "sb3", "path": str(export)}}
    first, by_folder = run_identity(config), run_identity(folder_config)
    assert first["files"]["path"] == by_folder["files"]["path"]  # one export, however it is named
    (export / "CONVERSION.md").write_text("edited notes")
    (export / "train_result.json").write_text("{}")
    assert run_identity(config) == first and run_identity(folder_config) == by_folder
    (export / "policy.pt").write_bytes((export / "policy.pt").read_bytes() + b"\0")
    assert run_identity(config) != first and run_identity(folder_config) != by_folder
    # an SB3 zip, and a model file of another name: SB3's loader picks up the statistics beside either
    for name, statistics in (("ppo.zip", "ppo_vecnormalize.pkl"), ("policy.sb3", "policy.sb3_vecnormalize.pkl")):
        (tmp_path / name).write_bytes(b"model")
        alone = run_identity(named := {**config, "agent": {"name": "sb3", "path": str(tmp_path / name)}})
        (tmp_path / statistics).write_bytes(b"statistics")
        assert run_identity(named) != alone, name
    model = tmp_path / "ppo.zip"
    # statistics the config names itself: the ones beside the model are not read, so not hashed
    own = {**config, "agent": {"name": "sb3", "path": str(model), "vecnormalize": str(tmp_path / "mine.pkl")}}
    (tmp_path / "mine.pkl").write_bytes(b"mine")
    before = run_identity(own)
    (tmp_path / "ppo_vecnormalize.pkl").write_bytes(b"other statistics")
    assert run_identity(own) == before


def test_the_push_tasks_learned_model_is_in_its_identity():
    """Old code: the push task plans with the shipped learned model (soppi_gym/assets/dynamics/panda_push.pt),
    which no config key names: a rebuilt model reused the old records."""
    identity, _ = run_fingerprint(_compose(["agent=mppi", "env=panda_push", "agent.num_samples=4", "agent.horizon=2",
                                            "episode_steps=1", "progress=false"]))
    assert identity["assets"]["dynamics"] == run_identity(
        {"agent": {}, "env": {}, "seed": 0}, assets={"dynamics": SHIPPED_PUSH_DYNAMICS})["assets"]["dynamics"]
