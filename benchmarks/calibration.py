"""Calibration's recovery of a perturbed world's parameters from 10 and from 30 recorded pushes.

    python benchmarks/calibration.py [--draws 3] [--max-evaluations 150]

For each draw (friction +-30%, mass +-20%, centre of mass within 1 cm, as `execute`
draws them, seed 0), random pushes of the finger (SAMPLE RANDOM ACTIONS on the model,
10 cm beyond the object, the planner's speed, at most 1 s) are performed on the
perturbed world from wherever the object is, and recorded as `execute --record` does;
the object is put back at the start when it leaves the workspace's middle. Calibration
then fits the first 10 and all 30 of them. Prints, per draw and record size, the error
of each fitted parameter and the outcome error per push (median cm / deg) on the model
before and after calibration.
"""

from __future__ import annotations

import numpy as np
import tyro

from pushplan import Placement, Problem
from pushplan import pushes as push_ops
from pushplan.calibrate import RecordedPush, calibrate
from pushplan.execution import observe_on
from pushplan.live import SimulatedRobot
from pushplan.perturbation import Perturbation, drawn_world
from pushplan.world import World


def recorded(problem: Problem, trial: int, n: int) -> tuple[list[RecordedPush], dict]:
    world, factors = drawn_world(problem, Perturbation(friction=0.3, mass=0.2, com=0.01), 0, trial)
    robot, model = SimulatedRobot(world, problem.planner.settle_time), World(problem.scene)
    rng = np.random.default_rng([0, trial, 2])
    cfg = problem.planner
    out: list[RecordedPush] = []
    while len(out) < n:
        before = robot.observe()
        if np.linalg.norm(before.pose[:2]) > 0.12 or model.resting_face(before.pose) is None:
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


def main(draws: int = 3, max_evaluations: int = 150) -> None:
    problem = Problem(start=Placement(0.0, 0.0, 0.0, "a"), seed=1)
    print("draw pushes | friction err | finger friction err | mass err | CoM err [mm] | before cm/deg | after cm/deg")
    for trial in range(draws):
        pushes, factors = recorded(problem, trial, 30)
        for n in (10, 30):
            fit = calibrate(problem, pushes[:n], max_evaluations=max_evaluations)
            f = fit["factors"]
            com = np.linalg.norm(np.subtract(fit["com_shift_m"], factors["com_shift"])) * 1000
            b, a = fit["before"], fit["after"]
            print(
                f"{trial} {n:2d} | {f['friction'] - factors['friction']:+.3f} | "
                f"{f['finger_friction'] - factors['finger_friction']:+.3f} | {f['mass'] - factors['mass']:+.3f} | "
                f"{com:.1f} | {b['median_cm']:.2f}/{b['median_deg']:.2f} | {a['median_cm']:.2f}/{a['median_deg']:.2f}"
                f"  (true x{factors['friction']:.2f} x{factors['finger_friction']:.2f} x{factors['mass']:.2f}, "
                f"{np.linalg.norm(factors['com_shift']) * 1000:.1f} mm)",
                flush=True,
            )


if __name__ == "__main__":
    tyro.cli(main)
