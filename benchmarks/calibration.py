"""Calibration's recovery of a perturbed world's parameters from 10 and from 30 recorded pushes.

    python benchmarks/calibration.py [--draws 10] [--max-evaluations 300] [--workers 1] [--first 0]

For each draw (friction +-30%, mass +-20%, centre of mass within 1 cm, as `execute`
draws them, seed 0), random pushes of the finger (SAMPLE RANDOM ACTIONS on the model,
10 cm beyond the object, the planner's speed, at most 1 s) are performed on the
perturbed world from wherever the object is, and recorded as `execute --record` does;
the object is put back at the start when it goes 12 cm from it or off a resting face. Calibration
then fits the first 10 and all 30 of them. Prints, per draw and record size, the error
of each fitted parameter and the outcome error per push (median cm / deg) on the model
before and after calibration. `--workers` fits that many draws at once, in processes
(the rows are printed in draw order whatever the number); `--first` starts at a later
draw, to split a run.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import tyro

from pushplan import Placement, Problem
from pushplan.actions import pushes as push_ops
from pushplan.execution.calibrate import RecordedPush, calibrate
from pushplan.execution.loop import observe_on
from pushplan.execution.robot_io import SimulatedRobot
from pushplan.sim.perturb import Factors, Perturbation, drawn_world
from pushplan.sim.world import World


def recorded(problem: Problem, trial: int, n: int) -> tuple[list[RecordedPush], Factors]:
    world, factors = drawn_world(problem, Perturbation(friction=0.3, mass=0.2, com=0.01), 0, trial)
    robot, model = SimulatedRobot(world, problem.planner.settle_time), World(problem.scene)
    rng = np.random.default_rng([0, trial, 2])
    cfg = problem.planner
    out: list[RecordedPush] = []
    centre = world.placement_pose(problem.start)[:2]
    while len(out) < n:
        before = robot.observe()
        if np.linalg.norm(before.pose[:2] - centre) > 0.12 or model.resting_face(before.pose) is None:
            world.settle_at(world.placement_pose(problem.start), cfg.settle_time)
            continue
        observe_on(model, before)
        sampled = push_ops.sample_pushes_inplace(model, before.pose, rng, 1, 0.1, cfg.push_speed, cfg.dt)
        if not sampled:
            continue
        push = sampled[0]
        periods = min(push.periods(cfg.dt), int(1.0 / cfg.dt))
        robot.perform(push, periods=periods, dt=cfg.dt)
        out.append(RecordedPush(len(out) + 1, before, push, periods, cfg.dt, robot.observe()))
    return out, factors


PROBLEM = Problem(start=Placement(0.0, 0.0, 0.0, "a"), seed=1)


def draw_rows(trial: int, max_evaluations: int) -> list[str]:
    """The table's rows of draw `trial`: its 30 pushes recorded, fitted from 10 and from 30."""
    pushes, factors = recorded(PROBLEM, trial, 30)
    rows = []
    for n in (10, 30):
        fit = calibrate(PROBLEM, pushes[:n], max_evaluations=max_evaluations)
        f = fit.factors
        com = np.linalg.norm(np.subtract(fit.com_shift_m, factors.com_shift)) * 1000
        b, a = fit.before, fit.after
        rows.append(
            f"{trial} {n:2d} | {f.friction - factors.friction:+.3f} | "
            f"{f.finger_friction - factors.finger_friction:+.3f} | {f.mass - factors.mass:+.3f} | "
            f"{com:.1f} | {b.median_cm:.2f}/{b.median_deg:.2f} | {a.median_cm:.2f}/{a.median_deg:.2f}"
            f"  (true x{factors.friction:.2f} x{factors.finger_friction:.2f} x{factors.mass:.2f}, "
            f"{np.linalg.norm(factors.com_shift) * 1000:.1f} mm; {fit.evaluations} evaluations)"
        )
    return rows


def main(draws: int = 10, max_evaluations: int = 300, workers: int = 1, first: int = 0) -> None:
    """Print the table for draws `first` to `first + draws - 1`, each fit with at most `max_evaluations` simulations."""
    print("draw pushes | friction err | finger friction err | mass err | CoM err [mm] | before cm/deg | after cm/deg")
    with ProcessPoolExecutor(workers) as pool:
        for rows in pool.map(draw_rows, range(first, first + draws), [max_evaluations] * draws):
            print("\n".join(rows), flush=True)


if __name__ == "__main__":
    tyro.cli(main)
