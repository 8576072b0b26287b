"""The forward model: what predicts a push, the planners' only model of the world (`[model] kind`).

A plan is made on one and replays on a fresh one (`result.replay`): `forward_model(problem)` builds it with the
object at rest at the problem's start. `mujoco` (`WorldModel`) simulates the scene in 3D; `planar`
(`pushplan.planar.plans.PlanarForward`) predicts a world where nothing lifts. A model is one class with this
interface and one line in `MODELS`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Protocol

import numpy as np

from pushplan.actions import pushes as push_ops
from pushplan.geometry.poses import GoalRegion, Pose
from pushplan.sim.world import World

if TYPE_CHECKING:
    from pushplan.actions.pushes import Push
    from pushplan.config.problem import Problem


class ForwardModel(Protocol):
    """A model of the problem's world, its object where the pushes so far have left it."""

    def pose(self) -> Pose:
        """The object's pose now, `(7,)`."""
        ...

    def obstacle_poses(self) -> np.ndarray:
        """The movable obstacles' poses now, `(m, 7)` (`(0, 7)` without any)."""
        ...

    def push(self, push: Push, periods: int) -> None:
        """One planned push as a plan has it: along its line for `periods` control periods, then the pusher
        away and the object at rest."""
        ...

    def reached(self) -> bool:
        """Is the object at the goal now, by the problem's goal test?"""
        ...


class WorldModel:
    """MuJoCo's `World` as the forward model: the scene simulated, the pushes run as `pushes.execute` runs them."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.world = World(problem.scene)
        self.world.place_at_rest(problem.start, problem.planner.settle_time)
        self.goal = self.world.placement_pose(problem.goal, "goal")

    def pose(self) -> Pose:
        return self.world.object_pose()

    def obstacle_poses(self) -> np.ndarray:
        return self.world.obstacle_poses()

    def push(self, push: Push, periods: int) -> None:
        cfg = self.problem.planner
        push_ops.execute(self.world, push, periods, cfg.dt, cfg.settle_time)

    def reached(self) -> bool:
        return self.pose() in GoalRegion.of(self.goal, self.problem.planner, self.problem.symmetry)


MODELS: dict[str, str] = {"mujoco": "pushplan.sim.forward:WorldModel", "planar": "pushplan.planar.plans:PlanarForward"}
"""Every forward model by `[model] kind`: where its class lives (imported when a problem asks for it)."""


def forward_model(problem: Problem) -> ForwardModel:
    """The problem's forward model, the object at rest at its start."""
    module, name = MODELS[problem.model.kind].split(":")
    return getattr(importlib.import_module(module), name)(problem)
