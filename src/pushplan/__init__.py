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
import sys
import types
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pushplan.baselines import plan
    from pushplan.errors import PushplanError
    from pushplan.execution import ExecutionConfig, execute_live
    from pushplan.live import Observation, RobotFailure, RobotIO, SimulatedRobot
    from pushplan.local_planner import LocalPushPlanner, Outcome
    from pushplan.plan import Plan, PlannedPush, PlanStats, Replay, replay
    from pushplan.poses import Pose, rho
    from pushplan.problem import Placement, PlannerConfig, Problem, SceneConfig
    from pushplan.pushes import Push
    from pushplan.rrt import TwoLevelRRT
    from pushplan.scene.obstacles import Obstacle
    from pushplan.world import World

WHERE = {
    "PushplanError": "errors",
    "ExecutionConfig": "execution",
    "execute_live": "execution",
    "Observation": "live",
    "RobotFailure": "live",
    "RobotIO": "live",
    "SimulatedRobot": "live",
    "LocalPushPlanner": "local_planner",
    "Outcome": "local_planner",
    "Plan": "plan",
    "PlannedPush": "plan",
    "PlanStats": "plan",
    "Replay": "plan",
    "replay": "plan",
    "Pose": "poses",
    "rho": "poses",
    "Placement": "problem",
    "PlannerConfig": "problem",
    "Problem": "problem",
    "SceneConfig": "problem",
    "Push": "pushes",
    "TwoLevelRRT": "rrt",
    "Obstacle": "scene.obstacles",
    "World": "world",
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
    return sorted([*globals(), *WHERE, "plan"])


class _Package(types.ModuleType):
    """The package, whose `plan` is the planning function, not the submodule `pushplan.plan` of the same name
    (importing a submodule sets the package's attribute; `from pushplan.plan import Plan` is unaffected)."""

    @property
    def plan(self) -> Any:
        from pushplan.baselines import plan

        return plan

    @plan.setter
    def plan(self, value: Any) -> None:
        pass  # the submodule, set by the import system: it stays reachable as sys.modules["pushplan.plan"]


sys.modules[__name__].__class__ = _Package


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
