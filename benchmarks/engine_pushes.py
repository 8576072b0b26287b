"""One push, two engines: a flat box pushed off its centre in MuJoCo (at several supports) and in PyBullet.

    python benchmarks/engine_pushes.py

The box is 20 x 10 x 5 cm (0.2 kg: the box's default mass), lying on its large face; the
finger (radius 1.5 cm, 0.1 m/s) starts 2 mm short of a face and pushes 30 cm along the
face's normal, `offset` from the centre line. Prints the box's settled displacement and
turn per engine: MuJoCo as the scene is (support None: its corners), with the support
shrunk (`SceneConfig.support`), and the PyBullet table (`pushplan.execution.tables.pybullet`).
No wall clock: the numbers are the engines' physics, the same on any machine.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pushplan import Placement, Problem, Push, SceneConfig
from pushplan.execution.robot_io import SimulatedRobot
from pushplan.execution.tables.pybullet import drawn_table
from pushplan.sim.perturb import Perturbation, drawn_world

BOX = Problem(
    scene=SceneConfig(object="box", size=(0.2, 0.1, 0.05)),
    start=Placement(0.0, 0.0, 0.0, "-z"),
    goal=Placement(0.1, 0.0, 0.0, "-z"),
)
SUPPORTS = (None, 0.8, 0.6, 0.4)
PUSHES = [("short face (along x)", 0, offset) for offset in (0.0, 0.01, 0.03)] + [
    ("long face (along y)", 1, offset) for offset in (0.03, 0.06)
]


def yaw_deg(pose: np.ndarray) -> float:
    w, x, y, z = pose[3:]
    return math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def pushed(robot, start: np.ndarray, axis: int, offset: float) -> str:
    half = np.array(BOX.scene.size) / 2
    line = start[:3].copy()
    line[axis] -= half[axis] + 0.015 + 0.002
    line[1 - axis] += offset
    line[2] = 0.025
    push = Push(line, line + 0.30 * np.eye(3)[axis], 0.1)
    robot.perform(push, periods=push.periods(0.05), dt=0.05)
    pose = robot.observe().pose
    along, across = pose[axis] - start[axis], pose[1 - axis] - start[1 - axis]
    return f"{along * 100:5.1f} / {across * 100:+5.1f} cm, {yaw_deg(pose):+6.1f} deg"


def main() -> None:
    print("| push | offset | " + " | ".join(f"MuJoCo, support {s}" for s in SUPPORTS) + " | PyBullet |")
    print("|---" * (len(SUPPORTS) + 3) + "|")
    for name, axis, offset in PUSHES:
        cells = []
        for support in SUPPORTS:
            problem = dataclasses.replace(BOX, scene=dataclasses.replace(BOX.scene, support=support))
            world, _ = drawn_world(problem, Perturbation(), 0, 0)
            cells.append(pushed(SimulatedRobot(world, 3.0), world.object_pose(), axis, offset))
        table, _ = drawn_table(BOX, Perturbation(), 0, 0)
        cells.append(pushed(table, table.object_pose(), axis, offset))
        print(f"| {name} | {offset * 100:.0f} cm | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
