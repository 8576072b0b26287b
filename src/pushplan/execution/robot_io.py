"""The seam to a real table: a robot that performs pushes and a camera that observes the object.

The closed loop (`pushplan.execute_live`) needs two things from the user's side, a
`RobotIO`: `observe()`, the object's pose `(7,)` [x y z qw qx qy qz] (metres, world
frame) with a timestamp [s] (and, for an arm, the joint angles its servos hold; where the
scene has movable obstacles, their poses too, if the camera sees them), and
`perform(push, periods=, dt=)`, which runs one push and returns when the robot is back
and the object at rest. `SimulatedRobot` is one such side, over a (perturbed) MuJoCo
`World`; `pushplan.execution.protocol.RemoteRobot` is another, over a socket. `Guarded` puts the
checks and the record between the loop and any of them: an observation that is late,
malformed, not newer than the last, or jumps further than a bound, or a push that
fails, stops execution with its reason.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import numpy as np

from pushplan.actions import pushes as push_ops
from pushplan.actions.pushes import Push
from pushplan.errors import PushplanError
from pushplan.geometry.poses import Pose
from pushplan.robots.base import Robot
from pushplan.sim.world import World


class Observation(NamedTuple):
    """What the camera saw, `pose` `(7,)` [m] at `time` [s]; and the robot's `configuration` `(n,)` [rad], if told;
    and the movable obstacles' poses `obstacles` `(m, 7)` (in the problem's order of them), if seen."""

    pose: Pose
    time: float
    configuration: np.ndarray | None = None
    obstacles: np.ndarray | None = None


class RobotIO(Protocol):
    """The user's robot and camera, as the closed loop drives them."""

    def observe(self) -> Observation | tuple:
        """The object's pose now (at rest), with its timestamp [s] (and an arm's joint angles, and the movable
        obstacles' poses)."""
        ...

    def perform(self, push: Push, *, periods: int, dt: float) -> None:
        """Run `push` for `periods` control periods of `dt` [s], withdraw, return once back; raise to report failure."""
        ...


class RobotFailure(PushplanError):
    """The robot's side failed (no observation in time, a failed push, a jumping pose, a lost link): why, in a line."""


class SimulatedRobot:
    """A `RobotIO` over a MuJoCo `World` (the "real" one, perturbed or not), settling `settle_time` [s] per push."""

    def __init__(self, world: World, settle_time: float) -> None:
        self.world = world
        self.settle_time = settle_time

    def observe(self) -> Observation:
        return observed_in(self.world)

    def perform(self, push: Push, *, periods: int, dt: float) -> None:
        push_ops.execute(self.world, push, periods, dt, self.settle_time)


def observed_in(world: World) -> Observation:
    """What a perfect camera sees in `world`: the object's pose at the simulation's time, the robot's set-points,
    and the movable obstacles' poses (None where there are none)."""
    obstacles = world.obstacle_poses() if world.movable else None
    return Observation(world.object_pose(), float(world.data.time), world.driver.configuration(), obstacles)


def push_dict(robot: Robot, push: Push, periods: int, dt: float) -> dict[str, Any]:
    """A push as performed, as a message and a record row have it: its line, `robot`'s motion, periods, dt [s]."""
    return {**push.to_dict(), **robot.write_motion(push.motion, periods), "periods": periods, "dt": dt}


def push_of(robot: Robot, data: dict[str, Any]) -> tuple[Push, int, float]:
    """(push, periods, dt) from `push_dict`'s form; ValueError naming what is wrong."""
    periods, dt = int(data["periods"]), float(data["dt"])
    if periods < 1 or not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"a push runs at least one control period of a positive dt, got {periods} of {dt}")
    return Push.from_dict(data, robot.read_motion(data, periods)), periods, dt


Record = Callable[[dict[str, Any]], None]
"""Where the rows of an execution's record go (one dict per row; `pushplan execute --record` writes JSON lines)."""


def observation_dict(seen: Observation) -> dict[str, Any]:
    """An observation as a record row or a message has it."""
    data: dict[str, Any] = {"pose": [float(v) for v in seen.pose], "time": seen.time}
    if seen.configuration is not None:
        data["configuration"] = [float(v) for v in seen.configuration]
    if seen.obstacles is not None:
        data["obstacle_poses"] = [[float(v) for v in pose] for pose in seen.obstacles]
    return data


def observation_of(data: Any) -> Observation:
    """An `Observation` from what a `RobotIO` returned (an Observation, a tuple, or a message's dict); checked.

    Raises RobotFailure naming what is wrong: not 7 finite numbers, not a unit quaternion, no finite time.
    """
    if isinstance(data, dict):
        data = (data.get("pose"), data.get("time"), data.get("configuration"), data.get("obstacle_poses"))
    if not isinstance(data, tuple) or len(data) not in (2, 3, 4):
        raise RobotFailure(f"an observation is (pose, time[, configuration[, obstacle poses]]), got {data!r}")
    pose_in, stamp, joints, obstacles_in = (*data, None, None)[:4]
    try:
        pose = np.array(pose_in, dtype=float)
        stamp = float(stamp)
        joints = None if joints is None else np.array(joints, dtype=float).reshape(-1)
        obstacles = None if obstacles_in is None else np.array(obstacles_in, dtype=float)
    except (TypeError, ValueError):
        raise RobotFailure(f"an observation needs numbers, got pose {pose_in!r} at time {stamp!r}") from None
    if pose.shape != (7,) or not np.all(np.isfinite(pose)):
        raise RobotFailure(f"an observed pose is 7 finite numbers [x y z qw qx qy qz], got {pose.tolist()}")
    norm = float(np.linalg.norm(pose[3:]))
    if abs(norm - 1.0) > 1e-3:
        raise RobotFailure(f"an observed pose's quaternion must have norm 1, got {norm:.4f}")
    if obstacles is not None:
        obstacles = obstacles.reshape(0, 7) if obstacles.size == 0 else obstacles
        ok = obstacles.ndim == 2 and obstacles.shape[1] == 7 and np.all(np.isfinite(obstacles))
        if not ok or np.any(np.abs(np.linalg.norm(obstacles[:, 3:], axis=1) - 1.0) > 1e-3):
            raise RobotFailure(
                f"observed obstacle poses are 7 finite numbers each, unit quaternions; got {obstacles_in}"
            )
    if not math.isfinite(stamp):
        raise RobotFailure(f"an observation's time must be a finite number, got {stamp}")
    if joints is not None and not np.all(np.isfinite(joints)):
        raise RobotFailure(f"an observed configuration must be finite joint angles, got {joints.tolist()}")
    return Observation(pose, stamp, joints, obstacles)


class Guarded:
    """A `RobotIO` checked and recorded: what the closed loop talks to.

    `timeout` [s]: the most an observation may take (a remote robot's link also bounds a push by it);
    `max_jump` [m]: the most the object may move in one push (further is a tracking error);
    `kind`: the scene's robot, which writes a push's motion into the record;
    `movable`: how many movable obstacles the scene has (an observation's obstacle poses, if any, must be as many).
    Every push becomes a record row: pose before, push as performed, pose after, times.
    """

    def __init__(
        self,
        robot: RobotIO,
        *,
        kind: Robot,
        timeout: float,
        max_jump: float,
        record: Record | None = None,
        trial: int = 0,
        movable: int = 0,
    ) -> None:
        self.robot = robot
        self.kind = kind
        self.movable = movable
        self.timeout = timeout
        self.max_jump = max_jump
        self.record = record or (lambda row: None)
        self.trial = trial
        self.performed = 0
        self.last: Observation | None = None

    def observe(self) -> Observation:
        """The object now, checked against the last observation."""
        clock = time.monotonic()
        seen = observation_of(self.robot.observe())
        if time.monotonic() - clock > self.timeout:
            raise RobotFailure(f"no observation within {self.timeout:g} s")
        if seen.obstacles is not None and len(seen.obstacles) != self.movable:
            raise RobotFailure(f"an observation has {len(seen.obstacles)} obstacle poses; the scene has {self.movable}")
        last = self.last
        if last is not None:
            if seen.time <= last.time:
                raise RobotFailure(f"an observation at time {seen.time} is not newer than the last ({last.time})")
            jump = float(np.linalg.norm(seen.pose[:3] - last.pose[:3]))
            if jump > self.max_jump:
                raise RobotFailure(f"the observed pose jumped {jump:.3f} m (at most {self.max_jump:g} m between two)")
        self.last = seen
        return seen

    def perform(self, push: Push, *, periods: int, dt: float) -> Observation:
        """Run one push, then observe: the pose after it.

        Recorded as one row: `push` (before, performed, after), or `failed` (before,
        performed, the reason) when the push or the observation after it failed.
        """
        before = self.last if self.last is not None else self.observe()
        row = {
            "kind": "push",
            "trial": self.trial,
            "push": self.performed + 1,
            "before": observation_dict(before),
            "performed": push_dict(self.kind, push, periods, dt),
        }
        clock = time.monotonic()
        try:
            try:
                self.robot.perform(push, periods=periods, dt=dt)
            except RobotFailure:
                raise
            except Exception as err:  # the user's side failed: its reason, not our traceback
                raise RobotFailure(f"push {self.performed + 1} failed: {err}") from err
            self.performed += 1
            after = self.observe()
        except RobotFailure as failure:
            self.record({**row, "kind": "failed", "reason": str(failure)})
            raise
        self.record({**row, "after": observation_dict(after), "wall_s": time.monotonic() - clock})
        return after
