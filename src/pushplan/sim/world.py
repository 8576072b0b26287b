"""World: the one owner of MuJoCo's `MjModel` and `MjData`.

Simulator state is an explicit value: `snapshot()` returns the `mjSTATE_INTEGRATION`
vector and `restore()` sets it back, so that a push tried twice from the same snapshot
gives bit-identical results. (`mjSTATE_FULLPHYSICS` alone leaves out the solver's warm
start and the controls, and a restored run would then differ in the last bits.)
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from pushplan.config.problem import Placement
from pushplan.config.scene import SceneConfig
from pushplan.errors import InvalidSetting, PushplanError
from pushplan.geometry.poses import (
    Pose,
    quat_between,
    quat_mul,
    rotate,
    rotation_error_deg,
    transform_points,
    translation_error,
    yaw_quat,
)
from pushplan.robots.base import TIP_GEOM, Driver, Robot
from pushplan.robots.registry import robot_for
from pushplan.sim.build import build_model, move_com_inplace
from pushplan.sim.kinds import make_object
from pushplan.sim.objects import ObjectShape
from pushplan.sim.obstacles import obstacle_key

STATE = mujoco.mjtState.mjSTATE_INTEGRATION
REST_SPEED = 2e-3
"""The object is at rest below this linear speed [m/s] ..."""
REST_SPIN = 2e-2
"""... and this angular speed [rad/s]; or (`World.settle`) it moved less than these would move it in a check's
interval while its speeds stay below REST_CHATTER times them."""
REST_CHATTER = 10.0
"""A flat face of a mesh on the table can chatter: the contact points MuJoCo picks among its corners (a hexagonal
cap's six, all as deep) change from step to step, and the object rocks in place at about 1.2 REST_SPIN for ever
without going anywhere. Rest is then told by where it is, not how fast it shakes."""
FACE_TOLERANCE_DEG = 15.0
"""A face rests on the table when its normal is within this angle of straight down."""
OVERLAP_M = 1e-3
"""A start or goal placement overlaps an obstacle when the object goes this far into it [m] (touching is fine)."""
STEP_OVER_M = 0.01
"""A fixture lower than this [m] is no obstacle to a straight slide (`World.way_blocked`): the object tips or rides
over it (the clutter suite's 4 mm sill)."""
OFF_TABLE_Z = -0.01
"""A body whose centre is below this height [m] has fallen off the table."""


class World:
    """A MuJoCo scene of table, object, robot and obstacles, with exact save and restore.

    `robot` is the scene's robot (`pushplan.robots`), `driver` that robot in this World:
    the World steps the simulation, the driver moves the robot.
    """

    def __init__(self, scene: SceneConfig, symmetry: str | None = None) -> None:
        """`symmetry`: the turns that rho and the rotation error ignore (`poses.Symmetry`); None: the object's own."""
        self.scene = scene
        self.shape: ObjectShape = make_object(scene)
        self.symmetry = symmetry or self.shape.symmetry
        self.robot: Robot = robot_for(scene)
        self.model = build_model(scene, self.shape, self.robot)
        self.data = mujoco.MjData(self.model)
        self.diameter = scene.diameter
        self.sim_steps = 0
        """Physics steps taken so far."""
        self.physics_s = 0.0
        """Wall time spent in those steps [s]."""
        self.settle_cap_hits = 0
        """How often `settle` ran out of time before the object came to rest."""
        self.observer: Callable[[World], None] | None = None
        """Called every `observe_every` physics steps (for rendering); it must not change the state."""
        self.observe_every = 0
        self._object_geoms = np.array(
            [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, g.name) for g in self.shape.geoms]
        )
        self._tip_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, TIP_GEOM)
        self._table_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "table")
        self._object_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "object")
        joint = self.model.joint("object")
        self._pose = slice(int(joint.qposadr[0]), int(joint.qposadr[0]) + 7)
        """The object's free joint in qpos [x y z qw qx qy qz] ..."""
        self._twist = slice(int(joint.dofadr[0]), int(joint.dofadr[0]) + 6)
        """... and in qvel."""
        self._touch = int(self.model.sensor("finger_touch").adr[0])
        self._state_size = mujoco.mj_stateSize(self.model, STATE)
        self.obstacles = scene.obstacles
        self._obstacle_geoms = [self.model.geom(f"obstacle{i}").id for i in range(len(self.obstacles))]
        self._static_geoms = [g for g, o in zip(self._obstacle_geoms, self.obstacles, strict=True) if not o.movable]
        self.movable = [i for i, o in enumerate(self.obstacles) if o.movable]
        """Indices of the movable obstacles in `scene.obstacles`."""
        self._movable_qpos = [int(self.model.joint(f"obstacle{i}").qposadr[0]) for i in self.movable]
        # Every free body's velocities (the object's first): the world is at rest when each is.
        self._free_dofs = [self._twist.start] + [int(self.model.joint(f"obstacle{i}").dofadr[0]) for i in self.movable]
        self._probe = mujoco.MjData(self.model) if self.obstacles else None
        """Geometry queries run on this, the obstacles where they start, never on `data`."""
        self._check_movable_clear()
        self.driver: Driver = self.robot.attach(self)
        self.driver.park()
        mujoco.mj_forward(self.model, self.data)

    @functools.cached_property
    def rest(self) -> dict[str, tuple[float, np.ndarray]]:
        """Stable faces: name -> (height of the centre of mass [m], orientation at yaw 0)."""
        return rest_configurations(dataclasses.replace(self.scene, obstacles=()))  # on the bare table

    # --- state -----------------------------------------------------------------------------
    def snapshot(self) -> np.ndarray:
        """The full simulator state, `(nstate,)`."""
        state = np.empty(self._state_size)
        mujoco.mj_getState(self.model, self.data, state, STATE)
        return state

    def restore(self, state: np.ndarray) -> None:
        """Set the simulator back to a `snapshot()` (in place)."""
        mujoco.mj_setState(self.model, self.data, state, STATE)

    def object_pose(self) -> Pose:
        """The object's pose, `(7,)` [x y z qw qx qy qz]."""
        return self.data.qpos[self._pose].copy()

    def place_object(self, pose: Pose) -> None:
        """Teleport the object to `pose` at rest, with the robot parked."""
        pose = np.asarray(pose, dtype=float)
        self.data.qpos[self._pose] = pose
        self.data.qvel[self._twist] = 0.0
        self.driver.park()
        mujoco.mj_forward(self.model, self.data)

    def settle_at(self, pose: Pose, settle_time: float) -> Pose:
        """Put the object down at `pose` and let it settle; the settled pose."""
        self.place_object(pose)
        self.settle(settle_time)
        return self.object_pose()

    def perturb_inplace(
        self,
        friction: float = 1.0,
        finger_friction: float = 1.0,
        mass: float = 1.0,
        com_shift: np.ndarray | None = None,
        *,
        obstacle_friction: Sequence[float] = (),
        obstacle_mass: Sequence[float] = (),
    ) -> None:
        """Make this World's physics differ from the nominal model, as a real object's would.

        Scales the object-table and finger-object friction and the object's mass (and
        inertia, as for a denser material) by the given factors, and moves its centre of
        mass by `com_shift` `(3,)` [m] in its body frame (`move_com_inplace`: this World's
        scene must have a `com_offset`, as `perturbation.real_world` gives it one).
        `obstacle_friction` and `obstacle_mass` (one factor per movable obstacle, in `movable`'s
        order, or none) scale each movable obstacle's own friction (that of every contact it
        makes) and its mass and inertia.
        """
        model = self.model
        model.geom_friction[self._table_geom, 0] *= friction
        model.geom_friction[self._tip_geom, 0] *= finger_friction
        model.body_mass[self._object_body] *= mass
        model.body_inertia[self._object_body] *= mass
        if com_shift is not None:
            move_com_inplace(model, com_shift)
        for name, factors in (("obstacle_friction", obstacle_friction), ("obstacle_mass", obstacle_mass)):
            if len(factors) not in (0, len(self.movable)):
                raise PushplanError(f"{name} needs a factor per movable obstacle ({len(self.movable)}), got {factors}")
        for i, f in zip(self.movable, obstacle_friction, strict=False):
            model.geom_friction[self._obstacle_geoms[i], 0] *= f
        for i, m in zip(self.movable, obstacle_mass, strict=False):
            body = model.body(f"obstacle{i}").id
            model.body_mass[body] *= m
            model.body_inertia[body] *= m

    # --- stepping --------------------------------------------------------------------------
    def steps_for(self, duration: float) -> int:
        return max(1, round(duration / self.model.opt.timestep))

    def step(self, nsteps: int) -> None:
        """Advance `nsteps` physics steps in one C call (split where an observer looks on)."""
        if self.observer is None:
            clock = time.perf_counter()
            mujoco.mj_step(self.model, self.data, nstep=nsteps)
            self.physics_s += time.perf_counter() - clock
            self.sim_steps += nsteps
            return
        # The same physics steps, cut where the observer is due: stepping is unchanged by it.
        while nsteps > 0:
            chunk = min(nsteps, self.observe_every - self.sim_steps % self.observe_every)
            mujoco.mj_step(self.model, self.data, nstep=chunk)
            self.sim_steps += chunk
            nsteps -= chunk
            if self.sim_steps % self.observe_every == 0:
                self.observer(self)

    def at_rest(self) -> bool:
        """Is every free body (the object, the movable obstacles) slower than REST_SPEED and REST_SPIN?"""
        qvel = self.data.qvel
        for adr in self._free_dofs:
            vx, vy, vz, wx, wy, wz = qvel[adr : adr + 6].tolist()
            if vx * vx + vy * vy + vz * vz >= REST_SPEED**2 or wx * wx + wy * wy + wz * wz >= REST_SPIN**2:
                return False
        return True

    def settle(self, max_time: float, check_every: float = 0.05) -> bool:
        """Simulate until every free body is at rest, at most `max_time` [s]; True if they came to rest.

        At rest: slower than REST_SPEED and REST_SPIN now (`at_rest`), or moved no more than those speeds would move
        it since the last check every `check_every` [s], shaking in place below REST_CHATTER times them.
        """
        nsteps = self.steps_for(check_every)
        before = self._free_poses()
        for _ in range(max(1, math.ceil(max_time / check_every))):
            self.step(nsteps)
            after = self._free_poses()
            if self.at_rest() or self._still(before, after, check_every):
                return True
            before = after
        self.settle_cap_hits += 1
        return False

    def _free_poses(self) -> np.ndarray:
        """`(k, 7)`: the object's pose and each movable obstacle's, now."""
        starts = [self._pose.start, *self._movable_qpos]
        return np.array([self.data.qpos[a : a + 7] for a in starts])

    def _still(self, before: np.ndarray, after: np.ndarray, interval: float) -> bool:
        """Has every free body stayed where it was (`before`, `interval` [s] ago), only shaking in place?"""
        moved = translation_error(before, after)
        turned = np.radians(rotation_error_deg(before, after))
        if np.any(moved >= REST_SPEED * interval) or np.any(turned >= REST_SPIN * interval):
            return False
        qvel = self.data.qvel
        for adr in self._free_dofs:
            v, w = qvel[adr : adr + 3], qvel[adr + 3 : adr + 6]
            if v @ v >= (REST_CHATTER * REST_SPEED) ** 2 or w @ w >= (REST_CHATTER * REST_SPIN) ** 2:
                return False
        return True

    # --- the robot's tip --------------------------------------------------------------------
    def in_reach(self, x: float, y: float) -> bool:
        """Can the robot reach round an object centred at (`x`, `y`) [m]? (The finger always can.)"""
        return self.robot.reaches(x, y)

    def tip_overlaps_object(self) -> bool:
        """Does the robot's tip, where it is now, penetrate the object?"""
        mujoco.mj_forward(self.model, self.data)
        ncon = self.data.ncon
        tip = np.any(self.data.contact.geom[:ncon] == self._tip_geom, axis=1)
        return bool(np.any(tip & (self.data.contact.dist[:ncon] < 0.0)))

    def tip_clearance(self) -> float:
        """Signed distance [m] from the robot's tip, where qpos puts it, to the object (negative: inside)."""
        # Distances need only the geoms' placement: mj_kinematics is the least that updates it.
        mujoco.mj_kinematics(self.model, self.data)
        return min(
            mujoco.mj_geomDistance(self.model, self.data, self._tip_geom, int(g), 1.0, None) for g in self._object_geoms
        )

    def tip_touches_object(self) -> bool:
        """Does the tip press on the object (its touch sensor, as of the last step)?"""
        # The free finger collides with nothing but the object and the obstacles, and a touch on an
        # obstacle may move the object too, so any touch counts; an arm's tip could touch the table
        # too, but push lines keep it 1 mm above.
        return bool(self.data.sensordata[self._touch] > 0.0)

    def tip_obstacle_clearance(self) -> float:
        """Distance [m] from the robot's tip, where it is now, to the nearest obstacle (negative: inside; inf: none)."""
        model, data = self.model, self.data
        mujoco.mj_kinematics(model, data)
        distances = (mujoco.mj_geomDistance(model, data, self._tip_geom, g, 1.0, None) for g in self._obstacle_geoms)
        return min(distances, default=math.inf)

    # --- obstacles -------------------------------------------------------------------------
    def obstacle_poses(self, state: np.ndarray | None = None) -> np.ndarray:
        """The movable obstacles' poses, `(m, 7)` [x y z qw qx qy qz], now or at `state` (a `snapshot()`)."""
        data = self.data
        if state is not None and self.movable:
            data = self._probe
            mujoco.mj_setState(self.model, data, state, STATE)
        return np.array([data.qpos[a : a + 7] for a in self._movable_qpos]).reshape(-1, 7)

    def place_obstacles(self, poses: np.ndarray | None) -> None:
        """Teleport the movable obstacles to `poses` `(m, 7)` (`obstacle_poses`' order) at rest; None: where the
        scene starts them. Nothing to do without movable obstacles."""
        if not self.movable:
            return
        if poses is not None:
            poses = np.asarray(poses, dtype=float)
            if poses.shape != (len(self.movable), 7) or not np.all(np.isfinite(poses)):
                raise PushplanError(f"movable obstacle poses must be {len(self.movable)} finite 7-number poses")
        starts = self.model.qpos0
        for k, adr in enumerate(self._movable_qpos):
            self.data.qpos[adr : adr + 7] = starts[adr : adr + 7] if poses is None else poses[k]
        for adr in self._free_dofs[1:]:
            self.data.qvel[adr : adr + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def obstacles_in_bounds(self) -> bool:
        """Is every movable obstacle on the table, inside the workspace and within its max_displacement of
        where it started?"""
        if not self.movable:
            return True
        x0, x1, y0, y1 = self.scene.workspace
        for i, pose in zip(self.movable, self.obstacle_poses(), strict=True):
            ob = self.obstacles[i]
            if not (x0 <= pose[0] <= x1 and y0 <= pose[1] <= y1 and pose[2] > OFF_TABLE_Z):
                return False
            if ob.max_displacement is not None and math.hypot(pose[0] - ob.x, pose[1] - ob.y) > ob.max_displacement:
                return False
        return True

    def obstacle_distance(self, pose: Pose, static_only: bool = False) -> tuple[float, int | None]:
        """How far the object at `pose` is from the nearest obstacle where it starts (negative: how deep
        inside), and which one (its index in `scene.obstacles`); (inf, None) if there is none."""
        if not self.obstacles:
            return math.inf, None
        probe = self._probe
        probe.qpos[:] = self.model.qpos0  # the obstacles where they start
        probe.qpos[self._pose] = pose
        mujoco.mj_kinematics(self.model, probe)
        best, which = math.inf, None
        for i, (g, ob) in enumerate(zip(self._obstacle_geoms, self.obstacles, strict=True)):
            if static_only and ob.movable:
                continue
            for o in self._object_geoms:
                d = mujoco.mj_geomDistance(self.model, probe, int(o), g, 0.05, None)
                if d < best:
                    best, which = d, i
        return best, which

    def _check_movable_clear(self) -> None:
        """Raise PushplanError if a movable obstacle starts inside another obstacle (fixtures may overlap)."""
        if not self.movable:
            return
        mujoco.mj_kinematics(self.model, self._probe)
        for i in self.movable:
            for j, g in enumerate(self._obstacle_geoms):
                if j == i:
                    continue
                depth = mujoco.mj_geomDistance(self.model, self._probe, self._obstacle_geoms[i], g, 0.01, None)
                if depth < -OVERLAP_M:
                    raise InvalidSetting(obstacle_key(i), f"is movable and starts inside obstacle[{j}]")

    def overlaps_static(self, pose: Pose) -> bool:
        """Does the object at `pose` overlap a fixed obstacle (RANDOM STATE draws again if so)?"""
        return bool(self._static_geoms) and self.obstacle_distance(pose, static_only=True)[0] < 0.0

    def way_blocked(self, start: Pose, goal: Pose) -> bool:
        """Does a fixture cross the straight line from the object's centre at `start` to its centre at `goal`,
        STEP_OVER_M above the table? A chain of pushes straight at the goal (greedy) would run into it."""
        if not self._static_geoms:
            return False
        model, probe = self.model, self._probe
        mujoco.mj_kinematics(model, probe)  # where the fixtures are (they never move)
        point = np.array([start[0], start[1], STEP_OVER_M])
        line = np.array([goal[0] - start[0], goal[1] - start[1], 0.0])  # a hit at distance 1 is at the goal
        for g in self._static_geoms:
            hit = mujoco.mju_rayGeom(
                probe.geom_xpos[g], probe.geom_xmat[g], model.geom_size[g], point, line, model.geom_type[g]
            )
            if 0.0 <= hit <= 1.0:
                return True
        return False

    # --- geometry --------------------------------------------------------------------------
    def lowest_point(self, pose: Pose) -> float:
        """Height of the object's lowest point at `pose` [m]."""
        return float(np.min(transform_points(pose, self.shape.hull)[:, 2]))

    def on_table(self, pose: Pose) -> bool:
        """Is the object's centre above the table top, inside the workspace and within the robot's reach?"""
        x0, x1, y0, y1 = self.scene.workspace
        return bool(x0 <= pose[0] <= x1 and y0 <= pose[1] <= y1 and pose[2] > -0.01 and self.in_reach(pose[0], pose[1]))

    def resting_face(self, pose: Pose | None = None) -> str | None:
        """The name of the face on the table at `pose` (now, if None), or None if none is."""
        return resting_face(self.shape, self.object_pose() if pose is None else pose)

    def place_at_rest(self, place: Placement, settle_time: float, role: str = "object") -> Pose:
        """Put the object down on the table at `place` and let it settle; the settled pose."""
        return self.settle_at(self.placement_pose(place, role), settle_time)

    def placement_pose(self, place: Placement, role: str = "object") -> Pose:
        """The resting pose of a placement: the face's stable orientation turned by yaw.

        `role` names the placement in the error when an obstacle overlaps it (`start`, `goal`).
        """
        # The first stable face, if none is named.
        face = next(iter(self.rest)) if place.face is None else self.shape.face_name(place.face)
        if face not in self.rest:
            stable = ", ".join(self.rest)
            raise PushplanError(f"the {self.shape.kind} does not rest stably on face {face!r}; stable faces: {stable}")
        z, quat = self.rest[face]
        q = quat_mul(yaw_quat(math.radians(place.yaw_deg)), quat)
        pose = np.concatenate([[place.x, place.y, z], q / np.linalg.norm(q)])
        depth, which = self.obstacle_distance(pose)
        if depth < -OVERLAP_M:
            ob = self.obstacles[which]
            raise InvalidSetting(
                obstacle_key(which),
                f"(a {ob.kind} at ({ob.x}, {ob.y})) overlaps the {role} placed at ({place.x}, {place.y}), "
                f"yaw {place.yaw_deg} deg, on face {face}, by {-depth * 1000:.0f} mm",
            )
        return pose


def resting_face(shape: ObjectShape, pose: Pose) -> str | None:
    """Which of the shape's faces points down at `pose`, within FACE_TOLERANCE_DEG."""
    down = np.array([0.0, 0.0, -1.0])
    best, best_score = None, math.cos(math.radians(FACE_TOLERANCE_DEG))
    for face in shape.faces:
        n = rotate(pose[3:], face.normal)
        score = math.sqrt(max(0.0, 1.0 - n[2] ** 2)) if face.round else float(n @ down)
        if score >= best_score:
            best, best_score = face.name, score
    return best


@functools.lru_cache(maxsize=16)
def rest_configurations(scene: SceneConfig) -> dict[str, tuple[float, np.ndarray]]:
    """Find each face's stable resting orientation by dropping the object on it and letting it settle.

    A face on which the object does not stay (it topples onto another) is left out.
    """
    world = World(scene)
    rest: dict[str, tuple[float, np.ndarray]] = {}
    for face in world.shape.faces:
        target = np.array([1.0, 0.0, 0.0]) if face.round else np.array([0.0, 0.0, -1.0])
        quat = quat_between(face.normal, target)
        pose = np.concatenate([[0.0, 0.0, 0.0], quat])
        pose[2] = 0.001 - world.lowest_point(pose)
        world.place_object(pose)
        if not world.settle(max_time=5.0):
            continue
        final = world.object_pose()
        if resting_face(world.shape, final) == face.name and np.linalg.norm(final[:2]) < 0.02:
            rest[face.name] = (float(final[2]), final[3:] / np.linalg.norm(final[3:]))
    if not rest:
        raise PushplanError(f"the {scene.object} has no stable resting face on the table")
    return rest
