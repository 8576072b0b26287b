"""A planar table over pushplan's robot protocol (`pushplan.execution.protocol`): the client's and the server's side.

The messages are the protocol's, version 1, with what a disc in the plane needs in its optional keys:
- an observation's `configuration` is the disc's centre [x, y] in the table frame [m] (a disc's joints are its
  position), its `pose` the object's 7-number pose lying flat (`shape.pose3d`), its `time` the table's clock [s];
- a push carries `travel`, the disc's way round the object to the line's start, as a list of [x, y] points
  [m], run before the line (`start` to `end`, at z = `PUSH_HEIGHT_M`) at the robot side's own pace.
Any robot side that moves a disc in the plane can serve it: it goes along `travel`, then along the line.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from pushplan.actions.pushes import Push
from pushplan.errors import PushplanError
from pushplan.execution.robot_io import Observation
from pushplan.planar.planner import Stroke
from pushplan.planar.shape import pose2d

PUSH_HEIGHT_M = 0.01
"""The height of a planar push's line above the table [m] (the disc pushes the object's side, never its top)."""
LINE_SPEED = 0.15
"""The speed a planar push's line is sent with [m/s] (the robot side paces it as its controller can)."""


class Disc:
    """What the protocol's push messages carry for a disc in the plane: its travel (a `Robot`'s motion hooks)."""

    def write_motion(self, motion: Any, periods: int) -> dict[str, Any]:
        return {"travel": np.asarray(motion, dtype=float).tolist()}

    def read_motion(self, data: dict[str, Any], periods: int) -> np.ndarray:
        travel = np.asarray(data.get("travel"), dtype=float)
        if travel.ndim != 2 or travel.shape[1] != 2 or len(travel) < 1 or not np.all(np.isfinite(travel)):
            raise ValueError(f"a planar push's travel is a list of [x, y] points, got {data.get('travel')!r}")
        return travel


def push_of_stroke(stroke: Stroke) -> Push:
    """A stroke as the protocol's push: its line at `PUSH_HEIGHT_M`, its travel as the motion."""
    lift = np.array([PUSH_HEIGHT_M])
    return Push(np.concatenate([stroke.start, lift]), np.concatenate([stroke.end, lift]), LINE_SPEED, stroke.travel)


def stroke_of_push(push: Push) -> Stroke:
    """The stroke a push message carries (its predicted pose unknown: NaN)."""
    return Stroke(np.asarray(push.motion, dtype=float), push.start[:2].copy(), push.end[:2].copy(), np.full(3, np.nan))


class RemoteTable:
    """A planar table (`planner.PlanarTable`) served at `address` (`HOST:PORT`): `pushplan pusht-sim`, or a robot."""

    def __init__(self, address: str, *, timeout: float = 30.0, trial: int = 0) -> None:
        from pushplan.execution.protocol import RemoteRobot

        self.robot = RemoteRobot(address, Disc(), timeout=timeout, trial=trial)  # type: ignore[arg-type]
        self.hello = self.robot.hello
        self.end_time = float(self.hello.get("max_time_s", np.inf))
        self.time = 0.0

    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        seen = self.robot.observe()
        if seen.configuration is None or len(seen.configuration) != 2:
            raise PushplanError("a planar table's observation must give the disc's centre [x, y] as its configuration")
        self.time = seen.time
        return pose2d(seen.pose), np.asarray(seen.configuration, dtype=float)

    def perform(self, stroke: Stroke) -> None:
        push = push_of_stroke(stroke)
        self.robot.perform(push, periods=push.periods(0.1), dt=0.1)

    @property
    def done(self) -> bool:
        return self.time >= self.end_time - 1e-9

    def close(self) -> None:
        self.robot.close()

    def __enter__(self) -> RemoteTable:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Served:
    """A planar table as the protocol's server sees it (a `RobotIO`): observations and pushes in its messages."""

    def __init__(self, table: Any, clock: Callable[[], float]) -> None:
        self.table = table
        self.clock = clock

    def observe(self) -> Observation:
        pose, disc = self.table.observe3d()
        return Observation(pose, float(self.clock()), np.asarray(disc, dtype=float))

    def perform(self, push: Push, *, periods: int, dt: float) -> None:
        self.table.perform(stroke_of_push(push))


def pusht_session(first_seed: int, say: Callable[[str], None] = lambda line: None) -> Callable[[dict], tuple]:
    """The protocol's sessions over gym-pusht (`protocol.serve`): each hello, an env reset with seed `first_seed`
    plus its trial, as a planar table; `say` hears a line per episode."""
    from pushplan.planar.pusht import CONTROL_DT, MAX_STEPS, PushTTable

    def session(hello: dict) -> tuple[Served, Disc, dict]:
        trial = hello.get("trial", 0)
        if not (isinstance(trial, int) and not isinstance(trial, bool) and trial >= 0):
            raise PushplanError(f"a hello's trial must be a non-negative integer, got {trial!r}")
        table = PushTTable.reset(first_seed + trial)
        say(f"pusht-sim: episode with env seed {first_seed + trial}")
        info = {"world": "pusht", "env_seed": first_seed + trial, "max_time_s": MAX_STEPS * CONTROL_DT}
        return Served(table, lambda: table.time), Disc(), info

    return session
