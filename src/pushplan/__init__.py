"""pushplan: plan robot pushes that carry a 3D object to a goal pose, with a physics simulator as the model.

The two-level RRT of Zito et al. (IROS 2012) on MuJoCo. Build a `Problem`, `plan` it,
`replay` the `Plan`:

    >>> import pushplan
    >>> result = pushplan.plan(pushplan.Problem(seed=1))
    >>> pushplan.replay(result).agrees
    True
"""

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
