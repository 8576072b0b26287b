"""Plans against a wrong model: open loop, closed loop, and robust planning + closed loop.

    python benchmarks/robustness.py [--problems 10] [--executions 20] [--robust 4] [--workers 2]

Problems of the benchmark suite (`--problems` of them, evenly spread over its sorted list:
slides, turns, tips and flips of the polyflap and the box) are planned on the nominal
model, plainly and with robust push selection; each plan
is then executed on perturbed worlds (friction +-30%, mass +-20%, centre of mass within
1 cm, start pose within 5 mm and 5 mrad). Prints, per mode, the success rate and the
replans; targets: closed loop >= 95%, robust planning halving the replans.
"""

from __future__ import annotations

import dataclasses
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import tyro

from pushplan import Problem, plan
from pushplan.execution import ExecutionConfig, execute_plan
from pushplan.perturbation import Perturbation

PERTURBATION = Perturbation(friction=0.3, mass=0.2, com=0.01, pose=0.005)


SUITE = Path(__file__).parent / "suite"


def suite_problems(count: int) -> list[Path]:
    """`count` problem files evenly spread over the suite's sorted list."""
    files = sorted(SUITE.glob("*.toml"))
    return [files[round(i)] for i in np.linspace(0, len(files) - 1, min(count, len(files)))]


def one_problem(path: Path, executions: int, robust: int, time_limit: float) -> dict:
    problem = Problem.load(path)
    nominal = dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, time_limit=time_limit))
    cfg = nominal.planner
    index = problem.seed
    robust_problem = dataclasses.replace(nominal, planner=dataclasses.replace(cfg, robust=robust))
    plain, sturdy = plan(nominal, workers=1), plan(robust_problem, workers=1)
    run = ExecutionConfig(trials=executions, seed=index, workers=1)
    closed = dataclasses.replace(run, closed_loop=True)
    modes = {
        "open loop": execute_plan(plain, PERTURBATION, run),
        "closed loop": execute_plan(plain, PERTURBATION, closed),
        "robust + closed loop": execute_plan(sturdy, PERTURBATION, closed),
    }
    return {
        "planned": (plain.success, sturdy.success),
        **{k: (v["success_rate"], v["replans"]) for k, v in modes.items()},
    }


def main(
    problems: int = 10, executions: int = 20, robust: int = 4, workers: int = 2, time_limit: float = 120.0
) -> None:
    """Args:
    problems: How many problems of the suite.
    executions: Perturbed executions per plan and mode.
    robust: K, perturbed copies scoring each candidate in robust planning.
    workers: Problems run at once, in worker processes.
    time_limit: Planning budget [s].
    """
    paths = suite_problems(problems)
    problems = len(paths)
    with ProcessPoolExecutor(workers) as pool:
        rows = list(pool.map(one_problem, paths, *([value] * problems for value in (executions, robust, time_limit))))
    for path, row in zip(paths, rows, strict=True):
        print(
            f"{path.stem}: planned {row['planned']}, "
            + ", ".join(f"{k} {v[0]:.0%} ({v[1]} replans)" for k, v in row.items() if k != "planned")
        )
    print(f"{'mode':<22} {'success':>8} {'replans':>8} {'replans/execution':>18}")
    for mode in ("open loop", "closed loop", "robust + closed loop"):
        rate = statistics.mean(r[mode][0] for r in rows)
        replans = sum(r[mode][1] for r in rows)
        print(f"{mode:<22} {rate:>8.0%} {replans:>8d} {replans / (problems * executions):>18.2f}")


if __name__ == "__main__":
    tyro.cli(main)
