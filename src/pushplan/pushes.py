"""Pushes: straight finger lines, drawn on the object's free surfaces (SAMPLE RANDOM ACTIONS).

A push is plain data: where the finger centre starts, where its line ends, and its
speed. Executing one is `begin` (put the finger at the start, moving), some number of
control periods, then `finish` (withdraw the finger, let the object settle): the planner
and `replay` both go through these, so a replay repeats the planner's physics exactly.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np

from pushplan.arm.pushes import ArmMotion, drive, drive_segment
from pushplan.poses import Pose, quat_to_mat
from pushplan.scene.robots import FINGER_RADIUS
from pushplan.world import World

CONTACT_NORMAL_Z = -0.9
"""A flat surface whose outward normal has a z below this ..."""
CONTACT_HEIGHT = 0.003
"""... and that lies this close to the table top [m] is in contact with the table."""
TABLE_CLEARANCE = FINGER_RADIUS + 0.001
"""The finger's centre keeps at least this high above the table top along a push [m]."""
APPROACH_GAP = 0.002
"""A push starts with the finger this close to the object [m] ..."""
APPROACH_ITERATIONS = 32
"""... found within this many sphere-tracing steps, else the line is taken to miss it."""
OBSTACLE_GAP = 0.001
"""A push whose finger would start this close to an obstacle [m], or closer, is drawn again."""
PUSH_UNIFORMS = 6
"""A push is picked by this many numbers in [0, 1] (`push_at_inplace`)."""


@dataclass(frozen=True)
class Push:
    """A straight-line finger motion: centre from `start` towards `end` `(3,)` [m] at `speed` [m/s].

    Made by the arm, it carries the joint trajectories that realise it (`joints`).
    """

    start: np.ndarray
    end: np.ndarray
    speed: float
    joints: ArmMotion | None = field(default=None, compare=False, repr=False)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    @property
    def velocity(self) -> np.ndarray:
        return (self.end - self.start) * (self.speed / self.length)

    def periods(self, dt: float) -> int:
        """How many control periods of `dt` [s] take the finger to the end of the line."""
        if self.joints is not None:
            return len(self.joints.line) - 1
        return max(1, int(np.ceil(self.length / (self.speed * dt))))

    def to_dict(self, periods: int | None = None) -> dict:
        """The line; an arm's push also its joint trajectories (approach, push cut after `periods`, retreat)."""
        data: dict = {"start": self.start.tolist(), "end": self.end.tolist(), "speed": self.speed}
        if self.joints is not None:
            data["joints"] = self.joints.to_dict(len(self.joints.line) - 1 if periods is None else periods)
        return data

    @classmethod
    def from_dict(cls, data: dict) -> Push:
        start, end, speed = np.asarray(data["start"], float), np.asarray(data["end"], float), float(data["speed"])
        if start.shape != (3,) or end.shape != (3,) or not np.all(np.isfinite([*start, *end, speed])) or speed <= 0:
            raise ValueError(f"a push needs 3-number start and end points and a positive speed, got {data!r}")
        if np.linalg.norm(end - start) < 1e-9:
            raise ValueError(f"a push's start and end are the same point: {data!r}")
        return cls(start, end, speed, ArmMotion.from_dict(data["joints"]) if "joints" in data else None)


def free_surfaces(world: World, pose: Pose) -> list[int]:
    """Indices of the object's surfaces at `pose` that do not touch the table."""
    rot = quat_to_mat(pose[3:])
    free = []
    for i, surface in enumerate(world.shape.surfaces):
        if surface.kind != "tube":
            normal_z = rot[2] @ surface.normal
            height = rot[2] @ surface.center + pose[2]
            if normal_z < CONTACT_NORMAL_Z and height < CONTACT_HEIGHT:
                continue
        free.append(i)
    return free


def sample_pushes_inplace(
    world: World,
    pose: Pose,
    rng: np.random.Generator,
    n: int,
    distance: float,
    speed: float,
    dt: float,
    tries: int = 50,
) -> list[Push]:
    """Up to `n` random pushes on the object at `pose` (the paper's SAMPLE RANDOM ACTIONS).

    Each draw is PUSH_UNIFORMS uniform numbers that `push_at_inplace` maps to a push; a
    draw that gives no push (the line would start the finger inside the object, or
    never meets it) is drawn again, at most `tries` times a push. `world` must hold the
    object at `pose`; the finger is moved about to check start positions (hence in place).
    """
    pushes: list[Push] = []
    free = free_surfaces(world, pose)
    if len(free) < 2:
        return pushes
    for _ in range(n):
        for _ in range(tries):
            push = push_at_inplace(world, pose, rng.random(PUSH_UNIFORMS), distance, speed, dt, free)
            if push is not None:
                pushes.append(push)
                break
    if world.robot == "finger":
        world.park_finger()
    return pushes


def push_at_inplace(
    world: World,
    pose: Pose,
    u: np.ndarray,
    distance: float,
    speed: float,
    dt: float,
    free: list[int] | None = None,
) -> Push | None:
    """The push that the numbers `u` `(PUSH_UNIFORMS,)` in [0, 1] pick on the object at `pose`, or None.

    Uniform `u` gives the paper's random push: two points uniform on the free surface
    area, on two different surfaces (u[0] and u[1] pick the surfaces by area, u[2:4] and
    u[4:6] the points on them); the line through them, extended by `distance` [m] beyond
    each, is the push (`push_through`). The free finger starts it where it meets the
    object (`approach_inplace`); None when that line starts inside the object or an
    obstacle, or misses the object. The arm starts it `distance` before the first point, as joint motion
    (`World.arm.realise`); None when the arm cannot make it.
    This is the whole push action space: the planners of `pushplan.baselines` search
    the same one through it. `free`: `free_surfaces(world, pose)`, if known. The finger
    is left where the last check put it: park it, or restore the state, afterwards.
    """
    surfaces = world.shape.surfaces
    free = free_surfaces(world, pose) if free is None else free
    if len(free) < 2:
        return None
    rot, origin = quat_to_mat(pose[3:]), pose[:3]
    areas = np.array([surfaces[i].area for i in free])
    first = _pick(u[0], areas)
    others = areas.copy()
    others[first] = 0.0
    second = _pick(u[1], others)
    p1 = rot @ surfaces[free[first]].point(u[2:4]) + origin
    p2 = rot @ surfaces[free[second]].point(u[4:6]) + origin
    push = push_through(p1, p2, distance, speed)
    if push is None:
        return None
    if world.robot == "katana":
        # The approach planner's seed comes from the draw itself: the same u, the same push.
        seed = int.from_bytes(hashlib.blake2b(np.asarray(u, dtype=float).tobytes(), digest_size=8).digest(), "little")
        motion = world.arm.realise(push.start, push.end, speed, dt, seed)
        return None if motion is None else Push(push.start, push.end, speed, motion)
    return approach_inplace(world, push)


def push_through(p1: np.ndarray, p2: np.ndarray, distance: float, speed: float) -> Push | None:
    """The push along the line through surface points `p1` then `p2` `(3,)`, extended by `distance` [m].

    The finger's centre cannot go lower than TABLE_CLEARANCE, so points below it are
    lifted to it (the sphere's lower side still meets them), and an extension that
    would dip below it is cut where it crosses it.
    """
    p1, p2 = p1.copy(), p2.copy()
    p1[2], p2[2] = max(p1[2], TABLE_CLEARANCE), max(p2[2], TABLE_CLEARANCE)
    span = float(np.linalg.norm(p2 - p1))
    if span < 1e-3:
        return None
    u = (p2 - p1) / span
    back = min(distance, (p1[2] - TABLE_CLEARANCE) / u[2]) if u[2] > 0 else distance
    ahead = min(distance, (p2[2] - TABLE_CLEARANCE) / -u[2]) if u[2] < 0 else distance
    return Push(p1 - back * u, p2 + ahead * u, speed)


def approach_inplace(world: World, push: Push) -> Push | None:
    """The push started just short of where the finger first meets the object, or None if it never does.

    None too where that start puts the finger in or against an obstacle (within OBSTACLE_GAP).

    The free-flying finger covers the free part of the line instantly instead of
    simulating it, which is the same physics at a fraction of the steps. Found by
    sphere tracing: the finger can always advance by its clearance without touching.
    """
    u = (push.end - push.start) / push.length
    travelled = 0.0
    for _ in range(APPROACH_ITERATIONS):
        clearance = world.finger_clearance(push.start + travelled * u)
        if clearance < 0.0 and travelled == 0.0:
            return None  # it would start inside the object
        if clearance <= APPROACH_GAP:
            break
        travelled += clearance - APPROACH_GAP / 2
        if travelled >= push.length:
            return None
    else:
        return None
    if world.obstacles and world.finger_obstacle_clearance() <= OBSTACLE_GAP:
        return None  # it would start in or against an obstacle
    return Push(push.start + travelled * u, push.end, push.speed)


BACK_OFF_STEP = 0.005
"""A push whose finger would start inside the displaced object backs off along its line by this much at a time [m]."""


def run_planned(world: World, push: Push, periods: int, dt: float, settle_time: float) -> bool:
    """Execute a planned push (`periods` control periods) on a world where the object may not be where the plan expects.

    If the finger would start inside the object, it starts further back along the same
    line instead, and runs longer by as much, to the same end point. False if even
    that finds no start outside the object (the push is skipped).
    """
    if push.joints is not None:
        # The arm runs its joint trajectories as planned (its approach joins them from wherever it is).
        execute(world, push, periods, dt, settle_time)
        return True
    u = (push.end - push.start) / push.length
    back = 0.0
    while True:
        start = push.start - back * u
        trial = Push(start, push.end, push.speed)
        if begin(world, trial):
            break
        if back > 0.2:
            world.park_finger()
            return False
        back += BACK_OFF_STEP
    extra = math.ceil(back / (push.speed * dt)) if back > 0 else 0
    execute(world, trial, periods + extra, dt, settle_time)
    return True


def anchored(world: World, push: Push, planned: Pose, observed: Pose, dt: float) -> Push:
    """`push` moved with the object: turned and shifted in the plane as the object is from `planned` to `observed`.

    A closed loop that sees the object elsewhere than the plan expected pushes it where
    the plan meant to, relative to the object. The arm's push is realised anew along the
    moved line, from where `world` holds the arm (as planned where it cannot be).
    """
    turn = quat_to_mat(observed[3:]) @ quat_to_mat(planned[3:]).T
    yaw = math.atan2(turn[1, 0] - turn[0, 1], turn[0, 0] + turn[1, 1])
    cos, sin = math.cos(yaw), math.sin(yaw)

    def moved(point: np.ndarray) -> np.ndarray:
        x, y = point[:2] - planned[:2]
        return np.array([cos * x - sin * y + observed[0], sin * x + cos * y + observed[1], point[2]])

    line = Push(moved(push.start), moved(push.end), push.speed)
    if push.joints is None:
        return line
    motion = world.arm.realise(line.start, line.end, line.speed, dt, seed=0)
    if motion is None or len(motion.line) < len(push.joints.line):
        return push
    return Push(line.start, line.end, line.speed, motion)


def _pick(u: float, weights: np.ndarray) -> int:
    """The index that `u` in [0, 1] picks with probability proportional to `weights` (for uniform `u`)."""
    cumulative = np.cumsum(weights)
    return int(min(np.searchsorted(cumulative, u * cumulative[-1], side="right"), len(weights) - 1))


def begin(world: World, push: Push) -> bool:
    """Bring the robot to the push's start, ready to move along it; False if the finger would start inside the object.

    The finger is put there, moving; the arm makes its approach motion (simulated).
    """
    if push.joints is not None:
        drive(world, push.joints.approach)
        return True
    world.set_finger(push.start, push.velocity)
    return not world.finger_overlaps_object()


def advance(world: World, push: Push, period: int, dt: float) -> None:
    """Run control period `period` of the push (`dt` [s]): the finger keeps moving, the arm takes its next waypoint."""
    if push.joints is not None:
        drive_segment(world, push.joints.line, period)
    else:
        world.step(world.steps_for(dt))


def finish(world: World, push: Push, periods: int, settle_time: float) -> bool:
    """Withdraw after `periods` control periods and let the object come to rest within `settle_time` [s] (True if so).

    The finger is lifted away; the arm retreats back along the line.
    """
    if push.joints is not None:
        drive(world, push.joints.retreat(periods))
    else:
        world.park_finger()
    return world.settle(settle_time)


def execute(world: World, push: Push, periods: int, dt: float, settle_time: float) -> bool:
    """Run a push open loop for `periods` control periods of `dt` [s], then withdraw and settle."""
    if not begin(world, push):
        world.park_finger()  # never leave the finger inside the object
        return False
    for period in range(periods):
        advance(world, push, period, dt)
    return finish(world, push, periods, settle_time)
