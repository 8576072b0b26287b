"""A PyBullet table: the problem's scene in a second physics engine, as the robot's side of the protocol.

`pushplan robot-sim --engine pybullet` serves the protocol (`pushplan.execution.protocol`) over this
table exactly as it does over MuJoCo: a plan made in MuJoCo is then executed, open or
closed loop, in an engine with its own contact model (Bullet's rigid contacts and
sequential-impulse solver, against MuJoCo's soft convex-optimisation contacts).

The scene is translated from the compiled MuJoCo model of the trial's world
(`perturbation.drawn_model`, so `--perturb` is already in it), never built a second time
from the problem: the object's collision geoms (boxes, cylinders, a mesh object's convex
parts; the polyflap's two flanges), its mass, its inertia about its centre of mass and
that centre's place in the body frame; the table top (a plane at z = 0); the fixtures
(static bodies) and the movable obstacles (free bodies with their masses); gravity and the
physics step.

Frictions. Bullet combines two bodies' friction coefficients by their product, MuJoCo here
by the scene's rules (the table's under the object, the finger's on the object, an
obstacle's own for every contact it makes). With the table and the object both given
sqrt(mu) (mu the object-table friction), the finger mu_f / sqrt(mu) and an obstacle
mu_o / sqrt(mu), the products are MuJoCo's for object-table (mu), finger-object (mu_f),
obstacle-table and object-obstacle (mu_o); only finger-obstacle contacts differ
(mu_f mu_o / mu). Rolling and torsional friction (the table's condim 6, for objects that
roll) go on the object, divided by sqrt(mu) too (Bullet combines them as
a.rolling b.friction + b.rolling a.friction).

The finger is a sphere of the tip's radius that collides with the object and the
obstacles, never the table, dragged along the push line at the push's speed by a fixed
constraint whose force is limited to the MuJoCo finger's servo force (30 N): the PyBullet
way of moving a body along a path through contacts. Between pushes it is lifted away
instantly (teleported 0.8 m above the table), as the MuJoCo finger is. For an arm
(`katana`, `panda`, `mjcf`) the table follows the push's line alone: the tip's straight
line is what touches the object, and the arm's joints stay MuJoCo's business (the
observations carry no configuration).
"""

from __future__ import annotations

import math
import tempfile
import weakref
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pybullet
from scipy.spatial import ConvexHull

from pushplan.actions.pushes import Push
from pushplan.config.problem import Problem
from pushplan.execution.robot_io import Observation
from pushplan.geometry.poses import Pose
from pushplan.robots.base import TIP_GEOM
from pushplan.robots.finger import FINGER_FORCE, FINGER_MASS, FINGER_PARK
from pushplan.sim.perturb import Factors, Perturbation, drawn_model
from pushplan.sim.world import REST_SPEED, REST_SPIN, World

MIN_FRICTION = 1e-6
"""A frictionless table is given this product instead (the square roots above need a positive mu)."""
CHECK_EVERY = 0.05
"""Settling checks whether everything is at rest this often [s], as `World.settle` does."""


def drawn_table(problem: Problem, perturbation: Perturbation, seed: int, trial: int) -> tuple[BulletTable, Factors]:
    """Trial `trial`'s table for `problem` (seed `seed`): the world `robot-sim` over MuJoCo would serve, in PyBullet.

    The same draw as `perturbation.drawn_world` (friction, mass, centre of mass, start), the
    object settled at its displaced start in PyBullet.
    """
    world, start, factors = drawn_model(problem, perturbation, seed, trial)
    table = BulletTable(world, problem.planner.settle_time)
    table.settle_at(start)
    return table, factors


class BulletTable:
    """A `RobotIO` over a PyBullet scene translated from `world`'s compiled model; settling `settle_time` [s] a push.

    One PyBullet physics server (DIRECT: no window) per table, disconnected when the table is dropped or `close`d.
    """

    def __init__(self, world: World, settle_time: float) -> None:
        self.settle_time = settle_time
        self.client = pybullet.connect(pybullet.DIRECT)
        self._finalizer = weakref.finalize(self, _disconnect, self.client)
        model, data = world.model, world.data
        mujoco.mj_forward(model, data)
        self.timestep = float(model.opt.timestep)
        self.steps = 0
        """Physics steps taken so far (the observations' clock: steps x timestep)."""
        c = self.client
        pybullet.setGravity(*model.opt.gravity.tolist(), physicsClientId=c)
        pybullet.setPhysicsEngineParameter(fixedTimeStep=self.timestep, physicsClientId=c)

        table = model.geom("table").id
        mu = max(float(model.geom_friction[table, 0]), MIN_FRICTION)
        root = math.sqrt(mu)
        plane = pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=c)
        self.table = pybullet.createMultiBody(0.0, plane, physicsClientId=c)
        pybullet.changeDynamics(self.table, -1, lateralFriction=root, physicsClientId=c)

        # The object's own geoms: a support's plates (`scene.support`) are MuJoCo's model of contact, not the object.
        own = [model.geom(g.name).id for g in world.shape.geoms]
        self.object = _body(c, model, data, model.body("object").id, own)
        spin, roll = (model.geom_friction[table, 1:3] if model.geom_condim[table] == 6 else np.zeros(2)) / root
        pybullet.changeDynamics(
            self.object, -1, lateralFriction=root, spinningFriction=spin, rollingFriction=roll, physicsClientId=c
        )
        self._object_frame = _inertial_frame(model, model.body("object").id)

        self.obstacles: list[int] = []
        """The movable obstacles' bodies, in the scene's order of them ..."""
        self._obstacle_frames: list[tuple] = []
        """... and their inertial frames in their body frames."""
        for i, ob in enumerate(world.obstacles):
            geom = model.geom(f"obstacle{i}").id
            if ob.movable:
                body = int(model.geom_bodyid[geom])
                uid = _body(c, model, data, body, [geom])
                self.obstacles.append(uid)
                self._obstacle_frames.append(_inertial_frame(model, body))
            else:
                uid = _static_geom(c, model, data, geom)
            own = float(model.geom_friction[geom, 0])
            pybullet.changeDynamics(uid, -1, lateralFriction=own / root, physicsClientId=c)

        tip = model.geom(TIP_GEOM).id
        sphere = pybullet.createCollisionShape(
            pybullet.GEOM_SPHERE, radius=float(model.geom_size[tip, 0]), physicsClientId=c
        )
        self.finger = pybullet.createMultiBody(FINGER_MASS, sphere, basePosition=FINGER_PARK, physicsClientId=c)
        finger_mu = float(model.geom_friction[tip, 0])
        pybullet.changeDynamics(self.finger, -1, lateralFriction=finger_mu / root, physicsClientId=c)
        pybullet.setCollisionFilterPair(self.finger, self.table, -1, -1, 0, physicsClientId=c)
        self.drive = pybullet.createConstraint(
            self.finger, -1, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0], FINGER_PARK, physicsClientId=c
        )
        self.arm = len(world.robot.joints) > 0
        self.park()

    def close(self) -> None:
        """Disconnect from the physics server (also done when the table is dropped)."""
        self._finalizer()

    # --- the robot's side -------------------------------------------------------------------
    def observe(self) -> Observation:
        """The object's pose (its MuJoCo body frame's), the table's clock, and the movable obstacles' poses."""
        obstacles = None
        if self.obstacles:
            frames = zip(self.obstacles, self._obstacle_frames, strict=True)
            obstacles = np.array([self._pose_of(uid, frame) for uid, frame in frames])
        configuration = None if self.arm else np.zeros(0)  # as MuJoCo's finger: no joints
        return Observation(self.object_pose(), self.steps * self.timestep, configuration, obstacles)

    def perform(self, push: Push, *, periods: int, dt: float) -> None:
        """The finger along `push` for `periods` control periods of `dt` [s] at its speed, lifted away, the scene
        settled; nothing (the finger parked) if it would start inside the object, as MuJoCo's finger does."""
        c = self.client
        self._put_finger(push.start)
        if pybullet.getClosestPoints(self.finger, self.object, 0.0, physicsClientId=c):
            self.park()
            return
        pybullet.resetBaseVelocity(self.finger, push.velocity.tolist(), [0, 0, 0], physicsClientId=c)
        steps = max(1, round(periods * dt / self.timestep))
        for k in range(1, steps + 1):
            target = push.start + push.velocity * (k * self.timestep)
            pybullet.changeConstraint(self.drive, target.tolist(), maxForce=FINGER_FORCE, physicsClientId=c)
            self._step(1)
        self.park()
        self.settle()

    # --- the scene --------------------------------------------------------------------------
    def object_pose(self) -> Pose:
        """The object's pose `(7,)` [x y z qw qx qy qz]: its MuJoCo body frame's, as `World.object_pose`."""
        return self._pose_of(self.object, self._object_frame)

    def place_object(self, pose: Pose) -> None:
        """Teleport the object to `pose` (its body frame's) at rest, the finger parked."""
        inertial, turn = pybullet.multiplyTransforms(
            list(pose[:3]), _xyzw(pose[3:]), *self._object_frame, physicsClientId=self.client
        )
        pybullet.resetBasePositionAndOrientation(self.object, inertial, turn, physicsClientId=self.client)
        pybullet.resetBaseVelocity(self.object, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        self.park()

    def settle_at(self, pose: Pose) -> Pose:
        """Put the object down at `pose` and let it settle; the settled pose."""
        self.place_object(pose)
        self.settle()
        return self.object_pose()

    def settle(self) -> bool:
        """Simulate until the object and the movable obstacles are at rest (World's thresholds), at most settle_time."""
        nsteps = max(1, round(CHECK_EVERY / self.timestep))
        for _ in range(max(1, math.ceil(self.settle_time / CHECK_EVERY))):
            self._step(nsteps)
            if self.at_rest():
                return True
        return False

    def at_rest(self) -> bool:
        for uid in [self.object, *self.obstacles]:
            linear, angular = pybullet.getBaseVelocity(uid, physicsClientId=self.client)
            if np.linalg.norm(linear) >= REST_SPEED or np.linalg.norm(angular) >= REST_SPIN:
                return False
        return True

    def park(self) -> None:
        """The finger lifted away, at rest above the table."""
        self._put_finger(FINGER_PARK)

    def _put_finger(self, position: np.ndarray) -> None:
        c = self.client
        pybullet.resetBasePositionAndOrientation(self.finger, list(position), [0, 0, 0, 1], physicsClientId=c)
        pybullet.resetBaseVelocity(self.finger, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        pybullet.changeConstraint(self.drive, list(position), maxForce=FINGER_FORCE, physicsClientId=c)
        pybullet.performCollisionDetection(physicsClientId=c)

    def _step(self, nsteps: int) -> None:
        for _ in range(nsteps):
            pybullet.stepSimulation(physicsClientId=self.client)
        self.steps += nsteps

    def _pose_of(self, uid: int, frame: tuple) -> Pose:
        """A body's MuJoCo pose from PyBullet's, which is its inertial frame's (`frame`: that in the body frame)."""
        c = self.client
        position, turn = pybullet.getBasePositionAndOrientation(uid, physicsClientId=c)
        back = pybullet.invertTransform(*frame, physicsClientId=c)
        origin, q = pybullet.multiplyTransforms(position, turn, *back, physicsClientId=c)
        quat = np.array([q[3], q[0], q[1], q[2]])
        return np.concatenate([origin, quat / np.linalg.norm(quat)])


def _disconnect(client: int) -> None:
    if pybullet.isConnected(physicsClientId=client):
        pybullet.disconnect(physicsClientId=client)


def _xyzw(quat: np.ndarray) -> list[float]:
    """MuJoCo's [w x y z] as PyBullet's [x y z w]."""
    return [float(quat[1]), float(quat[2]), float(quat[3]), float(quat[0])]


def _inertial_frame(model: mujoco.MjModel, body: int) -> tuple[list[float], list[float]]:
    """Where a body's centre of mass and principal axes are in its body frame: (position, [x y z w])."""
    return model.body_ipos[body].tolist(), _xyzw(model.body_iquat[body])


def _shape(model: mujoco.MjModel, geom: int, folder: Path) -> dict[str, Any]:
    """A MuJoCo collision geom as its PyBullet collision shape's arguments; a mesh part written to `folder`."""
    kind, size = int(model.geom_type[geom]), model.geom_size[geom]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return {"shapeType": pybullet.GEOM_BOX, "halfExtents": size.tolist()}
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return {"shapeType": pybullet.GEOM_CYLINDER, "radius": float(size[0]), "height": 2.0 * float(size[1])}
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        # A convex part. PyBullet makes a shape of vertices given in memory only alone, not in a compound:
        # the part goes through a Wavefront file of its convex hull (Bullet's shape is that hull).
        mesh = int(model.geom_dataid[geom])
        start, count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        vertices = model.mesh_vert[start : start + count].astype(float)
        faces = ConvexHull(vertices).simplices + 1
        path = folder / f"part{geom}.obj"
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()] + [f"f {a} {b} {c}" for a, b, c in faces]
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        return {"shapeType": pybullet.GEOM_MESH, "fileName": str(path)}
    raise ValueError(f"geom {model.geom(geom).name!r} of MuJoCo type {kind} has no PyBullet shape here")


def _body(client: int, model: mujoco.MjModel, data: mujoco.MjData, body: int, geoms: list[int]) -> int:
    """A free MuJoCo body (the object, a movable obstacle) as a PyBullet body of its `geoms`, where `data` has it."""
    with tempfile.TemporaryDirectory(prefix="pushplan-bullet-") as folder:
        shapes = [_shape(model, g, Path(folder)) for g in geoms]
        compound = pybullet.createCollisionShapeArray(
            shapeTypes=[s["shapeType"] for s in shapes],
            halfExtents=[s.get("halfExtents", [0, 0, 0]) for s in shapes],
            radii=[s.get("radius", 0.0) for s in shapes],
            lengths=[s.get("height", 0.0) for s in shapes],
            fileNames=[s.get("fileName", "") for s in shapes],
            meshScales=[[1, 1, 1] for _ in shapes],
            planeNormals=[[0, 0, 1] for _ in shapes],
            collisionFramePositions=[model.geom_pos[g].tolist() for g in geoms],
            collisionFrameOrientations=[_xyzw(model.geom_quat[g]) for g in geoms],
            physicsClientId=client,
        )
    ipos, iquat = _inertial_frame(model, body)
    inertial, turn = pybullet.multiplyTransforms(
        data.xpos[body].tolist(), _xyzw(data.xquat[body]), ipos, iquat, physicsClientId=client
    )
    uid = pybullet.createMultiBody(
        float(model.body_mass[body]),
        compound,
        basePosition=inertial,
        baseOrientation=turn,
        baseInertialFramePosition=ipos,
        baseInertialFrameOrientation=iquat,
        physicsClientId=client,
    )
    pybullet.changeDynamics(uid, -1, localInertiaDiagonal=model.body_inertia[body].tolist(), physicsClientId=client)
    return uid


def _static_geom(client: int, model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> int:
    """A fixture (a geom of MuJoCo's world body) as a static PyBullet body where `data` has it."""
    with tempfile.TemporaryDirectory(prefix="pushplan-bullet-") as folder:
        shape = pybullet.createCollisionShape(**_shape(model, geom, Path(folder)), physicsClientId=client)
    turn = np.empty(4)
    mujoco.mju_mat2Quat(turn, data.geom_xmat[geom])
    return pybullet.createMultiBody(
        0.0, shape, basePosition=data.geom_xpos[geom].tolist(), baseOrientation=_xyzw(turn), physicsClientId=client
    )
