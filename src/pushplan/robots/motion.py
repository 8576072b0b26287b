"""Collision-free approach motions of an arm, planned in joint space with OMPL (RRTConnect).

A configuration is valid when no moving link of the arm comes within LINK_CLEARANCE of
anything in the scene that is not the arm (the table, the object, any other body the
model has), nor of the arm's own base where its collision bits say so, and the
finger's tip does not touch the object or go into the table (links that only a
vertical pan joint turns keep their height, and are not checked against the table), on a copy of the scene's
model with the object where it is now. When the straight joint-space motion is free
(OMPL's motion validator says so) it is the path; otherwise a path is planned with
RRTConnect and shortened with OMPL's path simplifier (vertex reduction, then rope
shortcutting: on approaches sampled from plans, paths as short as its full
`simplifyMax` gives, in a tenth of the time). Paths are timed: every segment runs at a
constant joint velocity, its slowest joint at APPROACH_SPEED of its speed limit, in
whole control periods.

OMPL draws from one process-wide random generator whose seed can only be set before
its planners are made: each plan sets it from its own seed and builds its planner
afresh, under one lock, so that a path depends on its seed alone, whatever thread asks.
"""

from __future__ import annotations

import copy
import itertools
import threading

import mujoco
import numpy as np

from pushplan._ompl import bounds, quiet
from pushplan.robots.base import TIP_GEOM, ArmLike

LINK_CLEARANCE = 0.01
"""The arm's links keep this far from the table, the object and anything else [m] ..."""
TIP_CLEARANCE = 0.002
"""... and the finger's tip this far from the object (it may come down to the table) [m]."""
APPROACH_SPEED = 0.8
"""Approach motions run at this fraction of the joint speed limits."""
PLANNER_ITERATIONS = 100
"""RRTConnect gives up after this many iterations (a count, not a time, so it is repeatable)."""
CHECK_RESOLUTION = 0.008
"""Motions are checked at this fraction of the joint space's extent (about 0.08 rad)."""

_OMPL_LOCK = threading.Lock()
CHECK_BIT = 1 << 30
"""A collision bit of the checker's own: every moving link against every geom that is not the arm's."""


class ApproachPlanner:
    """Joint-space paths for `arm` in a scene model, around the object (and anything else) where it is."""

    def __init__(self, model: mujoco.MjModel, arm: ArmLike) -> None:
        self.model = copy.copy(model)
        self.data = mujoco.MjData(self.model)
        self.arm = arm
        self.joints = np.array([self.model.joint(j).qposadr[0] for j in arm.joints])
        robot, moving = _arm_bodies(self.model, arm)
        self._tip = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, TIP_GEOM)
        self._table = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "table")
        self._object = np.flatnonzero(self.model.geom_bodyid == self.model.body("object").id)
        self._arm = np.zeros(self.model.ngeom, dtype=bool)
        # Links turned only by a vertical pan joint keep their height: their clearance to the table never changes,
        # and is not checked (a shoulder that sits low on its base would otherwise rule out every configuration).
        level = moving - _arm_bodies(self.model, arm, first=1)[1] if arm.pan == 0 and len(arm.joints) > 1 else set()
        self._level = np.zeros(self.model.ngeom, dtype=bool)
        for g in range(self.model.ngeom):
            body = self.model.geom_bodyid[g]
            if body in moving and self.model.geom_contype[g]:
                self._arm[g] = True
                self._level[g] = body in level
                # A margin makes MuJoCo report contacts this far out; `valid` sorts them by pair.
                self.model.geom_margin[g] = LINK_CLEARANCE
                self.model.geom_contype[g] |= CHECK_BIT
            elif body not in robot:
                # Whatever else is in the scene (table, object, obstacles) is checked against every
                # moving link, whatever its own collision bits (this copy never simulates).
                self.model.geom_conaffinity[g] |= CHECK_BIT
        # The broad phase filters by the bodies' bits (each the union of its geoms'): update them too.
        for b in range(self.model.nbody):
            geoms = self.model.geom_bodyid == b
            self.model.body_contype[b] = np.bitwise_or.reduce(self.model.geom_contype[geoms], initial=0)
            self.model.body_conaffinity[b] = np.bitwise_or.reduce(self.model.geom_conaffinity[geoms], initial=0)

    def set_scene(self, qpos: np.ndarray) -> None:
        """Put the object (and anything else in `qpos`) where the scene has it now."""
        self.data.qpos[:] = qpos

    def tip_clearance(self, point: np.ndarray) -> float:
        """Signed distance [m] from the finger's tip sphere, centred at `point` `(3,)`, to the object."""
        mujoco.mj_kinematics(self.model, self.data)
        self.data.geom_xpos[self._tip] = point  # the sphere alone, moved: its distances need only its centre
        return min(mujoco.mj_geomDistance(self.model, self.data, self._tip, int(g), 1.0, None) for g in self._object)

    def valid(self, q: np.ndarray) -> bool:
        """Is arm configuration `q` `(n,)` clear of the table, the object, anything else, and the arm's own base?"""
        data = self.data
        data.qpos[self.joints] = q
        # Contacts need only the geoms' placement: kinematics, then collision detection.
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_collision(self.model, data)
        ncon = data.ncon
        if ncon == 0:
            return True
        pairs, dist = data.contact.geom[:ncon], data.contact.dist[:ncon]
        arm = self._arm[pairs].any(axis=1)
        tip = (pairs == self._tip).any(axis=1)
        table = (pairs == self._table).any(axis=1)
        limit = np.where(tip, np.where(table, 0.0, TIP_CLEARANCE), LINK_CLEARANCE)
        checked = arm & ~(table & self._level[pairs].any(axis=1))
        return not bool(np.any(checked & (dist < limit)))

    def plan(self, q_from: np.ndarray, q_to: np.ndarray, seed: int) -> np.ndarray | None:
        """A collision-free joint path `(k, n)` from `q_from` to `q_to`, simplified; None if none was found."""
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou

        if not (self.valid(q_from) and self.valid(q_to)):
            return None

        with _OMPL_LOCK, quiet(ou):
            ou.RNG.setSeed(seed % (2**31 - 1) + 1)  # OMPL refuses 0
            n, limits = len(self.arm.joints), self.arm.limits
            space = ob.RealVectorStateSpace(n)
            space.setBounds(bounds(ob, limits[:, 0].tolist(), limits[:, 1].tolist()))
            setup = og.SimpleSetup(space)
            setup.setStateValidityChecker(lambda state: self.valid(np.array([state[i] for i in range(n)])))
            si = setup.getSpaceInformation()
            si.setStateValidityCheckingResolution(CHECK_RESOLUTION)
            setup.setPlanner(og.RRTConnect(si))
            start, goal = space.allocState(), space.allocState()
            for i in range(n):
                start[i], goal[i] = float(q_from[i]), float(q_to[i])
            setup.setStartAndGoalStates(start, goal)
            setup.setup()
            if si.checkMotion(start, goal):
                return np.array([q_from, q_to], dtype=float)  # the straight motion is free: nothing to plan
            budget = {"left": PLANNER_ITERATIONS}

            def out_of_iterations() -> bool:
                budget["left"] -= 1
                return budget["left"] < 0

            setup.solve(ob.PlannerTerminationCondition(out_of_iterations))
            if not setup.haveExactSolutionPath():
                return None
            path = setup.getSolutionPath()
            simplifier = og.PathSimplifier(si)
            simplifier.reduceVertices(path)
            simplifier.ropeShortcutPath(path)
            return np.array([[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())])


def timed(path: np.ndarray, dt: float, speeds: np.ndarray) -> np.ndarray:
    """A joint trajectory `(k, n + 1)` [t, q1..qn] through the waypoints of `path` `(k, n)`, in whole control periods.

    Each segment takes as many periods of `dt` [s] as its slowest joint needs at
    APPROACH_SPEED of its speed limit (`speeds` `(n,)` [rad/s]).
    """
    times = [0.0]
    for a, b in itertools.pairwise(path):
        periods = max(1, int(np.ceil(np.max(np.abs(b - a) / (APPROACH_SPEED * speeds)) / dt)))
        times.append(times[-1] + periods * dt)
    return np.column_stack([times, path])


def _arm_bodies(model: mujoco.MjModel, arm: ArmLike, first: int = 0) -> tuple[set[int], set[int]]:
    """The bodies of the arm (its base body's subtree) and those of them its joints from the `first` on move."""
    root = model.body(arm.base_body).id
    robot = {b for b in range(model.nbody) if _descends(model, b, root)}
    top = min(model.jnt_bodyid[model.joint(j).id] for j in arm.joints[first:])
    moving = {b for b in robot if _descends(model, b, top)}
    return robot, moving


def _descends(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body != ancestor and body != 0:
        body = model.body_parentid[body]
    return body == ancestor
