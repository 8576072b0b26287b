"""Trials on the local process pool and on Ray: the same results, resumable, failures recorded."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

from conftest import hear_ctrl_c
from pushplan.cli import main
from pushplan.studies.experiments import (
    Executor,
    ExperimentConfig,
    Job,
    run_experiment,
    run_trial,
    run_trials,
    trial_problem,
)

pytestmark = pytest.mark.sim

ray = pytest.importorskip("ray")

# Trials capped by iterations, not time, so that every run of them is the same.
SMALL = ExperimentConfig(pushes=(4, 8), trials=1, time_limit=120.0, max_iterations=10)


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance for the module (run_trials leaves an instance it did not start running)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    yield
    ray.shutdown()


def without_timings(row: dict) -> dict:
    row = json.loads(json.dumps(row))
    row.pop("wall_time_s")
    for node in row["path"]:
        node.pop("time_s")
    return row


@pytest.mark.ray
def test_ray_writes_the_same_results_as_the_local_executor(tmp_path, local_ray):
    local = run_experiment(SMALL, tmp_path / "local", workers=2)
    on_ray = run_experiment(SMALL, tmp_path / "ray", workers=2, executor=Executor("ray"))
    assert sorted(local) == sorted(on_ray) == ["N04-t000", "N08-t000"]
    assert all(without_timings(local[k]) == without_timings(on_ray[k]) for k in local)
    assert all((tmp_path / "ray" / "plans" / f"{k}.json").exists() for k in on_ray)


@pytest.mark.ray
@pytest.mark.parametrize("kind", ["local", "ray"])
def test_a_trial_that_raises_is_retried_then_recorded_as_failed_and_a_rerun_tries_it_again(tmp_path, kind, local_ray):
    plans = str(tmp_path / "plans")
    good = Job("N04-t000", run_trial, ("N04-t000", 4, 0, trial_problem(SMALL, 4, 0), plans))
    bad = Job("broken", run_trial, ("broken", 4, 0, None, plans))  # no problem: planning raises
    rows = run_trials(tmp_path, {"kind": "test"}, [good, bad], workers=2, executor=Executor(kind))
    assert rows["N04-t000"]["success"] in (True, False) and "failed" not in rows["N04-t000"]
    assert rows["broken"]["failed"] and rows["broken"]["attempts"] == 3
    assert rows["broken"]["error"].startswith("AttributeError: 'NoneType' object has no attribute")
    totals = []
    rows = run_trials(tmp_path, {"kind": "test"}, [good, bad], 1, lambda _, total: totals.append(total), Executor(kind))
    assert totals[0] == 1 and rows["broken"]["failed"]


@pytest.mark.ray
def test_an_interrupted_ray_sweep_resumes_with_only_the_missing_trials(tmp_path, local_ray):
    out = tmp_path / "sweep"
    sweep_cfg = ExperimentConfig(pushes=(4, 8), trials=2, time_limit=120.0, max_iterations=10)
    args = ["experiment", "--out", str(out), "--pushes", "4", "8", "--trials", "2", "--time-limit", "120"]
    args += ["--max-iterations", "10", "--workers", "1", "--executor", "ray"]
    command = [sys.executable, "-m", "pushplan.cli", *args]
    errors = tmp_path / "stderr.txt"  # its first lines name the problem if the sweep does not end as Ctrl-C should
    with errors.open("w") as stderr:
        sweep = subprocess.Popen(command, stderr=stderr, preexec_fn=hear_ctrl_c)
    results = out / "results.jsonl"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and sweep.poll() is None:
        if results.exists() and results.read_text().count("\n") >= 1:
            break
        time.sleep(0.05)
    sweep.send_signal(signal.SIGINT)  # Ctrl-C
    assert sweep.wait(timeout=120) == 130, errors.read_text()[:2000]
    done_before = {json.loads(line)["key"] for line in results.read_text().splitlines()}
    assert 1 <= len(done_before) < 4
    totals = []
    rows = run_experiment(sweep_cfg, out, 2, lambda _, total: totals.append(total), Executor("ray"))
    assert totals[0] == 4 - len(done_before)
    assert len(rows) == 4 and not any(r.get("failed") for r in rows.values())


def test_an_address_without_the_ray_executor_is_refused(tmp_path, capsys):
    assert main(["experiment", "--out", str(tmp_path / "x"), "--address", "1.2.3.4:6379"]) == 2
    assert "--address needs --executor ray" in capsys.readouterr().err
