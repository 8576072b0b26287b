"""How the arm makes a push: realised as joint trajectories, executed through its servos.

A straight tip line becomes an `ArmMotion` before it is ever simulated: the pre-push
configuration at the line's start (IK), the line followed by differential IK at the
control rate, and a collision-free approach path from wherever the arm holds now
(OMPL; first lifting the tip clear of the object, if the last push left it close). A
line the tip cannot follow, or an approach with no free path, gives no motion and the
push is never simulated. After the push the tip retreats back along its line.

A joint trajectory is an array `(k, 6)` of rows [t, q1..q5] (time [s], joint angles
[rad]); between rows the servos' set-points move at constant joint velocity. The
planner and `replay` both run trajectories through `drive`, so a replay repeats the
planner's physics exactly.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from pushplan.arm.ik import ArmIK
from pushplan.arm.motion import ApproachPlanner, timed
from pushplan.scene.robots import KATANA_L1, KATANA_L2, KATANA_LIMITS, KATANA_SPEEDS, KATANA_TIP, katana_shoulder

if TYPE_CHECKING:
    from pushplan.world import World

RETREAT = 0.05
"""After a push the tip goes back along its line by this much (or to its start, if nearer) [m]."""
REACH_MARGIN = 0.005
"""A line end further than the arm's length less this from the shoulder is out of reach [m]."""
LIFT = 0.10
"""An arm left closer to the object than the clearance first lifts its tip straight up, at most this far [m]."""
LIFT_SPEED = 0.1
"""... at this speed [m/s]."""


@dataclass(frozen=True)
class ArmMotion:
    """The joint trajectories that make one push."""

    approach: np.ndarray
    """From the arm's configuration before the push to the pre-push one, `(k, 6)`."""
    line: np.ndarray
    """Along the push line, one row per control period, `(periods + 1, 6)`."""
    back: int
    """Control periods the tip retreats along the line after the push (fewer if it stopped sooner)."""

    def retreat(self, periods: int) -> np.ndarray:
        """Back along the line from where the push stopped after `periods` control periods, `(r + 1, 6)`."""
        rows = self.line[max(0, periods - self.back) : periods + 1, 1:][::-1]
        return np.column_stack([self.line[: len(rows), 0], rows])

    def duration(self, periods: int) -> float:
        """How long the arm moves for the push stopped after `periods`: approach, push and retreat [s]."""
        retreat = self.retreat(periods)
        return float(
            self.approach[-1, 0] - self.approach[0, 0] + self.line[periods, 0] - self.line[0, 0] + retreat[-1, 0]
        )

    def to_dict(self, periods: int) -> dict[str, Any]:
        """The trajectories a robot runs for the push stopped after `periods`: approach, push, retreat."""
        return {
            "approach": self.approach.tolist(),
            "push": self.line[: periods + 1].tolist(),
            "retreat": self.retreat(periods).tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ArmMotion:
        approach, line, retreat = (_trajectory(data[key], key) for key in ("approach", "push", "retreat"))
        motion = cls(approach, line, len(retreat) - 1)
        if not np.array_equal(approach[-1, 1:], line[0, 1:]):
            raise ValueError("an arm push's approach must end where its push trajectory starts")
        if not np.array_equal(motion.retreat(len(line) - 1), retreat):
            raise ValueError("an arm push's retreat must be its push trajectory run backwards")
        return motion


def _trajectory(value: Any, name: str) -> np.ndarray:
    rows = np.asarray(value, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != 6 or len(rows) < 2 or not np.all(np.isfinite(rows)):
        raise ValueError(f"joint trajectory {name!r} must be two or more rows of [t, q1..q5], got shape {rows.shape}")
    span = np.diff(rows[:, 0])
    if np.any(span <= 0):
        raise ValueError(f"joint trajectory {name!r} must have increasing times")
    if np.any(rows[:, 1:] < KATANA_LIMITS[:, 0] - 1e-9) or np.any(rows[:, 1:] > KATANA_LIMITS[:, 1] + 1e-9):
        raise ValueError(f"joint trajectory {name!r} leaves the arm's joint limits")
    if np.any(np.abs(np.diff(rows[:, 1:], axis=0)) > KATANA_SPEEDS * span[:, None] * (1 + 1e-9)):
        raise ValueError(f"joint trajectory {name!r} moves a joint faster than its speed limit")
    return rows


class Arm:
    """One World's arm tools: fingertip IK, approach planning, and the time spent in each."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.ik = ArmIK(world.scene)
        self.approach = ApproachPlanner(world.model)
        self.shoulder = katana_shoulder(world.scene)
        self._escape: tuple[tuple[bytes, bytes], np.ndarray | None] | None = None
        self.ik_s = 0.0
        """Wall time spent in IK [s] ..."""
        self.ompl_s = 0.0
        """... and in approach planning [s]."""

    @contextlib.contextmanager
    def _timer(self, part: str) -> Iterator[None]:
        """Add the wall time of the block to `ik_s` or `ompl_s`."""
        clock = time.perf_counter()
        try:
            yield
        finally:
            setattr(self, f"{part}_s", getattr(self, f"{part}_s") + time.perf_counter() - clock)

    def realise(self, start: np.ndarray, end: np.ndarray, speed: float, dt: float, seed: int) -> ArmMotion | None:
        """The motion that pushes the tip from `start` to `end` `(3,)` at `speed` [m/s], or None if the arm cannot.

        The approach starts where the arm holds now, around the object where it is now;
        `seed` seeds the approach planner. Reads the World's state, changes nothing in it.
        """
        reach = KATANA_L1 + KATANA_L2 + KATANA_TIP - REACH_MARGIN
        if max(np.linalg.norm(start - self.shoulder), np.linalg.norm(end - self.shoulder)) > reach:
            return None
        with self._timer("ik"):
            pre = self.ik.solve(start)
        self.approach.set_object(self.world.data.qpos)
        # Most lines start the arm in the object (the tip behind another face, a link on it): cheap to see.
        if pre is None or not self.approach.valid(pre):
            return None
        with self._timer("ik"):
            path = self.ik.track_line(pre, start, end, speed, dt)
        if path is None:
            return None
        escape = self.escape(self.world.arm_setpoint(), dt)
        if escape is None:
            return None
        with self._timer("ompl"):
            joints = self.approach.plan(escape[-1], pre, seed)
        if joints is None:
            return None
        line = np.column_stack([np.arange(len(path)) * dt, path])
        return ArmMotion(timed(np.vstack([escape[:-1], joints]), dt), line, int(np.ceil(RETREAT / (speed * dt))))

    def escape(self, q: np.ndarray, dt: float) -> np.ndarray | None:
        """How the arm gets clear of the object from `q` `(5,)`: waypoints `(k, 5)` ending clear, or None.

        Just `q` if it is clear already; else the tip lifted straight up (differential IK)
        to the first clear configuration. After a push the arm is usually still close to
        the object, and every candidate from there starts with the same lift: kept for
        the next call.
        """
        key = (q.tobytes(), self.world.data.qpos[:7].tobytes())  # the arm, and the object where it is
        if self._escape is not None and self._escape[0] == key:
            return self._escape[1]
        if self.approach.valid(q):
            result: np.ndarray | None = q[None]
        else:
            with self._timer("ik"):
                tip = self.ik.tip(q)
                lift = self.ik.track_line(q, tip, tip + np.array([0.0, 0.0, LIFT]), LIFT_SPEED, dt)
            clear = [] if lift is None else [k for k in range(1, len(lift)) if self.approach.valid(lift[k])]
            result = lift[: clear[0] + 1] if clear else None
        self._escape = (key, result)
        return result


def drive(world: World, trajectory: np.ndarray) -> None:
    """Run a joint `trajectory` `(k, 6)` through the arm's servos, segment by segment; it ends at rest."""
    for k in range(len(trajectory) - 1):
        drive_segment(world, trajectory, k)
    world.hold_arm()


def drive_segment(world: World, trajectory: np.ndarray, k: int) -> None:
    """Move the arm's set-points at constant velocity from where they are to row `k + 1` of `trajectory`.

    Aiming at each waypoint from the set-points as they are (not from row `k`) keeps the
    trajectory absolute: rounding never accumulates, and an arm that starts elsewhere
    joins the trajectory at its first segment.
    """
    span = trajectory[k + 1, 0] - trajectory[k, 0]
    world.drive_arm((trajectory[k + 1, 1:] - world.arm_setpoint()) / span, span)
