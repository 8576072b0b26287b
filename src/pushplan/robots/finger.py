"""Robot `finger`: the paper's finger tip flying free, a sphere of radius 0.015 m on three servoed slides.

It reaches everywhere and needs no motion planning: a push is the tip's straight line,
started just short of where it first meets the object (found by sphere tracing, so
the free part of the line is covered instantly: the same physics at a fraction of the
simulated steps), and after the push the finger is lifted away instantly.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import mujoco
import numpy as np

from pushplan.robots.base import (
    FINGER_BITS,
    TIP_RADIUS,
    Line,
    SceneLike,
    Sim,
    add_servo,
    add_tip,
    add_touch_sensor,
    near_start,
    span,
)

FINGER_MASS = 0.05
"""[kg]; gravity-compensated, so only its inertia matters."""
FINGER_KP = 2000.0
"""Servo stiffness of the finger's integrated-velocity actuators [N/m]."""
FINGER_FORCE = 30.0
"""Largest force the finger applies along each axis [N]."""
FINGER_PARK = np.array([0.0, 0.0, 0.8])
"""Where the finger waits between pushes, well above anything on the table [m]."""
SLIDES = ("finger_x", "finger_y", "finger_z")
APPROACH_GAP = 0.002
"""A push starts with the finger this close to the object [m] ..."""
OBSTACLE_GAP = 0.001
"""A push whose finger would start this close to an obstacle [m], or closer, is drawn again."""
BACK_OFF_STEP = 0.005
"""A push whose finger would start inside the displaced object backs off along its line by this much at a time [m]."""
BACK_OFF_MAX = 0.2
"""... at most this far [m]."""


class Finger:
    """The free-flying finger (`Robot`)."""

    name = "finger"
    joints: tuple[str, ...] = ()
    tip_radius = TIP_RADIUS
    table_margin = 0.15

    def __init__(self, scene: SceneLike) -> None:
        self.scene = scene

    def add_to(self, spec: mujoco.MjSpec) -> None:
        """A sphere on three servoed slide joints, with a touch sensor."""
        finger = spec.worldbody.add_body(name="finger", pos=[0.0, 0.0, 0.0], gravcomp=1.0)
        for axis, joint in zip(np.eye(3), SLIDES, strict=True):
            # Critical damping of the servo: 2 sqrt(kp m).
            finger.add_joint(
                name=joint,
                type=mujoco.mjtJoint.mjJNT_SLIDE,
                axis=axis,
                damping=2.0 * np.sqrt(FINGER_KP * FINGER_MASS),
            )
        add_tip(finger, self.scene.finger_friction, FINGER_BITS, [0.0, 0.0, 0.0], FINGER_MASS, TIP_RADIUS)
        # The rod of the finger (0.10 m, 0.005 m across), for the eye only.
        finger.add_geom(
            name="finger_rod",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.0025, 0.05, 0.0],
            pos=[0.0, 0.0, TIP_RADIUS + 0.05],
            mass=1e-4,
            rgba=[0.3, 0.3, 0.3, 1.0],
            contype=0,
            conaffinity=0,
        )
        add_touch_sensor(spec)
        for joint in SLIDES:
            # The set-point integrates the commanded velocity: a constant control moves the
            # finger along a straight line at constant speed, with position feedback.
            add_servo(spec, joint, FINGER_KP, FINGER_FORCE, (-2.0, 2.0), 2.0)

    def reaches(self, x: float, y: float) -> bool:
        return True

    def reach_text(self) -> str:
        return "anywhere on the workspace"

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "joints": []}

    def write_motion(self, motion: Any, periods: int) -> dict[str, Any]:
        return {}

    def read_motion(self, data: dict[str, Any], periods: int) -> Any:
        if "joints" in data:
            raise ValueError("the robot is finger, so no push may carry arm joints")
        return None

    def motion_time(self, motion: Any, periods: int) -> float | None:
        return None

    def attach(self, world: Sim) -> FingerDriver:
        return FingerDriver(world)


class FingerDriver:
    """The finger in one World (`Driver`)."""

    def __init__(self, world: Sim) -> None:
        self.world = world
        model = world.model
        self._qpos = span([model.joint(j).qposadr[0] for j in SLIDES])
        self._dof = span([model.joint(j).dofadr[0] for j in SLIDES])
        self._act = span([model.actuator_actadr[model.actuator(j).id] for j in SLIDES])
        self._ctrl = span([model.actuator(j).id for j in SLIDES])
        self._body = model.body("finger").id

    def park(self) -> None:
        self._set(FINGER_PARK, np.zeros(3))

    def configuration(self) -> np.ndarray:
        return np.zeros(0)

    def hold(self, q: np.ndarray) -> None:
        """The finger has no joints to hold: nothing to do."""

    def _set(self, position: np.ndarray, velocity: np.ndarray) -> None:
        """Teleport the finger to `position` [m], commanded to move at `velocity` [m/s]."""
        data = self.world.data
        data.qpos[self._qpos] = position
        data.qvel[self._dof] = 0.0
        data.act[self._act] = position
        data.ctrl[self._ctrl] = velocity

    def clearance(self, position: np.ndarray) -> float:
        """Signed distance [m] from the finger, moved to `position`, to the object (negative: inside)."""
        self.world.data.qpos[self._qpos] = position
        return self.world.tip_clearance()

    def realise(self, push: Line, u: np.ndarray, dt: float) -> Line | None:
        """The push started just short of where the finger first meets the object, or None if it never does.

        None too where that start puts the finger in or against an obstacle (within OBSTACLE_GAP).

        The finger is parked afterwards.
        """
        try:
            start = near_start(push, self.clearance, APPROACH_GAP)
            if start is None:
                return None
            if self.world.obstacles and self.world.tip_obstacle_clearance() <= OBSTACLE_GAP:
                return None  # it would start in or against an obstacle
            return dataclasses.replace(push, start=start)
        finally:
            self.park()

    def anchor(self, push: Line, line: Line, dt: float) -> Line:
        return line

    def start_displaced(self, push: Line, dt: float) -> tuple[Line, int] | None:
        """If the finger would start inside the object, start further back along the same line, to the same end."""
        direction = (push.end - push.start) / push.length
        back = 0.0
        while True:
            trial = dataclasses.replace(push, start=push.start - back * direction)
            if self.begin(trial):
                break
            if back > BACK_OFF_MAX:
                self.park()
                return None
            back += BACK_OFF_STEP
        return trial, (math.ceil(back / (push.speed * dt)) if back > 0 else 0)

    def begin(self, push: Line) -> bool:
        self._set(push.start, push.velocity)
        return not self.world.tip_overlaps_object()

    def advance(self, push: Line, period: int, dt: float) -> None:
        self.world.step(self.world.steps_for(dt))

    def withdraw(self, push: Line, periods: int) -> None:
        self.park()

    def times(self) -> dict[str, float]:
        return {"ik": 0.0, "ompl": 0.0}

    def out_of_sight(self) -> list[int]:
        """The finger while parked: 0.8 m above the table centre, out of the picture, but its shadow was a dark disc."""
        parked = np.linalg.norm(self.world.data.xpos[self._body] - FINGER_PARK) < 1e-6
        return [self._body] if parked else []
