"""End-to-end smoke tests of the shipped commands, in subprocesses (tiny budgets)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_demo_writes_metrics_and_plot(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "soppi_gym.demo", "--num-samples", "32", "--horizon", "10", "--seconds", "0.2",
         "--output", str(tmp_path)],
        capture_output=True, text=True, check=True, cwd=ROOT, timeout=300,
    )
    assert "mse_theta" in result.stdout and "SOPPI" in result.stdout
    png = tmp_path / "cartpole_swingup.png"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(metrics) == {"mppi", "soppi"} and metrics["mppi"]["mse_theta"] > 0
    assert metrics["soppi"]["svgd_repulsive_step_newton"] > 0 and "repulsive term" in result.stdout


def test_demo_rejects_bad_arguments():
    result = subprocess.run([sys.executable, "-m", "soppi_gym.demo", "--seconds", "-1"], capture_output=True,
                            text=True, cwd=ROOT, timeout=120)
    assert result.returncode != 0 and "--seconds" in result.stderr


def test_benchmark_prints_a_table_and_json_lines():
    result = subprocess.run(
        [sys.executable, "benchmarks/control_step.py", "--sizes", "16", "--horizon", "5", "--repeats", "3",
         "--planners", "mppi", "soppi_m1", "stein_mpc_score", "svg_mppi_score", "pytorch_mppi"],
        capture_output=True, text=True, check=True, cwd=ROOT, timeout=300,
    )
    records = [json.loads(line) for line in result.stdout.splitlines() if line.startswith("{")]
    assert [r["planner"] for r in records] == ["mppi", "soppi_m1", "stein_mpc_score", "svg_mppi_score", "pytorch_mppi"]
    assert all(r["K"] == 16 and r["horizon"] == 5 and r["ms_median"] > 0 for r in records)
    assert all(r["peak_rss_mb"] > 50 for r in records)  # a process with torch loaded
    assert set(records[1]["split_ms"]) == {"rollout", "gradient", "kernel", "weighting"}
    assert "ratio mppi / pytorch_mppi at K=16" in result.stdout


def test_rollout_benchmark_prints_throughput_overhead_and_gradient_sources():
    result = subprocess.run(
        [sys.executable, "benchmarks/rollout.py", "--num-samples", "8", "--horizon", "4", "--repeats", "1"],
        capture_output=True, text=True, check=True, cwd=ROOT, timeout=300,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    records = {r["case"]: r for r in map(json.loads, filter(lambda x: x.startswith("{"), result.stdout.splitlines()))}
    assert {"python_loop", "rollout_1_thread", "mppi_step_1_thread", "soppi_finite_difference", "soppi_learned"} <= set(
        records
    )
    assert all(r["ms"] > 0 for r in records.values())
    assert "target: 1-thread rollout >= 0.90 x loop throughput" in result.stdout


def test_gpu_benchmark_runs_on_the_cpu_for_a_smoke_check():
    result = subprocess.run(
        [sys.executable, "benchmarks/gpu.py", "--device", "cpu", "--sizes", "32", "--repeats", "1", "--horizon", "5"],
        capture_output=True, text=True, check=True, cwd=ROOT, timeout=300,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    records = [json.loads(line) for line in result.stdout.splitlines() if line.startswith("{")]
    assert [r["case"] for r in records] == ["mppi", "soppi_m1", "soppi_m1_binned"]
    assert all(r["ms"] > 0 and r["K"] == 32 for r in records)


@pytest.mark.slow
def test_full_demo_runs():
    subprocess.run([sys.executable, "-m", "soppi_gym.demo"], check=True, cwd=ROOT, timeout=600)
