"""An arm with a rigid finger: what every arm shares (Katana, Panda, one from an MJCF file).

An `Arm` describes one (its joints, limits, speeds, where it waits, where it stands and
reaches, how it adds itself to a scene); `ArmDriver` is that arm in one World.

A straight tip line becomes an `ArmMotion` before it is ever simulated: the line starts
NEAR_GAP short of where the tip first meets the object (sphere tracing, as the free
finger's starts just short of it); the pre-push configuration there (IK); the line
followed by differential IK at the control rate; and a collision-free approach path
from wherever the arm holds now to STANDOFF behind the start on the line (OMPL; first
lifting the tip clear of the object, if the last push left it close), from where one
joint segment takes the tip on to the start. A line that misses the object, a line
the tip cannot follow, or an approach with no free path gives no motion, and the push
is never simulated. After the push the tip retreats back along its line.

A joint trajectory is an array `(k, n + 1)` of rows [t, q1..qn] (time [s], joint angles
[rad]); between rows the servos' set-points move at constant joint velocity. The
planner and `replay` both run trajectories through `ArmDriver.drive`, so a replay
repeats the planner's physics exactly.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from pushplan.geometry.poses import finite_numbers
from pushplan.robots.base import TABLE_GAP, Line, Sim, near_start, span
from pushplan.robots.ik import ArmIK
from pushplan.robots.motion import ApproachPlanner, timed

RETREAT = 0.05
"""After a push the tip goes back along its line by this much (or to its start, if nearer) [m] ..."""
RETREAT_STRIDE = 2
"""... at this many times the push's speed (one in so many of the line's waypoints each control period), where
no joint then moves faster than its speed limit (else at the push's speed)."""
REACH_MARGIN = 0.005
"""A line end further than the arm's length less this from the shoulder is out of reach [m]."""
NEAR_GAP = 0.01
"""A push starts with the tip this close to the object [m] (as the free finger's starts just short of it) ..."""
STANDOFF = 0.03
"""... where the approach planner's path ends this far behind on the line [m] ..."""
LEAD_SPEED = 0.2
"""... and one joint segment takes it on, at most at this speed [m/s] (faster, the Panda's tip overshoots)."""
LIFT = 0.10
"""An arm left closer to the object than the clearance first lifts its tip straight up, at most this far [m]."""
LIFT_SPEED = 0.1
"""... at this speed [m/s]."""


@dataclass(frozen=True, eq=False)
class Arm:
    """An arm with a finger, standing on the table (`Robot`); one per scene."""

    name: str
    joints: tuple[str, ...]
    """Joint names in the scene model, base to tip."""
    limits: np.ndarray
    """Joint ranges [rad], `(n, 2)`."""
    speeds: np.ndarray
    """Joint speed limits [rad/s], `(n,)`."""
    home: np.ndarray
    """Where it waits at the start, raised clear of the table [rad], `(n,)`."""
    ready: np.ndarray
    """Where IK starts from and what its posture task leans towards, once turned to face the point [rad]."""
    pan: int | None
    """The joint that turns the arm about the vertical (turned to face a point before IK), if any ..."""
    base: np.ndarray
    """Where its base stands, `(3,)` [m] ..."""
    yaw: float
    """... and the direction [rad] its tip points at `ready` (the pan joint's zero turns the arm there)."""
    tip_site: str
    """The site at the centre of the finger's tip sphere."""
    tip_radius: float
    shoulder: np.ndarray
    """The centre of its reach, `(3,)` [m] ..."""
    length: float
    """... and the farthest the tip gets from it [m]."""
    min_reach: float
    """An object's centre must be at least this far from the base, horizontally [m] ..."""
    max_reach: float
    """... and at most this far."""
    build: Callable[[mujoco.MjSpec, bool], None]
    """Adds the arm to a spec: with collisions, tip, touch sensor and servos (True), or its kinematics only."""
    base_body: str
    """The root body of the arm in the scene model."""
    table_margin: float = 0.25
    pan_sign: float = 1.0
    """+1 if the pan joint turns the arm anticlockwise seen from above, -1 if clockwise."""

    def add_to(self, spec: mujoco.MjSpec) -> None:
        self.build(spec, True)

    def kinematic_model(self) -> mujoco.MjModel:
        """The arm alone (no table, object, collisions or actuators), standing where the scene has it: for IK."""
        spec = mujoco.MjSpec()
        spec.compiler.degree = False
        self.build(spec, False)
        return spec.compile()

    def reaches(self, x: float, y: float) -> bool:
        return self.min_reach <= math.hypot(x - self.base[0], y - self.base[1]) <= self.max_reach

    def reach_text(self) -> str:
        return f"{self.min_reach} to {self.max_reach} m from its base at ({self.base[0]:.2f}, {self.base[1]:.2f})"

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "joints": list(self.joints)}

    def write_motion(self, motion: ArmMotion, periods: int) -> dict[str, Any]:
        return {"joints": motion.to_dict(periods)}

    def read_motion(self, data: dict[str, Any], periods: int) -> ArmMotion:
        if "joints" not in data:
            raise ValueError(f"the robot is {self.name}, so every push needs its joint trajectories")
        motion = ArmMotion.from_dict(data["joints"], self)
        if len(motion.line) != periods + 1:
            raise ValueError(f"an arm push of {periods} periods needs {periods + 1} rows in its push trajectory")
        return motion

    def motion_time(self, motion: ArmMotion, periods: int) -> float:
        return motion.duration(periods)

    def attach(self, world: Sim) -> ArmDriver:
        return ArmDriver(world, self)


@dataclass(frozen=True)
class ArmMotion:
    """The joint trajectories that make one push."""

    approach: np.ndarray
    """From the arm's configuration before the push to the pre-push one, `(k, n + 1)`."""
    line: np.ndarray
    """Along the push line, one row per control period, `(periods + 1, n + 1)`."""
    back: int
    """Control periods of the line the tip retreats along after the push (fewer if it stopped sooner) ..."""
    stride: int = 1
    """... taking this many of them in each control period (1: at the push's speed, where a joint would
    outrun its speed limit at RETREAT_STRIDE)."""

    def retreat(self, periods: int) -> np.ndarray:
        """Back along the line from where the push stopped after `periods` control periods, `(r + 1, n + 1)`."""
        first = max(0, periods - self.back)
        rows = self.line[[*range(periods, first, -self.stride), first], 1:]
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
    def from_dict(cls, data: dict[str, Any], arm: Arm) -> ArmMotion:
        approach, line, retreat = (_trajectory(data[key], key, arm) for key in ("approach", "push", "retreat"))
        if not np.array_equal(approach[-1, 1:], line[0, 1:]):
            raise ValueError("an arm push's approach must end where its push trajectory starts")
        # The retreat's stride is 1 or RETREAT_STRIDE, and its rows say how far back it went (to within a stride).
        steps, periods = len(retreat) - 1, len(line) - 1
        for stride in (1, RETREAT_STRIDE):
            for back in range((steps - 1) * stride + 1, steps * stride + 1):
                motion = cls(approach, line, back, stride)
                if np.array_equal(motion.retreat(periods), retreat):
                    return motion
        raise ValueError("an arm push's retreat must be its push trajectory run backwards")


def _trajectory(value: Any, name: str, arm: Arm) -> np.ndarray:
    n = len(arm.joints)
    rows = finite_numbers(value, (-1, n + 1), f"joint trajectory {name!r}", f"two or more rows of [t, q1..q{n}]")
    if len(rows) < 2:
        raise ValueError(f"joint trajectory {name!r} must be two or more rows of [t, q1..q{n}], got {len(rows)}")
    span_ = np.diff(rows[:, 0])
    if np.any(span_ <= 0):
        raise ValueError(f"joint trajectory {name!r} must have increasing times")
    if np.any(rows[:, 1:] < arm.limits[:, 0] - 1e-9) or np.any(rows[:, 1:] > arm.limits[:, 1] + 1e-9):
        raise ValueError(f"joint trajectory {name!r} leaves the arm's joint limits")
    if np.any(np.abs(np.diff(rows[:, 1:], axis=0)) > arm.speeds * span_[:, None] * (1 + 1e-9)):
        raise ValueError(f"joint trajectory {name!r} moves a joint faster than its speed limit")
    return rows


class ArmDriver:
    """An arm in one World (`Driver`): its servos, fingertip IK, approach planning, and the time spent in each."""

    def __init__(self, world: Sim, arm: Arm) -> None:
        self.world = world
        self.arm = arm
        model = world.model
        self._qpos = span([model.joint(j).qposadr[0] for j in arm.joints])
        self._dof = span([model.joint(j).dofadr[0] for j in arm.joints])
        self._act = span([model.actuator_actadr[model.actuator(j).id] for j in arm.joints])
        self._ctrl = span([model.actuator(j).id for j in arm.joints])
        self._escape: tuple[tuple[bytes, bytes], np.ndarray | None] | None = None
        self.ik_s = 0.0
        """Wall time spent in IK [s] ..."""
        self.ompl_s = 0.0
        """... and in approach planning [s]."""

    @functools.cached_property
    def ik(self) -> ArmIK:
        """Fingertip IK (mink), made on first use."""
        return ArmIK(self.arm)

    @functools.cached_property
    def approach(self) -> ApproachPlanner:
        """The approach planner (OMPL) on a copy of the scene, made on first use."""
        return ApproachPlanner(self.world.model, self.arm)

    # --- servos ----------------------------------------------------------------------------
    def park(self) -> None:
        self.hold(self.arm.home)

    def hold(self, q: np.ndarray) -> None:
        data = self.world.data
        data.qpos[self._qpos] = q
        data.qvel[self._dof] = 0.0
        data.act[self._act] = q
        data.ctrl[self._ctrl] = 0.0

    def configuration(self) -> np.ndarray:
        return self.world.data.act[self._act].copy()

    def drive(self, trajectory: np.ndarray) -> None:
        """Run a joint `trajectory` `(k, n + 1)` through the servos, segment by segment; it ends at rest."""
        for k in range(len(trajectory) - 1):
            self.drive_segment(trajectory, k)
        self.world.data.ctrl[self._ctrl] = 0.0

    def drive_segment(self, trajectory: np.ndarray, k: int) -> None:
        """Move the set-points at constant velocity from where they are to row `k + 1` of `trajectory`.

        Aiming at each waypoint from the set-points as they are (not from row `k`) keeps the
        trajectory absolute: rounding never accumulates, and an arm that starts elsewhere
        joins the trajectory at its first segment. The velocity stays commanded afterwards.
        """
        duration = trajectory[k + 1, 0] - trajectory[k, 0]
        self.world.data.ctrl[self._ctrl] = (trajectory[k + 1, 1:] - self.configuration()) / duration
        self.world.step(self.world.steps_for(duration))

    # --- pushes ----------------------------------------------------------------------------
    def realise(self, push: Line, u: np.ndarray, dt: float) -> Line | None:
        """The push started NEAR_GAP short of where the tip first meets the object, as joint motion; None if it
        never meets it (or starts inside it), or the arm cannot make it."""
        # The approach planner's seed comes from the draw itself: the same u, the same push.
        seed = int.from_bytes(hashlib.blake2b(np.asarray(u, dtype=float).tobytes(), digest_size=8).digest(), "little")
        self.approach.set_scene(self.world.data.qpos)
        start = near_start(push, self.approach.tip_clearance, NEAR_GAP)
        if start is None:
            return None
        motion = self.motion(start, push.end, push.speed, dt, seed)
        return None if motion is None else dataclasses.replace(push, start=start, motion=motion)

    def anchor(self, push: Line, line: Line, dt: float) -> Line:
        motion = self.motion(line.start, line.end, line.speed, dt, seed=0)
        if motion is None or len(motion.line) < len(push.motion.line):
            return push
        return dataclasses.replace(line, motion=motion)

    def start_displaced(self, push: Line, dt: float) -> tuple[Line, int]:
        """The arm runs its joint trajectories as planned (its approach joins them from wherever it is)."""
        return push, 0

    def begin(self, push: Line) -> bool:
        self.drive(push.motion.approach)
        return True

    def advance(self, push: Line, period: int, dt: float) -> None:
        self.drive_segment(push.motion.line, period)

    def withdraw(self, push: Line, periods: int) -> None:
        self.drive(push.motion.retreat(periods))

    def times(self) -> dict[str, float]:
        return {"ik": self.ik_s, "ompl": self.ompl_s}

    def out_of_sight(self) -> list[int]:
        """An arm waits in sight, at its home configuration."""
        return []

    @contextlib.contextmanager
    def _timer(self, part: str) -> Iterator[None]:
        """Add the wall time of the block to `ik_s` or `ompl_s`."""
        clock = time.perf_counter()
        try:
            yield
        finally:
            setattr(self, f"{part}_s", getattr(self, f"{part}_s") + time.perf_counter() - clock)

    def motion(self, start: np.ndarray, end: np.ndarray, speed: float, dt: float, seed: int) -> ArmMotion | None:
        """The motion that pushes the tip from `start` to `end` `(3,)` at `speed` [m/s], or None if the arm cannot.

        The approach starts where the arm holds now, around the object where it is now, and
        ends STANDOFF behind `start` on the line (less where the tip would come within
        TABLE_GAP of the table), clear of the object; one joint segment at up to LEAD_SPEED
        takes the tip on to `start`. `seed` seeds the approach planner. Reads the World's
        state, changes nothing in it.
        """
        arm = self.arm
        reach = arm.length - REACH_MARGIN
        direction = (end - start) / np.linalg.norm(end - start)
        rise = (start[2] - arm.tip_radius - TABLE_GAP) / direction[2] if direction[2] > 0 else STANDOFF
        back = min(STANDOFF, max(0.0, rise))
        standoff = start - back * direction
        if max(np.linalg.norm(p - arm.shoulder) for p in (standoff, start, end)) > reach:
            return None
        with self._timer("ik"):
            pre = self.ik.solve(start)
            if pre is not None and back > 1e-6:
                lead = self.ik.track_line(pre, start, standoff, speed, dt)  # back from the start: where to approach
            else:
                lead = None if pre is None else pre[None]
        self.approach.set_scene(self.world.data.qpos)
        # Most lines start the arm in the object (the tip behind another face, a link on it): cheap to see.
        # The last stretch, from the standoff to the start, is not checked: like the push, it runs in the
        # simulator (the finger's rod there comes nearer the object than LINK_CLEARANCE lets an approach).
        if lead is None or not self.approach.valid(lead[-1]):
            return None
        with self._timer("ik"):
            path = self.ik.track_line(pre, start, end, speed, dt)
        if path is None:
            return None
        escape = self.escape(self.configuration(), dt)
        if escape is None:
            return None
        with self._timer("ompl"):
            joints = self.approach.plan(escape[-1], lead[-1], seed)
        if joints is None:
            return None
        line = np.column_stack([np.arange(len(path)) * dt, path])
        approach = timed(np.vstack([escape[:-1], joints]), dt, arm.speeds)
        if len(lead) > 1:  # the last stretch, from the standoff on to the start
            stretch = max(timed(lead[[-1, 0]], dt, arm.speeds)[-1, 0], np.ceil(back / (LEAD_SPEED * dt)) * dt)
            approach = np.vstack([approach, np.concatenate([[approach[-1, 0] + stretch], pre])])
        stride = (
            RETREAT_STRIDE if np.all(np.abs(path[RETREAT_STRIDE:] - path[:-RETREAT_STRIDE]) <= arm.speeds * dt) else 1
        )
        return ArmMotion(approach, line, int(np.ceil(RETREAT / (speed * dt))), stride)

    def escape(self, q: np.ndarray, dt: float) -> np.ndarray | None:
        """How the arm gets clear of the object from `q` `(n,)`: waypoints `(k, n)` ending clear, or None.

        Just `q` if it is clear already; else the tip lifted straight up (differential IK)
        to the first clear configuration. After a push the arm is usually still close to
        the object, and every candidate from there starts with the same lift: kept for
        the next call.
        """
        key = (q.tobytes(), self.world.data.qpos.tobytes())  # the arm, and the scene as it is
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
