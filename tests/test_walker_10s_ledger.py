"""results/walker_10s/ledger.py: the committed ledger of finished runs that lets the 10-s walker sweep span
sessions. Real app runs (a tiny cart-pole MPPI) make the records; the ledger must add each once, skip only runs
of the same identity, and refuse a record that contradicts it."""

import importlib.util
import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_module

from soppi_gym.envs.defaults import cartpole_swingup as cartpole_defaults
from soppi_gym.experiments.app import run_experiment

REPO = Path(__file__).resolve().parents[1]
TINY = ["agent=mppi", "agent.num_samples=8", "agent.horizon=5", "episode_steps=3", "progress=false"]


def _load_ledger_module():
    spec = importlib.util.spec_from_file_location("walker_10s_ledger", REPO / "results" / "walker_10s" / "ledger.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


ledger = _load_ledger_module()


def _run(runs: Path, name: str, overrides: list[str]) -> Path:
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides)
    folder = runs / "cartpole_swingup" / name
    run_experiment(cfg, folder)
    return folder / "result.json"


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    paths = [_run(runs, f"seed{seed}", [*TINY, f"seed={seed}"]) for seed in (0, 1)]
    return runs, paths


def _copy_runs(two_runs, tmp_path):
    runs, paths = two_runs
    copy = tmp_path / "runs"
    for path in paths:
        target = copy / path.relative_to(runs)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(path.read_text())
    return copy


def test_update_adds_each_finished_run_once_and_sorted(two_runs, tmp_path):
    runs = _copy_runs(two_runs, tmp_path)
    path = tmp_path / "finished_runs.jsonl"
    assert ledger.update(runs, path) == 2
    assert ledger.update(runs, path) == 0  # the same records again: nothing new
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert [(e["env"], e["label"], e["seed"]) for e in lines] == [
        ("cartpole_swingup", "MPPI H=5, K=8, update=noise", 0), ("cartpole_swingup", "MPPI H=5, K=8, update=noise", 1)]
    record = json.loads((runs / "cartpole_swingup" / "seed0" / "result.json").read_text())
    assert lines[0]["metrics"] == record["metrics"] and lines[0]["identity_hash"] == record["identity_hash"]
    assert "series" not in lines[0]  # the ledger keeps what the tables need, not the per-step series
    # the records may go (a fresh checkout has none): the ledger keeps the runs
    for result in runs.rglob("result.json"):
        result.unlink()
    assert ledger.update(runs, path) == 0 and len(ledger.read_ledger(path)) == 2


def test_holds_matches_the_identity_the_app_would_give_the_run(two_runs, tmp_path):
    runs = _copy_runs(two_runs, tmp_path)
    path = tmp_path / "finished_runs.jsonl"
    ledger.update(runs, path)
    assert ledger.holds([*TINY, "seed=0", "hydra.launcher.n_jobs=1"], path)  # hydra.* overrides do not count
    assert not ledger.holds([*TINY, "seed=2"], path)
    assert not ledger.holds([*TINY, "seed=0", "agent.noise_sigma=2.0"], path)  # other settings: run it
    assert not ledger.holds([*TINY, "seed=0"], tmp_path / "missing.jsonl")


def test_holds_needs_the_same_planner_config_not_only_the_identity(two_runs, tmp_path, monkeypatch):
    # a value the task's Python defaults fill in (the config leaves λ null) changes no identity, yet another run
    runs = _copy_runs(two_runs, tmp_path)
    path = tmp_path / "finished_runs.jsonl"
    ledger.update(runs, path)
    before = ledger.fingerprint_of([*TINY, "seed=0"])
    monkeypatch.setitem(cartpole_defaults.EVERY_PLANNER, "temperature", 5.0)
    after = ledger.fingerprint_of([*TINY, "seed=0"])
    assert after[0] == before[0] and after[1] != before[1]
    assert not ledger.holds([*TINY, "seed=0"], path)


def test_has_exits_2_on_any_failure_not_1(tmp_path, monkeypatch, capsys):
    # exit 1 tells run.sh "not held: run it"; a bad override or an unreadable ledger must stop the sweep instead
    assert ledger.main(["has", *TINY, "agent=no_such_agent"]) == 2
    assert "error" in capsys.readouterr().err
    bad = tmp_path / "finished_runs.jsonl"
    bad.write_text("not json\n")
    monkeypatch.setattr(ledger, "LEDGER", bad)
    assert ledger.main(["has", *TINY, "seed=0"]) == 2


def test_update_refuses_a_record_whose_metrics_differ_from_the_ledgers_run(two_runs, tmp_path):
    runs = _copy_runs(two_runs, tmp_path)
    path = tmp_path / "finished_runs.jsonl"
    ledger.update(runs, path)
    before = path.read_text()
    result = runs / "cartpole_swingup" / "seed0" / "result.json"
    record = json.loads(result.read_text())
    held_mse_x = record["metrics"]["mse_x"]
    record["metrics"]["mse_x"] = held_mse_x + 1.0  # the same run, other numbers: the code's arithmetic changed
    result.write_text(json.dumps(record))
    with pytest.raises(ledger.LedgerError, match="other metrics"):
        ledger.update(runs, path)
    assert path.read_text() == before
    record["metrics"]["mse_x"] = held_mse_x
    record["metrics"]["ms_per_step"] += 5.0  # wall-clock alone never reproduces: not a contradiction
    result.write_text(json.dumps(record))
    assert ledger.update(runs, path) == 0


def test_update_refuses_another_identity_for_a_held_run_and_a_second_config_in_a_row(two_runs, tmp_path):
    runs = _copy_runs(two_runs, tmp_path)
    path = tmp_path / "finished_runs.jsonl"
    ledger.update(runs, path)
    other = tmp_path / "other"
    _run(other, "seed0", [*TINY, "seed=0", "agent.noise_sigma=2.0"])  # the same label and seed, another σ
    with pytest.raises(ledger.LedgerError, match=r"identity .* differ in \['agent'\]"):
        ledger.update(other, path)
    _run(other / "new", "seed5", [*TINY, "seed=5", "agent.noise_sigma=2.0"])  # a new seed, the row's other σ
    (other / "cartpole_swingup").rename(tmp_path / "moved")  # leave only seed 5's record
    with pytest.raises(ledger.LedgerError, match="a row holds one config"):
        ledger.update(other, path)
    assert len(ledger.read_ledger(path)) == 2


def test_update_refuses_another_planner_config_for_a_held_run_and_other_episode_steps_in_a_row(two_runs, tmp_path):
    runs = _copy_runs(two_runs, tmp_path)
    path = tmp_path / "finished_runs.jsonl"
    ledger.update(runs, path)
    result = runs / "cartpole_swingup" / "seed0" / "result.json"
    record = json.loads(result.read_text())
    record["planner_config"]["temperature"] = 5.0  # the same identity, another Python-filled λ
    result.write_text(json.dumps(record))
    with pytest.raises(ledger.LedgerError, match="planner config"):
        ledger.update(runs, path)
    other = tmp_path / "other"
    _run(other, "seed7", [*TINY, "seed=7", "episode_steps=2"])  # a new seed of the row, shorter episodes
    with pytest.raises(ledger.LedgerError, match=r"differ in \['episode_steps'\]\): a row holds one config"):
        ledger.update(other, path)
    assert len(ledger.read_ledger(path)) == 2


def test_update_leaves_out_a_damaged_record_and_rejects_a_damaged_ledger(two_runs, tmp_path, capsys):
    runs = _copy_runs(two_runs, tmp_path)
    (runs / "cartpole_swingup" / "seed1" / "result.json").write_text('{"status": "comp')  # killed mid-write
    path = tmp_path / "finished_runs.jsonl"
    assert ledger.update(runs, path) == 1
    assert "left out" in capsys.readouterr().err
    path.write_text(path.read_text() + "not json\n")
    with pytest.raises(ledger.LedgerError, match="not a ledger entry"):
        ledger.read_ledger(path)


def test_summary_reports_no_test_where_the_difference_does_not_vary():
    """Old code: a difference equal on every seed (SE = 0) printed a zero-width CI and an MDD of 0, and a metric
    missing from a ledger row raised KeyError."""
    spec = importlib.util.spec_from_file_location("walker_10s_summary", REPO / "results" / "walker_10s" / "summary.py")
    summary = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(summary)
    base = {s: {"walking_time": 10.0, "distance": 20.0 + s, "fell": 0.0, "stairs_climbed": 6.0, "ms_per_step": 1.0}
            for s in range(4)}
    other = {s: {**m, "walking_time": 9.0, "distance": m["distance"] + 0.1 * s * s} for s, m in base.items()}
    del other[3]["fell"]
    rows = {"SOPPI K=64": other, "MPPI K=64": base}
    lines = summary.comparisons(rows)
    walking = next(line for line in lines if "walking_time" in line)
    assert walking.split("|")[4:9] == [" -1 ", " – ", " – ", " – ", " – "]
    distance = next(line for line in lines if "distance" in line)
    assert "[" in distance and " – |" not in distance.split("|")[5]
    assert any("| 3 | 9 | – |" in line for line in summary.per_seed(rows))  # the missing fell shown as –
