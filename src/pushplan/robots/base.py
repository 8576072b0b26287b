"""The robot interface: what differs between pushers, behind two small protocols.

A `Robot` is the pusher as the problem describes it, shared by every World of one
scene (made once, by `pushplan.robots.registry.robot_for`): it adds itself to the
`MjSpec`, knows where it can reach, and reads and writes its part of plan.json. A
`Driver` is that robot inside one World: it parks, holds a configuration, realises a
push line as motion it can make (for an arm: IK, the line, an OMPL approach) and drives
it through its servos. Code outside `pushplan.robots` talks to these two and never asks
which robot it is.

This module also holds what every robot shares: the collision bits, the spherical
finger tip (radius 0.015 m, the paper's set-up) with its touch sensor, and the
integrated-velocity servo.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import mujoco
import numpy as np

# Collision bits. The table touches the object and the arm; the finger tips touch the
# object (the arm's tip the table too); the arm's links touch the table and the object;
# the Katana's forearm, wrist, rod and tip also touch its base and pan column (SELF_BITS),
# but no two moving links touch each other (neighbours overlap at their joints).
TABLE_BITS, TABLE_AFFINITY = 1, 1 | 4
OBJECT_BITS, OBJECT_AFFINITY = 1 | 2, 1 | 2 | 4
FINGER_BITS = 2
ARM_BITS = 4
SELF_BITS = 8

TIP_RADIUS = 0.015
"""Radius of the spherical finger tip [m] (the paper's set-up)."""
FINGER_ROD = 0.10
"""Length of the finger's rod, from the tool flange to the centre of its tip sphere [m]."""
TABLE_GAP = 0.001
"""The finger's lowest point keeps at least this high above the table top along a push [m]."""
TIP_GEOM = "finger_tip"
"""Every robot's tip sphere has this name: the World finds the pusher's contact geom by it."""
TRACE_ITERATIONS = 32
"""`near_start` finds where a line comes near the object within this many sphere-tracing steps, else it misses."""


class SceneLike(Protocol):
    """What a robot reads from the scene (`pushplan.config.scene.SceneConfig`)."""

    robot: str
    workspace: tuple[float, float, float, float]
    finger_friction: float


class Sim(Protocol):
    """What a Driver uses of its World (`pushplan.sim.world.World`)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    scene: Any

    def step(self, nsteps: int) -> None: ...
    def steps_for(self, duration: float) -> int: ...
    def tip_overlaps_object(self) -> bool: ...
    def tip_clearance(self) -> float: ...


class Line(Protocol):
    """A push line (`actions.pushes.Push`): the tip's centre from `start` to `end` at `speed`, and its motion."""

    start: np.ndarray
    end: np.ndarray
    speed: float
    motion: Any

    @property
    def length(self) -> float: ...
    @property
    def velocity(self) -> np.ndarray: ...
    def periods(self, dt: float) -> int: ...


class Robot(Protocol):
    """A pusher as a scene describes it: one per scene, shared by all its Worlds."""

    name: str
    joints: tuple[str, ...]
    """Its joints' names in the scene model, in the order of every configuration `(n,)` [rad]."""
    tip_radius: float
    """Radius of the finger's tip sphere [m]."""
    table_margin: float
    """The table reaches this far beyond the workspace [m] (an arm stands on it)."""

    def add_to(self, spec: mujoco.MjSpec) -> None:
        """Add the robot's bodies, joints, tip sphere, touch sensor and servos to the scene."""

    def reaches(self, x: float, y: float) -> bool:
        """Can it push an object centred at (`x`, `y`) [m]? (Checked for start, goal and RANDOM STATE.)"""

    def reach_text(self) -> str:
        """Where it reaches, for an error message: "... m from its base at (x, y)"."""

    def describe(self) -> dict[str, Any]:
        """What plan.json says of it: its name and joints."""

    def write_motion(self, motion: Any, periods: int) -> dict[str, Any]:
        """A push's motion as plan.json keys, the push stopped after `periods` control periods."""

    def read_motion(self, data: dict[str, Any], periods: int) -> Any:
        """A push's motion from its plan.json entry, checked against the robot (ValueError if wrong)."""

    def motion_time(self, motion: Any, periods: int) -> float | None:
        """How long the robot's joints move for a push stopped after `periods` [s]; None for a robot without joints."""

    def attach(self, world: Sim) -> Driver:
        """The robot in `world` (whose model `add_to` built)."""


class ArmLike(Protocol):
    """What fingertip IK and approach planning read of an arm (`pushplan.robots.arm.Arm`)."""

    joints: tuple[str, ...]
    limits: np.ndarray
    speeds: np.ndarray
    ready: np.ndarray
    pan: int | None
    pan_sign: float
    base: np.ndarray
    yaw: float
    tip_site: str
    base_body: str

    def kinematic_model(self) -> mujoco.MjModel: ...


class Driver(Protocol):
    """A robot inside one World."""

    def park(self) -> None:
        """Teleport to where it waits between plans, still."""

    def configuration(self) -> np.ndarray:
        """The joint angles its servos hold now, `(n,)` [rad] (empty for the free finger)."""

    def hold(self, q: np.ndarray) -> None:
        """Teleport to configuration `q` `(n,)`, still, its servos holding it."""

    def realise(self, push: Line, u: np.ndarray, dt: float) -> Line | None:
        """The push it makes of `push`'s line (drawn by the numbers `u`), or None if it cannot.

        Reads the World's state; the free finger is moved about to check its start.
        """

    def anchor(self, push: Line, line: Line, dt: float) -> Line:
        """`push` made anew along `line` (the same push moved with the object), as planned where it cannot."""

    def start_displaced(self, push: Line, dt: float) -> tuple[Line, int] | None:
        """How to start a planned push on an object that may have moved: (push, extra control periods), or None."""

    def begin(self, push: Line) -> bool:
        """Bring the tip to the push's start, moving along it; False if it would start inside the object."""

    def advance(self, push: Line, period: int, dt: float) -> None:
        """Run control period `period` of the push (`dt` [s])."""

    def withdraw(self, push: Line, periods: int) -> None:
        """Leave the object after `periods` control periods of the push."""

    def times(self) -> dict[str, float]:
        """Wall time spent in `ik` and `ompl` [s] so far."""

    def out_of_sight(self) -> list[int]:
        """The model's bodies of the robot that wait out of the picture now, for a renderer to leave out."""


def add_tip(body: mujoco.MjsBody, friction: float, bits: int, pos: list[float], mass: float, radius: float) -> None:
    """The finger's tip sphere (TIP_GEOM) at `pos` in `body`, and a touch site around it."""
    body.add_geom(
        name=TIP_GEOM,
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[radius, 0.0, 0.0],
        pos=pos,
        mass=mass,
        friction=[friction, 0.0, 0.0],
        rgba=[0.25, 0.35, 0.85, 1.0],
        contype=bits,
        conaffinity=FINGER_BITS if bits == FINGER_BITS else 0,
    )
    # A touch sensor around the tip: cheaper to read each control period than the contact list.
    body.add_site(name="finger_touch", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius * 1.1, 0, 0], pos=pos, group=4)


def add_touch_sensor(spec: mujoco.MjSpec) -> None:
    spec.add_sensor(
        name="finger_touch",
        type=mujoco.mjtSensor.mjSENS_TOUCH,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="finger_touch",
    )


def add_servo(
    spec: mujoco.MjSpec, joint: str, kp: float, force: float, setpoints: tuple[float, float], speed: float
) -> None:
    """A position servo on `joint` whose set-point integrates the commanded velocity (at most `speed`).

    A constant control for a control period moves the set-point linearly from one
    trajectory waypoint to the next; the servo pulls the joint after it with stiffness
    `kp`, at most `force`.
    """
    act = spec.add_actuator(name=joint, target=joint)
    act.trntype = mujoco.mjtTrn.mjTRN_JOINT
    act.set_to_intvelocity(kp=kp)
    act.actlimited = True
    act.actrange = list(setpoints)
    act.ctrllimited = True
    act.ctrlrange = [-speed, speed]
    act.forcelimited = True
    act.forcerange = [-force, force]


def span(indices: list[int] | np.ndarray) -> slice | np.ndarray:
    """`indices` as a slice where they are consecutive (the cheaper index), else as an array."""
    indices = np.asarray(indices, dtype=int)
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices


def near_start(push: Line, clearance: Callable[[np.ndarray], float], gap: float) -> np.ndarray | None:
    """Where along `push` the tip first comes within `gap` [m] of the object `(3,)`; None if it starts
    inside the object or never comes that close.

    `clearance(point)` is the signed distance [m] from the tip, centred at `point`, to the
    object. Found by sphere tracing: the tip can always advance by its clearance without touching.
    """
    direction = (push.end - push.start) / push.length
    travelled = 0.0
    for _ in range(TRACE_ITERATIONS):
        distance = clearance(push.start + travelled * direction)
        if distance < 0.0 and travelled == 0.0:
            return None  # it would start inside the object
        if distance <= gap:
            return push.start + travelled * direction
        travelled += distance - gap / 2
        if travelled >= push.length:
            return None
    return None
