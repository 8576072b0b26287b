"""The closed loop over the robot protocol against the closed loop in process, on the same draws.

    python benchmarks/live_protocol.py [--trials 6] [--seed 0]

Plans a short slide of the polyflap (6 cm, the suite's easy problem), executes it closed
loop on `--trials` perturbed worlds (friction +-30%, mass +-20%, centre of mass within
1 cm, start within 1 cm and 10 mrad) in process, then the same trials through
`pushplan robot-sim` in another process (JSON lines over local TCP), and prints whether
every trial's result is the same, and the protocol's overhead per push: the median, over
the same pushes, of the wall time from sending a push to having the pose after it
(`perform` then `observe`), through the socket minus in process.
"""

from __future__ import annotations

import dataclasses
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import tyro

from pushplan import Placement, PlannerConfig, Problem, plan
from pushplan.execution.loop import ExecutionConfig, execute_plan, execute_remote
from pushplan.execution.report import TrialResult
from pushplan.sim.perturb import Perturbation

PERTURBATION = "friction=0.3,mass=0.2,com=0.01,pose=0.01"


def main(trials: int = 6, seed: int = 0) -> None:
    cfg = dataclasses.replace(PlannerConfig(), max_iterations=80)
    problem = Problem(start=Placement(0.0, -0.06, 0.0, "a"), goal=Placement(0.0, 0.0, 0.0, "a"), planner=cfg, seed=1)
    planned = plan(problem, workers=1)
    execution = ExecutionConfig(trials=trials, seed=seed, closed_loop=True, workers=1, replan_time=60.0)
    local_rows: list[dict] = []
    local = execute_plan(planned, Perturbation.parse(PERTURBATION), execution, record=local_rows.append)
    with tempfile.TemporaryDirectory() as folder:
        plan_file = Path(folder) / "plan.json"
        planned.save(plan_file)
        server = subprocess.Popen(
            [sys.executable, "-m", "pushplan.cli", "robot-sim", str(plan_file), "--port", "0"]
            + ["--perturb", PERTURBATION, "--seed", str(seed), "--connections", str(trials)],
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            address = server.stdout.readline().split()[-1]
            remote_rows: list[dict] = []
            remote = execute_remote(planned, address, execution, record=remote_rows.append)
        finally:
            server.kill()
            server.wait()

    def same(a: TrialResult, b: TrialResult) -> bool:
        return a.end_row() == b.end_row() and a.factors == b.factors

    agree = [same(a, b) for a, b in zip(local.per_trial, remote.per_trial, strict=True)]
    pushes = [(a, b) for a, b in zip(local_rows, remote_rows, strict=True) if a["kind"] == "push"]
    overhead = [b["wall_s"] - a["wall_s"] for a, b in pushes]
    print(
        f"{sum(agree)} of {trials} trials the same over the protocol as in process "
        f"(success {local.success_rate:.0%}, {local.repairs} repairs, {local.replans} replans, "
        f"{len(pushes)} pushes)"
    )
    inside = statistics.median(a["wall_s"] for a, _ in pushes)
    through = statistics.median(b["wall_s"] for _, b in pushes)
    print(
        f"per push (perform + observe): in process median {inside * 1e3:.1f} ms, "
        f"over the protocol {through * 1e3:.1f} ms; "
        f"overhead median {statistics.median(overhead) * 1e3:.2f} ms"
    )


if __name__ == "__main__":
    tyro.cli(main)
