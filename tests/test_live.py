"""Executing through a robot's side: in process, over the protocol, and when that side fails."""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import json
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from conftest import easy_problem
from inprocess import pushplan
from pushplan.execution.loop import ExecutionConfig, execute_live, execute_plan, execute_remote
from pushplan.execution.protocol import RemoteRobot, serve
from pushplan.execution.report import TrialResult
from pushplan.execution.robot_io import SimulatedRobot
from pushplan.sim.perturb import Perturbation, drawn_world

pytestmark = pytest.mark.sim

PERTURBATION = "friction=0.3,mass=0.2,com=0.01,pose=0.01"


def without_times(result: TrialResult) -> dict:
    return {k: v for k, v in result.to_dict().items() if not k.endswith("time_s")}


@contextlib.contextmanager
def robot_sim(plan_file, *args: str):
    """`pushplan robot-sim` in its own process, on a free port; its address."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "pushplan.cli", "robot-sim", str(plan_file), "--port", "0", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert line.startswith("robot-sim: serving on "), line + proc.stderr.read()
        yield line.split()[-1], proc
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()
        proc.stderr.close()


def test_the_closed_loop_over_the_protocol_is_the_closed_loop_in_process(easy_plan, tmp_path):
    plan_file = tmp_path / "plan.json"
    easy_plan.save(plan_file)
    cfg = ExecutionConfig(trials=2, seed=3, closed_loop=True, workers=1, replan_time=60.0)
    local = execute_plan(easy_plan, Perturbation.parse(PERTURBATION), cfg)
    rows: list[dict] = []
    with robot_sim(plan_file, "--perturb", PERTURBATION, "--seed", "3", "--connections", "2") as (address, _):
        remote = execute_remote(easy_plan, address, cfg, record=rows.append)
    assert [without_times(r) for r in remote.per_trial] == [without_times(r) for r in local.per_trial]
    assert local.repairs + local.replans >= 1  # the draws drift: the whole loop ran
    pushes = [r for r in rows if r["kind"] == "push"]
    assert len(pushes) == sum(r.pushes_executed for r in remote.per_trial)
    for row in pushes:  # each push starts where the one before it left the object
        assert row["after"]["time"] > row["before"]["time"]
    for a, b in itertools.pairwise(pushes):
        if a["trial"] == b["trial"]:
            assert b["before"] == a["after"]


class Faulty(SimulatedRobot):
    """A simulated robot that fails one way: its second push, or the observation after it."""

    def __init__(self, world, settle_time, fault: str) -> None:
        super().__init__(world, settle_time)
        self.fault, self.pushes = fault, 0

    def observe(self):
        seen = super().observe()
        if self.pushes >= 2:
            if self.fault == "timeout":
                time.sleep(2.5)
            elif self.fault == "jump":
                seen.pose[0] += 0.5
            elif self.fault == "nan":
                seen.pose[2] = float("nan")
        return seen

    def perform(self, push, *, periods, dt):
        if self.fault == "push" and self.pushes >= 1:
            raise RuntimeError("gripper stalled")
        super().perform(push, periods=periods, dt=dt)
        self.pushes += 1


REASONS = {
    "timeout": ["no observation within 1.5 s", "no answer from the robot to 'observe' within 1.5 s"],
    "push": ["push 2 failed: gripper stalled", "the robot failed 'perform': gripper stalled"],
    "jump": ["the observed pose jumped"] * 2,  # by about the 0.5 m added (the object moved too)
    "nan": ["an observed pose is 7 finite numbers", "the robot failed 'observe': an observed pose is 7 finite numbers"],
}


@pytest.mark.parametrize("fault", sorted(REASONS))
@pytest.mark.parametrize("link", ["in process", "socket"])
def test_a_failing_robot_stops_execution_with_its_reason_and_a_complete_record(easy_plan, fault, link):
    assert len(easy_plan.pushes) >= 2
    problem = easy_plan.problem
    cfg = ExecutionConfig(closed_loop=True, robot_timeout=1.5)
    world, _ = drawn_world(problem, Perturbation(), 0, 0)
    robot = Faulty(world, problem.planner.settle_time, fault)
    rows: list[dict] = []
    if link == "in process":
        result = execute_live(easy_plan, robot, cfg, record=rows.append)
    else:
        ports: list[int] = []
        listening = threading.Event()
        server = threading.Thread(
            target=serve,
            args=(lambda hello: (robot, world.robot, {}),),
            kwargs={"connections": 1, "ready": lambda port: (ports.append(port), listening.set())},
            daemon=True,
        )
        server.start()
        assert listening.wait(10)
        remote = RemoteRobot(f"127.0.0.1:{ports[0]}", world.robot, timeout=1.5)
        result = execute_live(easy_plan, remote, cfg, record=rows.append)
        remote.close()
    reason = REASONS[fault][link == "socket"]
    assert result.stopped.startswith(reason), result.stopped
    if fault == "jump":
        assert float(result.stopped.split()[4]) == pytest.approx(0.5, abs=0.05)
    assert not result.success
    # The first push recorded in full, the second as failed (its outcome unseen), nothing after it.
    assert result.pushes_executed == (1 if fault == "push" else 2)
    assert [r["kind"] for r in rows] == ["push", "failed", "end"]
    assert rows[1]["reason"] == result.stopped and rows[1]["before"] == rows[0]["after"]
    assert rows[-1]["stopped"] == result.stopped
    # The result ends where the last good observation saw the object; nothing moved it after the failure.
    assert result.final_pose == rows[0]["after"]["pose"]
    if fault == "push":
        assert world.object_pose().tolist() == rows[0]["after"]["pose"]


def test_a_dropped_connection_stops_execution_with_its_reason(easy_plan, tmp_path):
    plan_file = tmp_path / "plan.json"
    easy_plan.save(plan_file)
    rows: list[dict] = []
    with robot_sim(plan_file) as (address, proc):

        def record(row: dict) -> None:
            rows.append(row)
            if row["kind"] == "push":
                proc.kill()  # the robot's side dies after its first push
                proc.wait()

        result = execute_remote(easy_plan, address, ExecutionConfig(trials=2, closed_loop=True), record=record)
    first, second = result.per_trial
    assert first.pushes_executed == 1 and "the robot closed the connection" in first.stopped
    assert second.pushes_executed == 0 and second.stopped.startswith("cannot reach the robot at")
    assert [r["kind"] for r in rows] == ["push", "failed", "end", "end"]
    assert result.success_rate == 0.0 and result.stopped == 2


def test_execute_records_every_push_and_refuses_a_robot_with_perturbations(easy_plan, tmp_path):
    plan_file, record = tmp_path / "plan.json", tmp_path / "pushes.jsonl"
    easy_plan.save(plan_file)
    run = ["execute", str(plan_file), "--trials", "2"]
    done = pushplan(*run, "--record", str(record))
    assert done.returncode == 0, done.stderr
    rows = [json.loads(line) for line in record.read_text().splitlines()]
    assert [r["kind"] for r in rows] == (["push"] * len(easy_plan.pushes) + ["end"]) * 2
    for row, planned in zip(rows, easy_plan.pushes, strict=False):  # unperturbed: each push ends where planned
        assert row["after"]["pose"] == planned.pose.tolist()
    refused = pushplan(*run, "--robot-address", "127.0.0.1:1", "--perturb", "mass=0.1")
    assert refused.returncode == 2 and refused.stderr.startswith("pushplan: error: --perturb is for simulated worlds")
    bad = pushplan(*run, "--robot-address", "nowhere")
    assert bad.returncode == 2 and "--robot-address must be HOST:PORT" in bad.stderr


def test_calibration_on_records_of_the_model_itself_returns_the_nominal_parameters(easy_plan, tmp_path):
    from pushplan.execution.calibrate import calibrate, read_records

    record = tmp_path / "pushes.jsonl"
    with record.open("w") as rows:
        execute_plan(
            easy_plan, Perturbation(), ExecutionConfig(trials=2), record=lambda row: rows.write(json.dumps(row) + "\n")
        )
    pushes, untouched = read_records(record, easy_plan.problem)
    assert len(pushes) == 2 * len(easy_plan.pushes) and untouched == []
    fit = calibrate(easy_plan.problem, pushes, max_evaluations=40)
    assert fit.before.median_cm < 0.05 and fit.before.median_deg < 0.5  # the model agrees with itself
    for name, factor in dataclasses.asdict(fit.factors).items():
        assert factor == pytest.approx(1.0, abs=0.05), name
    assert np.linalg.norm(fit.com_shift_m) < 0.003


def test_calibrate_writes_a_perturbed_worlds_centre_of_mass_and_the_calibrated_file_plans(tmp_path):
    from pushplan import Problem, plan
    from pushplan.cli import main

    plan_file, record, out = tmp_path / "plan.json", tmp_path / "pushes.jsonl", tmp_path / "calibrated.toml"
    found = plan(easy_problem(improve=0.0), workers=1)  # as found: three pushes, enough to see the centre of mass
    found.save(plan_file)
    with record.open("w") as rows:
        done = execute_plan(
            found,
            Perturbation(com=0.02),
            ExecutionConfig(trials=1, seed=3),
            record=lambda row: rows.write(json.dumps(row) + "\n"),
        )
    # The polyflap lies on flange a: its body x and y are the table's plane, where the pushes see the centre of mass.
    drawn = np.array(done.per_trial[0].factors["com_shift"])
    assert np.linalg.norm(drawn[:2]) > 0.01
    assert (
        main(["calibrate", str(record), "--problem", str(plan_file), "--out", str(out), "--max-evaluations", "40"]) == 0
    )
    written = np.array(Problem.load(out).scene.com_offset)
    assert np.linalg.norm(written[:2] - drawn[:2]) < 0.003  # 1.1 cm off at the nominal model
    quick = ["--planner.max-iterations", "3", "--workers", "1", "--out", str(tmp_path / "p")]  # it loads and plans
    assert main(["plan", "--problem", str(out), *quick]) in (0, 1) and (tmp_path / "p" / "plan.json").exists()


def test_calibrate_refuses_a_record_with_a_bad_row_and_names_it(easy_plan, tmp_path):
    plan_file, record = tmp_path / "plan.json", tmp_path / "pushes.jsonl"
    easy_plan.save(plan_file)
    rows: list[dict] = []
    execute_plan(easy_plan, Perturbation(), ExecutionConfig(trials=1), record=rows.append)
    rows[1]["after"]["pose"][0] = float("nan")
    record.write_text("".join(json.dumps(row) + "\n" for row in rows))
    run = ["calibrate", str(record), "--problem", str(plan_file)]
    out = tmp_path / "calibrated.toml"
    refused = pushplan(*run, "--out", str(out))
    assert refused.returncode == 2 and not out.exists()
    assert refused.stderr.startswith(f"pushplan: error: {record} row 2 is not a recorded push: an observed pose")
    record.write_text("")
    empty = pushplan(*run, "--out", str(out))
    assert empty.returncode == 2 and "has no recorded push" in empty.stderr and not out.exists()
