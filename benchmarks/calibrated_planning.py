"""Planning on the calibrated model, executing on the world it was calibrated on.

    python benchmarks/calibrated_planning.py [--problems 10] [--draws 20] [--pushes 10]
        [--max-evaluations 300] [--time-limit 120] [--closed-loop] [--workers 1] [--only NAME ...]

Problems of the benchmark suite (`--problems` of them, spread over its sorted list as in
benchmarks/robustness.py), planned with `two-level-paper` (as benchmarks/robustness.py's
figures). Each is planned once on the nominal model; then, for each draw (friction
+-30%, mass +-20%, centre of mass within 1 cm, start within 5 mm and 5 mrad; seed 0 and
the draw's index, as `execute` draws its trials), `--pushes` random finger pushes are
recorded on the drawn world (as benchmarks/calibration.py records them), calibration
fits the model to them, the problem is planned again on the calibrated model (its
friction, finger friction, mass and centre of mass, `com_offset`), and both plans are
executed on fresh copies of that same world (drawn from the nominal problem), open loop (and with
`--closed-loop` also closed loop). Prints, per problem and in all, the success rates
before and after calibration (and the closed loop's replans per execution).
"""

from __future__ import annotations

import dataclasses
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import tyro

from calibration import recorded
from pushplan import Plan, Problem
from pushplan.execution.calibrate import calibrate, fitted_scene
from pushplan.execution.loop import ExecutionConfig, execute_live
from pushplan.execution.report import TrialResult
from pushplan.execution.robot_io import SimulatedRobot
from pushplan.planning.registry import plan_with
from pushplan.sim.perturb import drawn_world
from robustness import PERTURBATION, SUITE, suite_problems

PLANNER = "two-level-paper"


def executed(planned: Plan, problem: Problem, trial: int, closed_loop: bool) -> TrialResult:
    """`planned` executed on draw `trial`'s world (seed 0) of the nominal `problem`, open or closed loop.

    The world is drawn from `problem`, not from `planned.problem`: a calibrated plan's problem is
    the calibrated model, and a world drawn from it would not be the one the records came from.
    """
    world, _ = drawn_world(problem, PERTURBATION, 0, trial)
    robot = SimulatedRobot(world, planned.problem.planner.settle_time)
    cfg = ExecutionConfig(trials=1, seed=0, closed_loop=closed_loop, workers=1)
    return execute_live(planned, robot, cfg, trial=trial)


def outcomes(planned: Plan, problem: Problem, trial: int, closed_loop: bool) -> list:
    """[open-loop success] or [open-loop success, closed-loop success, closed-loop replans]."""
    row = [executed(planned, problem, trial, False).success]
    if closed_loop:
        closed = executed(planned, problem, trial, True)
        row += [closed.success, closed.replans]
    return row


def one_problem(path: Path, draws: int, pushes: int, max_evaluations: int, time_limit: float, closed_loop: bool):
    """Per draw: (calibrated factors, outcomes of the nominal plan, outcomes of the calibrated plan)."""
    loaded = Problem.load(path)
    problem = dataclasses.replace(loaded, planner=dataclasses.replace(loaded.planner, time_limit=time_limit))
    nominal = plan_with(PLANNER, problem, workers=1)
    rows = []
    for trial in range(draws):
        records, factors = recorded(problem, trial, pushes)
        fit = calibrate(problem, records, max_evaluations=max_evaluations)
        scene = fitted_scene(problem.scene, fit)
        calibrated = plan_with(PLANNER, dataclasses.replace(problem, scene=scene), workers=1)
        true = (factors.friction, factors.finger_friction, factors.mass)
        found = (fit.factors.friction, fit.factors.finger_friction, fit.factors.mass)
        before = outcomes(nominal, problem, trial, closed_loop)
        after = outcomes(calibrated, problem, trial, closed_loop) if calibrated.success else [False] * len(before)
        rows.append((true, found, nominal.success, calibrated.success, before, after))
        print(
            f"{path.stem} draw {trial}: true x"
            + "/x".join(f"{v:.2f}" for v in true)
            + " fitted x"
            + "/x".join(f"{v:.2f}" for v in found)
            + f"; planned {nominal.success}/{calibrated.success}; before {before}, after {after}",
            flush=True,
        )
    return path.stem, rows


def main(
    problems: int = 10,
    draws: int = 20,
    pushes: int = 10,
    max_evaluations: int = 300,
    time_limit: float = 120.0,
    closed_loop: bool = False,
    workers: int = 1,
    only: list[str] | None = None,
) -> None:
    """Args:
    problems: How many problems of the suite.
    draws: Perturbed worlds per problem (each calibrated and planned for).
    pushes: Random pushes recorded on each world for its calibration.
    max_evaluations: The most simulations of the record per fit.
    time_limit: Planning budget [s], nominal and calibrated.
    closed_loop: Also execute closed loop (success, replans).
    workers: Problems run at once, in worker processes.
    only: These problems of the suite (file names without .toml) instead of `--problems`.
    """
    paths = [SUITE / f"{name}.toml" for name in only] if only else suite_problems(problems)
    jobs = [(p, draws, pushes, max_evaluations, time_limit, closed_loop) for p in paths]
    table = []
    with ProcessPoolExecutor(workers) as pool:
        for stem, rows in pool.map(one_problem, *zip(*jobs, strict=True)):
            table += [(stem, before, after) for *_, before, after in rows]
    columns = ["open-loop success"] + (["closed-loop success", "replans/execution"] if closed_loop else [])
    print("problem | " + " | ".join(f"{c} before / after" for c in columns))
    for stem in [p.stem for p in paths] + ["all"]:
        mine = [r for r in table if stem in ("all", r[0])]
        cells = []
        for i, name in enumerate(columns):
            b, a = (statistics.mean(float(r[k][i]) for r in mine) for k in (1, 2))
            cells.append(f"{b:.2f} / {a:.2f}" if name.startswith("replans") else f"{b:.0%} / {a:.0%}")
        print(f"{stem} | " + " | ".join(cells))


if __name__ == "__main__":
    tyro.cli(main)
