"""Plan: the result of planning, its JSON form (plan.json), and `replay` on a fresh World."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pushplan import pushes as push_ops
from pushplan.errors import PushplanError
from pushplan.poses import Pose, as_pose, rho, rotation_error_deg, translation_error
from pushplan.problem import Problem, dict_digest
from pushplan.pushes import Push
from pushplan.robots.base import Robot
from pushplan.robots.registry import robot_for
from pushplan.world import World

SCHEMA = "pushplan.plan/1"


@dataclass(frozen=True)
class PlannedPush:
    """One push of a plan and what the planner predicts it does."""

    push: Push
    periods: int
    """Control periods of dt the finger moves along the line before it withdraws."""
    pose: Pose
    """Predicted settled object pose after the push, `(7,)`."""
    face: str | None
    """Face the object rests on after the push."""
    node: int
    """The tree node this push's edge leads to."""

    def to_dict(self, dt: float, robot: Robot) -> dict[str, Any]:
        return {
            **self.push.to_dict(),
            **robot.write_motion(self.push.motion, self.periods),
            "periods": self.periods,
            "duration_s": self.periods * dt,
            "pose": self.pose.tolist(),
            "resting_face": self.face,
            "node": self.node,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], robot: Robot) -> PlannedPush:
        """Read and check one push; `robot` reads and checks its motion (an arm's joint trajectories)."""
        periods = int(data["periods"])
        if periods < 1:
            raise ValueError(f"a push runs at least one control period, got {periods}")
        push = Push.from_dict(data, robot.read_motion(data, periods))
        return cls(push, periods, as_pose(data["pose"]), data["resting_face"], int(data["node"]))


@dataclass
class Plan:
    """A push plan from the problem's start towards its goal."""

    problem: Problem
    start_pose: Pose
    goal_pose: Pose
    pushes: list[PlannedPush]
    success: bool
    tree: dict[str, list] = field(default_factory=dict)
    """`poses` (n, 7), `parents` (root: -1), `iterations`, `time_s` of every tree node."""
    path: list[int] = field(default_factory=list)
    """Tree nodes from the root to the plan's last node."""
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def final_pose(self) -> Pose:
        return self.pushes[-1].pose if self.pushes else self.start_pose

    @property
    def goal_distance(self) -> float:
        return float(rho(self.final_pose, self.goal_pose, self.problem.scene.diameter))

    @property
    def translation_error_m(self) -> float:
        return float(translation_error(self.final_pose, self.goal_pose))

    @property
    def rotation_error_deg(self) -> float:
        return float(rotation_error_deg(self.final_pose, self.goal_pose))

    def cost(self) -> dict[str, Any]:
        """What the plan costs to execute: `pushes`; `finger_path_m`, the distance the finger travels along its
        lines while pushing (control periods x dt x speed, summed); with an arm `arm_motion_s`, the duration of
        every push's approach, push and retreat trajectories, summed [s] (None without an arm)."""
        dt, robot = self.problem.planner.dt, robot_for(self.problem.scene)
        times = [robot.motion_time(p.push.motion, p.periods) for p in self.pushes]
        return {
            "pushes": len(self.pushes),
            "finger_path_m": sum(p.periods * dt * p.push.speed for p in self.pushes),
            "arm_motion_s": None if None in times else sum(times),
        }

    def to_dict(self) -> dict[str, Any]:
        dt = self.problem.planner.dt
        robot = robot_for(self.problem.scene)
        return {
            "schema": SCHEMA,
            "success": self.success,
            "cost": self.cost(),
            "goal_distance": self.goal_distance,
            "translation_error_m": self.translation_error_m,
            "rotation_error_deg": self.rotation_error_deg,
            "final_pose": self.final_pose.tolist(),
            "start_pose": self.start_pose.tolist(),
            "goal_pose": self.goal_pose.tolist(),
            "pushes": [p.to_dict(dt, robot) for p in self.pushes],
            "seed": self.problem.seed,
            "problem": self.problem.to_dict(),
            "problem_digest": self.problem.digest(),
            "robot": robot.describe(),
            "path": self.path,
            "tree": self.tree,
            "stats": self.stats,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "plan") -> Plan:
        """Build from the plan.json form; refuse it if its problem no longer matches its `problem_digest`.

        (Plans written before the digest have none and load unchecked.)
        """
        if data.get("schema") != SCHEMA:
            raise PushplanError(f"{source} is not a pushplan plan (schema {data.get('schema')!r}, expected {SCHEMA!r})")
        digest = data.get("problem_digest")
        if digest is not None and (not isinstance(data.get("problem"), dict) or dict_digest(data["problem"]) != digest):
            raise PushplanError(
                f"{source}: its problem is not the one it was planned for (the problem_digest differs): "
                "plan that problem again instead of editing the plan"
            )
        try:
            problem = Problem.from_dict(data["problem"], f"{source}: problem").validated()
            robot = robot_for(problem.scene)
            pushes = [PlannedPush.from_dict(p, robot) for p in data["pushes"]]
            if data.get("robot", robot.describe()) != robot.describe():
                raise ValueError(f"its robot {data['robot']} is not its problem's, {robot.describe()}")
            return cls(
                problem=problem,
                start_pose=as_pose(data["start_pose"], "start_pose"),
                goal_pose=as_pose(data["goal_pose"], "goal_pose"),
                pushes=pushes,
                success=bool(data["success"]),
                tree=data.get("tree", {}),
                path=list(data.get("path", [])),
                stats=dict(data.get("stats", {})),
            )
        except (KeyError, TypeError, ValueError, AttributeError, PushplanError) as err:
            raise PushplanError(f"{source} is not a valid plan: {type(err).__name__} {err}") from None

    def save(self, path: str | Path) -> None:
        """Write plan.json atomically: a reader never sees a half-written file."""
        write_json_atomic(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise PushplanError(f"plan file not found: {path}") from None
        except (OSError, UnicodeDecodeError) as err:
            raise PushplanError(f"cannot read plan file {path}: {err}") from None
        except json.JSONDecodeError as err:
            if path.suffix.lower() == ".toml":
                raise PushplanError(
                    f"{path} is a problem file, not a plan: plan it first (pushplan plan --problem {path})"
                ) from None
            raise PushplanError(f"{path} is not a plan file (not JSON: {err})") from None
        if not isinstance(data, dict):
            raise PushplanError(f"{path} is not a pushplan plan")
        return cls.from_dict(data, str(path))


def write_json_atomic(path: str | Path, data: Any) -> None:
    """Write JSON to a temporary file beside `path`, then rename it into place."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; a plan is an ordinary file
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=1, allow_nan=False)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@dataclass(frozen=True)
class Replay:
    """What a replay on a fresh World produced."""

    poses: list[Pose]
    """Settled object pose after every push."""
    final_pose: Pose
    translation_diff_m: float
    """Distance from the plan's predicted final pose [m]."""
    rotation_diff_deg: float
    """Angle from the plan's predicted final pose [deg]."""

    @property
    def agrees(self) -> bool:
        """Within 1e-6 m and 1e-4 degrees of the prediction."""
        return self.translation_diff_m <= 1e-6 and self.rotation_diff_deg <= 1e-4


def replay(plan: Plan) -> Replay:
    """Execute the plan's pushes open loop on a fresh World built from the plan alone."""
    cfg = plan.problem.planner
    world = World(plan.problem.scene)
    pose = world.place_at_rest(plan.problem.start, cfg.settle_time)
    poses = []
    for planned in plan.pushes:
        push_ops.execute(world, planned.push, planned.periods, cfg.dt, cfg.settle_time)
        pose = world.object_pose()
        poses.append(pose)
    predicted = plan.final_pose
    return Replay(
        poses=poses,
        final_pose=pose,
        translation_diff_m=float(translation_error(pose, predicted)),
        rotation_diff_deg=float(rotation_error_deg(pose, predicted)),
    )
