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
from its predicted start displaced as drawn (the push moved with the object, as a closed
loop runs it), and counted as drifted when it settles more than 1 cm or 5 degrees from
its predicted pose, which is when a closed loop would look for a way on. Prints the drift
rate per push and the drifts per plan execution.

With `--out FILE`, each problem's row is kept as it is done, and a run with the same
settings carries on where an interrupted one stopped.
"""

from __future__ import annotations

import dataclasses
import json
import statistics
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
import tyro

from pushplan import Plan, Problem, plan
from pushplan.actions.pushes import closed_loop, run_planned
from pushplan.execution.loop import ExecutionConfig, execute_plan
from pushplan.geometry.poses import GoalRegion
from pushplan.sim.perturb import Perturbation, displaced, real_world

PERTURBATION = Perturbation(friction=0.3, mass=0.2, com=0.01, pose=0.005)
MODES = ("open loop", "closed loop", "robust + closed loop")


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
    drifted, before, drift = 0, planned.start_pose, ExecutionConfig()
    for push in planned.pushes:
        for _ in range(draws):
            factors = PERTURBATION.draw(rng)
            world = real_world(planned.problem.scene, factors)
            world.settle_at(displaced(before, factors), cfg.settle_time)
            run_planned(world, closed_loop(world, push.push, before, cfg.dt), push.periods, cfg.dt, cfg.settle_time)
            drifted += world.object_pose() not in GoalRegion(push.pose, drift.drift_m, drift.drift_deg)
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
        **{k: (v.success_rate, v.replans, v.repairs, v.replan_time_s + v.repair_time_s) for k, v in modes.items()},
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
    out: Path | None = None,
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
    out: JSON-lines file that keeps each problem's row as it is done; a run with the same
        settings skips the problems it already holds (an interrupted run resumes).
    """
    paths = suite_problems(problems)
    job, first = (drift_problem, draws) if drift_only else (one_problem, executions)
    settings = {"drift_only": drift_only, "runs": first, "robust": robust, "time_limit": time_limit, "pushes": pushes}
    rows = saved_rows(out, settings)
    with ProcessPoolExecutor(workers) as pool:
        futures = {
            pool.submit(job, path, first, robust, time_limit, pushes): path for path in paths if path.stem not in rows
        }
        for future in as_completed(futures):
            stem = futures[future].stem
            rows[stem] = json.loads(json.dumps(future.result()))  # tuples as lists, as read back
            if out is not None:
                with out.open("a") as file:
                    file.write(json.dumps({"problem": stem, "settings": settings, **rows[stem]}) + "\n")
            print(row_line(stem, rows[stem], drift_only), flush=True)
    table = [rows[path.stem] for path in paths]
    if drift_only:
        print(f"{'plan':<8} {'drift rate':>10} {'drifts per execution':>21}")
        for name in ("plain", "robust"):
            drifted, runs = (sum(r[name][i] for r in table) for i in (1, 2))
            print(f"{name:<8} {drifted / max(runs, 1):>10.1%} {drifted / (len(table) * draws):>21.2f}")
        return
    print(f"{'mode':<22} {'success':>8} {'replans':>8} {'replans/execution':>18} {'repairs':>8} {'planning [s]':>13}")
    for mode in MODES:
        rate = statistics.mean(r[mode][0] for r in table)
        replans, repairs, seconds = (sum(r[mode][i] for r in table) for i in (1, 2, 3))
        runs = len(table) * executions
        print(f"{mode:<22} {rate:>8.0%} {replans:>8d} {replans / runs:>18.2f} {repairs:>8d} {seconds / runs:>13.1f}")


def saved_rows(out: Path | None, settings: dict) -> dict[str, dict]:
    """The rows `out` already holds for a run with these `settings`, by problem."""
    if out is None or not out.exists():
        return {}
    rows = {}
    for line in out.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line cut off by a killed run: that problem runs again
        if row.pop("settings") == settings:
            rows[row.pop("problem")] = row
    return rows


def row_line(stem: str, row: dict, drift_only: bool) -> str:
    if drift_only:
        return f"{stem}: " + ", ".join(f"{k} planned {v[0]}, {v[1]}/{v[2]} pushes drifted" for k, v in row.items())
    modes = ", ".join(f"{k} {row[k][0]:.0%} ({row[k][1]} replans, {row[k][2]} repairs)" for k in MODES)
    return f"{stem}: planned {row['planned']}, {modes}"


if __name__ == "__main__":
    tyro.cli(main)
