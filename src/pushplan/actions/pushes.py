"""Pushes: straight finger lines, drawn on the object's free surfaces (SAMPLE RANDOM ACTIONS).

A push is plain data: where the finger centre starts, where its line ends, its speed,
and the motion the robot makes of it (`motion`: an arm's joint trajectories; the
robot's own data). Executing one is `begin` (the robot brings its tip to the start,
moving), some number of control periods, then `finish` (the robot withdraws, the object
settles), each through the World's robot driver: the planner and `replay` both go
through these, so a replay repeats the planner's physics exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from pushplan.errors import PushplanError, short
from pushplan.geometry.poses import Pose, finite_numbers, quat_to_mat
from pushplan.robots.base import TABLE_GAP, TIP_RADIUS
from pushplan.sim.world import World

if TYPE_CHECKING:
    from pushplan.config.problem import Problem

CONTACT_NORMAL_Z = -0.9
"""A flat surface whose outward normal has a z below this ..."""
CONTACT_HEIGHT = 0.003
"""... and that lies this close to the table top [m] is in contact with the table."""
TABLE_CLEARANCE = TIP_RADIUS + TABLE_GAP
"""The centre of a tip of radius 0.015 m keeps this high above the table along a push [m]."""
PUSH_UNIFORMS = 6
"""A push is picked by this many numbers in [0, 1] (`push_at_inplace`)."""


@dataclass(frozen=True)
class Push:
    """A straight-line finger motion: centre from `start` towards `end` `(3,)` [m] at `speed` [m/s].

    Made by a robot, it carries what the robot makes of the line (`motion`: for an arm,
    its joint trajectories; None for the free finger).
    """

    start: np.ndarray
    end: np.ndarray
    speed: float
    motion: Any = field(default=None, compare=False, repr=False)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    @property
    def velocity(self) -> np.ndarray:
        return (self.end - self.start) * (self.speed / self.length)

    def periods(self, dt: float) -> int:
        """How many control periods of `dt` [s] take the finger to the end of the line (an arm's track has as many)."""
        return max(1, int(np.ceil(self.length / (self.speed * dt))))

    def to_dict(self) -> dict:
        """The line (the robot writes its motion: `Robot.write_motion`)."""
        return {"start": self.start.tolist(), "end": self.end.tolist(), "speed": self.speed}

    @classmethod
    def from_dict(cls, data: dict, motion: Any = None) -> Push:
        """Read the line; a bad key raises ValueError saying which and why (`speed must be > 0, got -0.1`)."""
        start, end = (finite_numbers(data[key], (3,), key, "3 numbers [x y z] [m]") for key in ("start", "end"))
        speed = data["speed"]
        if not (isinstance(speed, (int, float)) and not isinstance(speed, bool) and math.isfinite(speed)):
            raise ValueError(f"speed must be a finite number [m/s], got {short(speed)}")
        if speed <= 0:
            raise ValueError(f"speed must be > 0, got {speed!r}")
        if np.linalg.norm(end - start) < 1e-9:
            raise ValueError(f"start and end are the same point {start.tolist()}")
        return cls(start, end, float(speed), motion)


def free_surfaces(world: World, pose: Pose) -> list[int]:
    """Indices of the object's surfaces at `pose` that do not touch the table."""
    rot = quat_to_mat(pose[3:])
    free = []
    for i, surface in enumerate(world.shape.surfaces):
        if surface.faces_one_way:  # down and low, it lies on the table (a tube always has a free side)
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
    never meets it, or the robot cannot make it) is drawn again, at most `tries` times a
    push. `world` must hold the object at `pose`; the free finger is moved about to check
    start positions (hence in place).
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
    u[4:6] the points on them; a cylinder's side may give both: a chord through it); the
    line through them, extended by `distance` [m] beyond each (`push_through`), is the
    push the robot makes of it (`Driver.realise`): started just short of where the tip
    first meets the object (an arm's as joint motion); None when the robot cannot make it
    (a line that starts the tip inside the object or misses it; the finger's, one that
    starts it in an obstacle; an arm's, one it cannot follow or approach).
    This is the whole push action space: the planners of `pushplan.planning.registry` search
    the same one through it. `free`: `free_surfaces(world, pose)`, if known.
    """
    surfaces = world.shape.surfaces
    free = free_surfaces(world, pose) if free is None else free
    if len(free) < 2:
        return None
    rot, origin = quat_to_mat(pose[3:]), pose[:3]
    areas = np.array([surfaces[i].area for i in free])
    first = _pick(u[0], areas)
    others = areas.copy()
    if surfaces[free[first]].faces_one_way:
        others[first] = 0.0  # two points of it would give a line along it, not through the object
    second = _pick(u[1], others)
    p1 = rot @ surfaces[free[first]].point(u[2:4]) + origin
    p2 = rot @ surfaces[free[second]].point(u[4:6]) + origin
    push = push_through(p1, p2, distance, speed, clearance=world.robot.tip_radius + TABLE_GAP)
    if push is None:
        return None
    return world.driver.realise(push, u, dt)


def push_through(
    p1: np.ndarray, p2: np.ndarray, distance: float, speed: float, clearance: float = TABLE_CLEARANCE
) -> Push | None:
    """The push along the line through surface points `p1` then `p2` `(3,)`, extended by `distance` [m].

    The finger's centre cannot go lower than `clearance` [m], so points below it are
    lifted to it (the sphere's lower side still meets them), and an extension that
    would dip below it is cut where it crosses it.
    """
    p1, p2 = p1.copy(), p2.copy()
    p1[2], p2[2] = max(p1[2], clearance), max(p2[2], clearance)
    span = float(np.linalg.norm(p2 - p1))
    if span < 1e-3:
        return None
    u = (p2 - p1) / span
    back = min(distance, (p1[2] - clearance) / u[2]) if u[2] > 0 else distance
    ahead = min(distance, (p2[2] - clearance) / -u[2]) if u[2] < 0 else distance
    return Push(p1 - back * u, p2 + ahead * u, speed)


def run_planned(world: World, push: Push, periods: int, dt: float, settle_time: float) -> bool:
    """Execute a planned push (`periods` control periods) on a world where the object may not be where the plan expects.

    The robot says how to start it (`Driver.start_displaced`): the free finger, if it
    would start inside the object, starts further back along the same line instead, and
    runs longer by as much, to the same end point; an arm runs its trajectories as
    planned (its approach joins them from wherever it is). False if the robot finds no
    start (the push is skipped).
    """
    started = world.driver.start_displaced(push, dt)
    if started is None:
        return False
    trial, extra = started
    execute(world, trial, periods + extra, dt, settle_time)
    return True


def anchored(world: World, push: Push, planned: Pose, observed: Pose, dt: float) -> Push:
    """`push` moved with the object: turned and shifted in the plane as the object is from `planned` to `observed`.

    A closed loop that sees the object elsewhere than the plan expected pushes it where
    the plan meant to, relative to the object. The robot makes the push anew along the
    moved line (`Driver.anchor`: an arm from where `world` holds it, as planned where it
    cannot).
    """
    turn = quat_to_mat(observed[3:]) @ quat_to_mat(planned[3:]).T
    yaw = math.atan2(turn[1, 0] - turn[0, 1], turn[0, 0] + turn[1, 1])
    cos, sin = math.cos(yaw), math.sin(yaw)

    def moved(point: np.ndarray) -> np.ndarray:
        x, y = point[:2] - planned[:2]
        return np.array([cos * x - sin * y + observed[0], sin * x + cos * y + observed[1], point[2]])

    return world.driver.anchor(push, Push(moved(push.start), moved(push.end), push.speed), dt)


def closed_loop(world: World, push: Push, planned: Pose, dt: float) -> Push:
    """The push a closed loop runs for `push`, planned from the object at `planned`: `anchored` to the object
    where `world` has it now, if it rests on the same face; as planned if it is exactly there, or on another face."""
    observed, face = world.object_pose(), world.resting_face()
    if np.array_equal(observed, planned) or face is None or face != world.resting_face(planned):
        return push
    return anchored(world, push, planned, observed, dt)


def _pick(u: float, weights: np.ndarray) -> int:
    """The index that `u` in [0, 1] picks with probability proportional to `weights` (for uniform `u`)."""
    cumulative = np.cumsum(weights)
    return int(min(np.searchsorted(cumulative, u * cumulative[-1], side="right"), len(weights) - 1))


def begin(world: World, push: Push) -> bool:
    """Bring the robot to the push's start, ready to move along it; False if the finger would start inside the object.

    The finger is put there, moving; an arm makes its approach motion (simulated).
    """
    return world.driver.begin(push)


def advance(world: World, push: Push, period: int, dt: float) -> None:
    """Run control period `period` of the push (`dt` [s]): the finger keeps moving, an arm takes its next waypoint."""
    world.driver.advance(push, period, dt)


def finish(world: World, push: Push, periods: int, settle_time: float) -> bool:
    """Withdraw after `periods` control periods and let the object come to rest within `settle_time` [s] (True if so).

    The finger is lifted away; an arm retreats back along the line.
    """
    world.driver.withdraw(push, periods)
    return world.settle(settle_time)


def execute(world: World, push: Push, periods: int, dt: float, settle_time: float) -> bool:
    """Run a push open loop for `periods` control periods of `dt` [s], then withdraw and settle."""
    if not begin(world, push):
        world.driver.park()  # never leave the finger inside the object
        return False
    for period in range(periods):
        advance(world, push, period, dt)
    return finish(world, push, periods, settle_time)


@dataclass(frozen=True)
class PushedOnce:
    """What one push did to an object at rest (`push_once`)."""

    before: Pose
    """The object at rest before the push."""
    after: Pose
    """... and after it."""
    touched: bool
    """Whether the push's line meets the object at all."""
    at_rest: bool
    """Whether the object came to rest within the settle time."""
    resting_face: str | None
    """The face it rests on after the push (None: none)."""
    obstacle_poses: np.ndarray | None
    """The movable obstacles' poses after the push, `(m, 7)`; None when there are none."""


def push_once(problem: Problem, push: Push) -> PushedOnce:
    """Rest `problem`'s object at its start among its obstacles, then run `push` open loop with its robot, the
    problem's control period and settle time.

    PushplanError (naming `simulate`'s --push) for a push of no length, one that comes nearer the table than
    `TABLE_CLEARANCE`, or one that starts with the finger inside the object or an obstacle.
    """
    cfg, scene = problem.planner, problem.scene
    if push.length < 1e-6:
        raise PushplanError("--push start and end are the same point")
    if min(push.start[2], push.end[2]) < TABLE_CLEARANCE:
        raise PushplanError(f"--push must keep the finger centre at least {TABLE_CLEARANCE} m above the table")
    world = World(scene)
    before = world.place_at_rest(problem.start, cfg.settle_time, "start")
    if not begin(world, push):
        inside = f"the {scene.object} or an obstacle" if scene.obstacles else f"the {scene.object}"
        raise PushplanError(f"--push starts with the finger inside {inside}")
    touched = world.driver.realise(push, np.zeros(PUSH_UNIFORMS), cfg.dt) is not None
    at_rest = execute(world, push, push.periods(cfg.dt), cfg.dt, cfg.settle_time)
    obstacles = world.obstacle_poses() if world.movable else None
    return PushedOnce(before, world.object_pose(), touched, at_rest, world.resting_face(), obstacles)
