"""Plans against a wrong model: open loop, closed loop, and robust planning + closed loop.

    python benchmarks/robustness.py [--problems 10] [--executions 20] [--robust 4] [--pushes 8] [--workers 2]

Problems of the benchmark suite (`--problems` of them, evenly spread over its sorted list:
slides, turns, tips and flips of the polyflap and the box) are planned on the nominal
model, plainly and with robust push selection; each plan
is then executed on perturbed worlds (friction +-30%, mass +-20%, centre of mass within
1 cm, start pose within 5 mm and 5 mrad). Prints, per mode, the success rate and the
replans; targets: closed loop >= 95%, robust planning halving the replans.

    python benchmarks/robustness.py --drift-only [--draws 20]

is the quick look, with no execution and no replanning (no wall clock in it): each push
of the plain and of the robust plan is run `--draws` times on a fresh perturbed world,
from its predicted start displaced as drawn, and counted as drifted when it settles more
than 1 cm or 5 degrees from its predicted pose, which is when a closed loop would look
for a way on. Prints the drift rate per push and the drifts per plan execution.
"""

from __future__ import annotations

import dataclasses
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import tyro

from pushplan import Plan, Problem, plan
from pushplan.execution import ExecutionConfig, execute_plan, near
from pushplan.perturbation import Perturbation, displaced, real_world
from pushplan.pushes import run_planned

PERTURBATION = Perturbation(friction=0.3, mass=0.2, com=0.01, pose=0.005)


SUITE = Path(__file__).parent / "suite"


def suite_problems(count: int) -> list[Path]:
    """`count` problem files evenly spread over the suite's sorted list."""
    files = sorted(SUITE.glob("*.toml"))
    return [files[round(i)] for i in np.linspace(0, len(files) - 1, min(count, len(files)))]


def plans(path: Path, robust: int, time_limit: float, pushes: int) -> tuple[Plan, Plan]:
    """The problem at `path` planned on the nominal model, plainly and with robust push selection."""
    problem = Problem.load(path)
    settings = dataclasses.replace(problem.planner, time_limit=time_limit, pushes=pushes)
    nominal = dataclasses.replace(problem, planner=settings)
    robust_problem = dataclasses.replace(nominal, planner=dataclasses.replace(nominal.planner, robust=robust))
    return plan(nominal, workers=1), plan(robust_problem, workers=1)


def drifts(planned: Plan, draws: int) -> tuple[int, int]:
    """(pushes that drifted, pushes run): each push run `draws` times on a fresh perturbed world."""
    cfg = planned.problem.planner
    rng = np.random.default_rng(planned.problem.seed)
    drifted, before = 0, planned.start_pose
    for push in planned.pushes:
        for _ in range(draws):
            factors = PERTURBATION.draw(rng)
            world = real_world(planned.problem.scene, factors)
            world.settle_at(displaced(before, factors), cfg.settle_time)
            run_planned(world, push.push, push.periods, cfg.dt, cfg.settle_time)
            drifted += not near(world.object_pose(), push.pose, ExecutionConfig())
        before = push.pose
    return drifted, draws * len(planned.pushes)


def drift_problem(path: Path, draws: int, robust: int, time_limit: float, pushes: int) -> dict:
    plain, sturdy = plans(path, robust, time_limit, pushes)
    return {"plain": (plain.success, *drifts(plain, draws)), "robust": (sturdy.success, *drifts(sturdy, draws))}


def one_problem(path: Path, executions: int, robust: int, time_limit: float, pushes: int) -> dict:
    plain, sturdy = plans(path, robust, time_limit, pushes)
    index = plain.problem.seed
    run = ExecutionConfig(trials=executions, seed=index, workers=1)
    closed = dataclasses.replace(run, closed_loop=True)
    modes = {
        "open loop": execute_plan(plain, PERTURBATION, run),
        "closed loop": execute_plan(plain, PERTURBATION, closed),
        "robust + closed loop": execute_plan(sturdy, PERTURBATION, closed),
    }
    return {
        "planned": (plain.success, sturdy.success),
        **{
            k: (v["success_rate"], v["replans"], v["repairs"], v["replan_time_s"] + v["repair_time_s"])
            for k, v in modes.items()
        },
    }


def main(
    problems: int = 10,
    executions: int = 20,
    robust: int = 4,
    workers: int = 2,
    time_limit: float = 120.0,
    drift_only: bool = False,
    draws: int = 20,
    pushes: int = 8,
) -> None:
    """Args:
    problems: How many problems of the suite.
    executions: Perturbed executions per plan and mode.
    robust: K, perturbed copies scoring each candidate in robust planning.
    workers: Problems run at once, in worker processes.
    time_limit: Planning budget [s].
    drift_only: Only count the pushes that drift from their prediction (no execution, no replanning).
    draws: With --drift-only, perturbed worlds per push.
    pushes: N, candidate pushes per local-planner iteration, for both plans.
    """
    paths = suite_problems(problems)
    problems = len(paths)
    job, first = (drift_problem, draws) if drift_only else (one_problem, executions)
    with ProcessPoolExecutor(workers) as pool:
        rows = list(pool.map(job, paths, *([value] * problems for value in (first, robust, time_limit, pushes))))
    if drift_only:
        for path, row in zip(paths, rows, strict=True):
            counts = (f"{k} planned {v[0]}, {v[1]}/{v[2]} pushes drifted" for k, v in row.items())
            print(f"{path.stem}: " + ", ".join(counts))
        print(f"{'plan':<8} {'drift rate':>10} {'drifts per execution':>21}")
        for name in ("plain", "robust"):
            drifted, runs = (sum(r[name][i] for r in rows) for i in (1, 2))
            print(f"{name:<8} {drifted / max(runs, 1):>10.1%} {drifted / (problems * draws):>21.2f}")
        return
    for path, row in zip(paths, rows, strict=True):
        print(
            f"{path.stem}: planned {row['planned']}, "
            + ", ".join(f"{k} {v[0]:.0%} ({v[1]} replans, {v[2]} repairs)" for k, v in row.items() if k != "planned")
        )
    print(f"{'mode':<22} {'success':>8} {'replans':>8} {'replans/execution':>18} {'repairs':>8} {'planning [s]':>13}")
    for mode in ("open loop", "closed loop", "robust + closed loop"):
        rate = statistics.mean(r[mode][0] for r in rows)
        replans, repairs, seconds = (sum(r[mode][i] for r in rows) for i in (1, 2, 3))
        runs = problems * executions
        print(f"{mode:<22} {rate:>8.0%} {replans:>8d} {replans / runs:>18.2f} {repairs:>8d} {seconds / runs:>13.1f}")


if __name__ == "__main__":
    tyro.cli(main)
