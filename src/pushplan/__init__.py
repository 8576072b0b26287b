"""pushplan: plan robot pushes that carry a 3D object to a goal pose, with a physics simulator as the model.

The two-level RRT of Zito et al. (IROS 2012) on MuJoCo. Build a `Problem`, `plan` it,
`replay` the `Plan`:

    >>> import pushplan
    >>> result = pushplan.plan(pushplan.Problem(seed=1))
    >>> pushplan.replay(result).agrees
    True
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pushplan.actions.pushes import Push
    from pushplan.config.planner import PlannerConfig
    from pushplan.config.problem import Placement, Problem
    from pushplan.config.scene import SceneConfig
    from pushplan.errors import PushplanError
    from pushplan.execution.loop import ExecutionConfig, execute_live
    from pushplan.execution.robot_io import Observation, RobotFailure, RobotIO, SimulatedRobot
    from pushplan.geometry.poses import Pose, rho
    from pushplan.planning.local import LocalPushPlanner
    from pushplan.planning.registry import plan
    from pushplan.planning.simulate import Outcome
    from pushplan.planning.two_level import TwoLevelRRT
    from pushplan.result.plan import Plan, PlannedPush, PlanStats
    from pushplan.result.replay import Replay, replay
    from pushplan.sim.obstacles import Obstacle
    from pushplan.sim.world import World

WHERE = {
    "plan": "planning.registry",
    "PushplanError": "errors",
    "ExecutionConfig": "execution.loop",
    "execute_live": "execution.loop",
    "Observation": "execution.robot_io",
    "RobotFailure": "execution.robot_io",
    "RobotIO": "execution.robot_io",
    "SimulatedRobot": "execution.robot_io",
    "LocalPushPlanner": "planning.local",
    "Outcome": "planning.simulate",
    "Plan": "result.plan",
    "PlannedPush": "result.plan",
    "PlanStats": "result.plan",
    "Replay": "result.replay",
    "replay": "result.replay",
    "Pose": "geometry.poses",
    "rho": "geometry.poses",
    "Placement": "config.problem",
    "PlannerConfig": "config.planner",
    "Problem": "config.problem",
    "SceneConfig": "config.scene",
    "Push": "actions.pushes",
    "TwoLevelRRT": "planning.two_level",
    "Obstacle": "sim.obstacles",
    "World": "sim.world",
}
"""Where each public name lives: loaded on first use (PEP 562), so that `import pushplan` is instant and the
command hears Ctrl-C before MuJoCo loads (`pushplan.__main__`)."""


def __getattr__(name: str) -> Any:
    if name not in WHERE:
        raise AttributeError(f"module 'pushplan' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"pushplan.{WHERE[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *WHERE])


__version__ = "0.1.0"

__all__ = [
    "ExecutionConfig",
    "LocalPushPlanner",
    "Observation",
    "Obstacle",
    "Outcome",
    "Placement",
    "Plan",
    "PlanStats",
    "PlannedPush",
    "PlannerConfig",
    "Pose",
    "Problem",
    "Push",
    "PushplanError",
    "Replay",
    "RobotFailure",
    "RobotIO",
    "SceneConfig",
    "SimulatedRobot",
    "TwoLevelRRT",
    "World",
    "execute_live",
    "plan",
    "replay",
    "rho",
]
