"""The report's episode lengths (runs of different configured lengths are never one row; runs the env ended
early are) and its compute table (training env steps and seconds, model steps and ms per control step)."""

import copy
import json

import numpy as np
import pytest
from hydra import compose, initialize_config_module

from soppi_gym.experiments.app import execute_run
from soppi_gym.experiments.report import (
    compute_table,
    configured_steps,
    episode_cell,
    group_runs,
    load_runs,
    run_compute,
    run_steps,
    write_report,
)
from soppi_gym.experiments.report_figures import sample_count_families
from soppi_gym.experiments.results import RunRecord, write_json_atomic

POINT_MASS = ["agent=mppi", "env=point_mass_obstacle", "agent.num_samples=16", "agent.horizon=6", "progress=false"]
CARTPOLE = ["agent.horizon=5", "progress=false"]


def _run(overrides, folder):
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides)
    return execute_run(cfg, folder).record


def _line(text, start):
    return next(line for line in text.splitlines() if line.startswith(start))


def _cells(line):
    return [c.strip() for c in line.split("|")[1:-1]]


@pytest.fixture(scope="module")
def lengths_sweep(tmp_path_factory):
    """Point-mass runs (the env's own limit: 80 steps of 0.1 s): seeds 0–3 configured to 80 steps three ways
    (null, 80, and 100, which the env's TimeLimit cuts to 80; seed 3 collides and ends early), and two runs of
    40 steps."""
    root = tmp_path_factory.mktemp("lengths")
    for seed, steps in ((0, "null"), (1, "80"), (2, "100"), (3, "null")):
        _run([*POINT_MASS, f"seed={seed}", f"episode_steps={steps}"], root / f"run_{seed}")
    for seed in (0, 1):
        _run([*POINT_MASS, f"seed={seed}", "episode_steps=40"], root / f"short_{seed}")
    return root


def test_runs_of_one_configured_length_are_one_row_and_other_lengths_are_rows_of_their_own(lengths_sweep):
    """Old code: four rows (episode_steps null, 80, 100 split apart, though all ran the env's 80 steps), no
    length in the table, and nothing said that a run ended early."""
    runs, problems = load_runs(lengths_sweep)
    assert not problems and len(runs) == 6
    rows = group_runs(runs)
    assert len(rows) == 2, [r.label for r in rows]
    assert {configured_steps(r) for r in runs} == {80, 40}
    full = next(r for r in rows if r.label.endswith(", 80 steps"))
    short = next(r for r in rows if r.label.endswith(", 40 steps"))
    assert len(full.runs) == 4 and len(short.runs) == 2 and full.task != short.task
    taken = {int(r["seed"]): run_steps(r) for r in full.runs}
    early = [steps for steps in taken.values() if steps < 80]
    assert len(early) == 1 and taken[3] == early[0], taken  # the premise: seed 3 collides (metrics.collided)
    assert next(r for r in full.runs if r["seed"] == 3)["metrics"]["collided"] == 1.0

    text = write_report(lengths_sweep, figures=False).read_text()
    assert "6 complete runs in 2 rows" in text and "duplicate" not in text
    header = _cells(_line(text, "| Run | n |"))
    cells = _cells(_line(text, f"| {full.label} |"))
    assert header[-1] == "episode"
    assert cells[-1] == f"80 steps (8 s); 1 of 4 ended early (mean {early[0]} steps)"
    # the early run is averaged in with the rest: its length pulls the row's mean down
    lengths = [float(run_steps(r)) for r in full.runs]
    mean, std = np.mean(lengths), np.std(lengths, ddof=1)
    assert cells[header.index("length")] == f"{mean:.2f} ± {std:.2f}"
    assert _cells(_line(text, f"| {short.label} |"))[-1] == "40 steps (4 s)"
    assert f"- {full.label}: episode_steps=100 is longer than the env's step limit, so those runs ran 80 steps" in text


def test_a_comparison_of_rows_of_different_lengths_says_so(lengths_sweep):
    rows = group_runs(load_runs(lengths_sweep)[0])
    full, short = (next(r.label for r in rows if r.label.endswith(suffix)) for suffix in (", 80 steps", ", 40 steps"))
    text = write_report(lengths_sweep, comparisons=[[full, short]], figures=False).read_text()
    assert f"| {full} vs {short} (episode lengths differ: 80 vs 40 steps) | Welch p |" in text


def test_the_configured_length_is_the_episode_steps_cut_to_the_envs_limit(lengths_sweep):
    record = load_runs(lengths_sweep)[0][0]

    def with_config(episode_steps, **env):
        run = copy.deepcopy(record)
        run["config"]["episode_steps"] = episode_steps
        run["config"]["env"].update(env)
        return run

    assert configured_steps(with_config(None)) == 80  # the registered TimeLimit
    assert configured_steps(with_config(1000)) == 80
    assert configured_steps(with_config(30)) == 30
    assert configured_steps(with_config(None, kwargs={"max_episode_steps": 200})) == 200  # gym.make's own limit
    assert configured_steps(with_config(150, kwargs={"max_episode_steps": 200})) == 150
    # an unregistered "module:Env" id: no limit known, and the module is not imported (no code runs)
    assert configured_steps(with_config(None, id="no_such_module_anywhere:Env")) is None
    assert configured_steps(with_config(12, id="no_such_module_anywhere:Env")) == 12
    # without a known limit, null and 80 are not known to be one length: two rows, each saying its length
    unknown = [with_config(None, id="no_such_module_anywhere:Env"), with_config(80, id="no_such_module_anywhere:Env")]
    unknown[1]["seed"] = unknown[0]["seed"] + 1
    rows = group_runs(unknown)
    assert sorted(r.label.rsplit(", ", 1)[1] for r in rows) == ["80 steps", "the env's own episode length"]
    steps = run_steps(record)
    assert episode_cell(next(r for r in rows if r.episode_steps is None)) == (
        f"ran {steps} steps ({steps * record['dt']:.4g} s), no step limit known")


@pytest.fixture(scope="module")
def compute_sweep(tmp_path_factory):
    """Cart-pole runs of 3 steps: MPPI and SOPPI at K = 8 and 16 (H = 5), and an SB3 PPO policy, two seeds each;
    records as the app wrote them before records carried ``compute`` (the field is taken out again)."""
    from stable_baselines3 import PPO

    from soppi_gym.envs.cartpole_swingup import CartPoleSwingUpEnv

    root = tmp_path_factory.mktemp("compute")
    model = root / "ppo.zip"
    PPO("MlpPolicy", CartPoleSwingUpEnv(), n_steps=64, batch_size=32, device="cpu").save(model)
    for seed in (0, 1):
        for agent in ("mppi", "soppi"):
            for k in (8, 16):
                _run([f"agent={agent}", f"agent.num_samples={k}", *CARTPOLE, "episode_steps=3", f"seed={seed}"],
                     root / "runs" / f"{agent}_{k}_{seed}")
        _run(["agent=sb3", f"agent.path={model}", "agent.trust_pickle=true", "episode_steps=3", "progress=false",
              f"seed={seed}"], root / "runs" / f"sb3_{seed}")
    for path in (root / "runs").rglob("result.json"):  # an older record: no compute field
        record = json.loads(path.read_text())
        record.pop("compute", None)
        write_json_atomic(path, record)
    return root / "runs"


def test_every_row_shows_its_compute_from_records_without_the_compute_field(compute_sweep):
    """Old code: no compute table, and no episode length in the summary."""
    runs, problems = load_runs(compute_sweep)
    assert not problems and len(runs) == 10 and not any(r.get("compute") for r in runs)
    text = write_report(compute_sweep, figures=False).read_text()
    assert "## Compute per row" in text and "Model steps: the dynamics-model steps" in text
    rows = {r.label: r for r in group_runs(runs)}
    header = _cells(_line(text, "| Run | training env steps |"))
    assert header == ["Run", "training env steps", "training s", "model steps / control step", "ms / control step"]
    table = text.split("## Compute per row")[1]
    for label, row in rows.items():
        cells = _cells(_line(table, f"| {label} |"))
        ms = [r["metrics"]["ms_per_step"] for r in row.runs]
        mean, std = (float(x) for x in cells[4].split(" ± "))  # (3 significant digits, or 2 decimals from 10 on)
        assert mean == pytest.approx(np.mean(ms), abs=0.01) and std == pytest.approx(np.std(ms, ddof=1), abs=0.01)
        if row.agent == "sb3":
            assert cells[:4] == [label, "–", "–", "0"]  # training unknown in an old record; a policy rolls out no model
        else:
            assert cells[:4] == [label, "0", "0", str(row.num_samples * 5)]  # K·H, nothing trained
        summary = _cells(_line(text, f"| {label} | 2 |"))
        assert summary[-1] == "3 steps (0.06 s)"


def _with_compute(run, seed_seconds):
    run = copy.deepcopy(run)
    if run["agent"] == "sb3":
        run["compute"] = {"train_env_steps": 64, "train_seconds": seed_seconds[run["seed"]],
                          "model_steps_per_control_step": 0}
    else:
        k, h = run["planner_config"]["num_samples"], run["planner_config"]["horizon"]
        run["compute"] = {"train_env_steps": 0, "train_seconds": 0.0, "model_steps_per_control_step": k * h}
    return run


def test_the_compute_table_reads_the_records_compute_field(compute_sweep):
    """Records of the app with the ``compute`` object hand-built in (as the app writes it from issue 18 on)."""
    seconds = {0: 1.5, 1: 2.5}
    runs = [_with_compute(run, seconds) for run in load_runs(compute_sweep)[0]]
    assert run_compute(next(r for r in runs if r["agent"] == "sb3"))["train_env_steps"] == 64
    rows = group_runs(runs)
    lines = compute_table(rows)
    sb3 = _cells(next(line for line in lines if line.startswith("| SB3")))
    assert sb3[1:4] == ["64", "2.000 ± 0.707", "0"]  # training seconds differ by seed: mean ± std
    for row in rows:
        if row.agent != "sb3":
            cells = _cells(next(line for line in lines if line.startswith(f"| {row.label} |")))
            assert cells[1:4] == ["0", "0", f"{row.num_samples * 5}"]
    # a row whose runs only partly carry the field says how many it knows
    mixed = [r for r in runs if r["agent"] != "sb3" or r["seed"] == 0]
    mixed += [r for r in load_runs(compute_sweep)[0] if r["agent"] == "sb3" and r["seed"] == 1]
    sb3 = _cells(next(line for line in compute_table(group_runs(mixed)) if line.startswith("| SB3")))
    assert sb3[1:4] == ["64 (1 of 2 runs)", "1.500 (1 of 2 runs)", "0"]


@pytest.mark.skipif("compute" not in RunRecord.__dataclass_fields__,
                    reason="the record schema does not carry `compute` yet (issue 18's app change)")
def test_the_report_of_records_with_the_compute_field(compute_sweep, tmp_path):
    seconds = {0: 1.5, 1: 2.5}
    for i, run in enumerate(load_runs(compute_sweep)[0]):
        record = _with_compute({k: v for k, v in run.items() if k != "_path"}, seconds)
        write_json_atomic(tmp_path / f"r{i}" / "result.json", json.loads(json.dumps(record)))
    text = write_report(tmp_path, figures=False).read_text()
    assert "Skipped" not in text
    assert _cells(_line(text.split("## Compute per row")[1], "| SB3"))[1:4] == ["64", "2.000 ± 0.707", "0"]


def test_the_metric_vs_k_lines_never_join_rows_of_different_lengths(compute_sweep, tmp_path):
    """Old code: MPPI at 3 and at 4 steps were one line of the metric-vs-K figure, two points at each K."""
    for k in (8, 16):
        _run(["agent=mppi", f"agent.num_samples={k}", *CARTPOLE, "episode_steps=4"], tmp_path / f"mppi4_{k}")
    rows = group_runs([r for r in load_runs(compute_sweep)[0] + load_runs(tmp_path)[0] if r["agent"] == "mppi"])
    families = sample_count_families(rows)
    assert sorted(families) == ["mppi, H=5, 3 steps", "mppi, H=5, 4 steps"]
    for name, members in families.items():
        assert sorted(r.num_samples for r in members) == [8, 16]
        assert {r.episode_steps for r in members} == {int(name.rsplit(", ", 1)[1].split()[0])}
