"""Tables: the worlds `pushplan robot-sim` serves the robot protocol over, by engine name.

A table is the robot's side of one execution (`live.RobotIO`: observe, perform) over a
simulated world drawn for trial T (`perturbation.drawn_world`'s draw, with `--perturb` and
`--seed`), and the factors drawn. `mujoco` is the planner's own engine (a perturbed
`World`); `pybullet` is the same scene in another engine (`pushplan.execution.tables.pybullet`, the
optional extra `pushplan[pybullet]`), imported only when asked for.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pushplan.config.problem import Problem
from pushplan.errors import PushplanError
from pushplan.sim.perturb import Factors, Perturbation

Table = Callable[[Problem, Perturbation, int, int], tuple[Any, Factors]]
"""`(problem, perturbation, seed, trial)` -> (the trial's `RobotIO`, the factors drawn for it)."""


def _mujoco() -> Table:
    from pushplan.execution.robot_io import SimulatedRobot
    from pushplan.sim.perturb import drawn_world

    def table(problem: Problem, perturbation: Perturbation, seed: int, trial: int) -> tuple[Any, Factors]:
        world, factors = drawn_world(problem, perturbation, seed, trial)
        return SimulatedRobot(world, problem.planner.settle_time), factors

    return table


def _pybullet() -> Table:
    try:
        import pybullet  # noqa: F401
    except ImportError:
        raise PushplanError(
            "--engine pybullet needs PyBullet, which is not installed: pip install 'pushplan[pybullet]'"
        ) from None
    from pushplan.execution.tables.pybullet import drawn_table

    return drawn_table


ENGINES: dict[str, Callable[[], Table]] = {"mujoco": _mujoco, "pybullet": _pybullet}
"""Each engine's loader: it imports what the engine needs (PushplanError with the install hint if it is missing)."""


def table_for(engine: str) -> Table:
    """The table of `engine` (a name in ENGINES); PushplanError naming the choices, or how to install it."""
    if engine not in ENGINES:
        raise PushplanError(f"--engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    return ENGINES[engine]()
