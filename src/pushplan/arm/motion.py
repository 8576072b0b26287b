"""Collision-free approach motions of the arm, planned in joint space with OMPL (RRTConnect).

A configuration is valid when no link of the arm comes within LINK_CLEARANCE of the
table or the object, and the finger's tip does not touch the object or go into the
table, on a copy of the scene's model with the object where it is now. When the straight
joint-space motion is free (OMPL's motion validator says so) it is the path; otherwise a
path is planned with RRTConnect and shortened with OMPL's path simplifier (vertex
reduction, then rope shortcutting: on approaches sampled from plans, paths as short as
its full `simplifyMax` gives, in a tenth of the time). Paths are timed: every
segment runs at a constant joint velocity, its slowest joint at APPROACH_SPEED of its
speed limit, in whole control periods.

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
from pushplan.scene.robots import KATANA_JOINTS, KATANA_LIMITS, KATANA_SPEEDS

LINK_CLEARANCE = 0.01
"""The arm's links keep this far from the table and the object [m] ..."""
TIP_CLEARANCE = 0.002
"""... and the finger's tip this far from the object (it may come down to the table) [m]."""
APPROACH_SPEED = 0.8
"""Approach motions run at this fraction of the joint speed limits."""
PLANNER_ITERATIONS = 100
"""RRTConnect gives up after this many iterations (a count, not a time, so it is repeatable)."""
CHECK_RESOLUTION = 0.008
"""Motions are checked at this fraction of the joint space's extent (about 0.08 rad)."""

_OMPL_LOCK = threading.Lock()


class ApproachPlanner:
    """Joint-space paths for the arm of a scene model, around the object where it is."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = copy.copy(model)
        self.data = mujoco.MjData(self.model)
        self.joints = np.array([self.model.joint(j).qposadr[0] for j in KATANA_JOINTS])
        arm = {b for b in range(self.model.nbody) if self.model.body(b).name.startswith("katana_link")}
        self._tip = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "finger_tip")
        self._table = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "table")
        self._arm = np.zeros(self.model.ngeom, dtype=bool)
        for g in range(self.model.ngeom):
            if self.model.geom_bodyid[g] in arm and self.model.geom_contype[g]:
                self._arm[g] = True
                # A margin makes MuJoCo report contacts this far out; `valid` sorts them by pair.
                self.model.geom_margin[g] = LINK_CLEARANCE

    def set_object(self, qpos: np.ndarray) -> None:
        """Put the object (and anything else in `qpos`) where the scene has it now."""
        self.data.qpos[:] = qpos

    def valid(self, q: np.ndarray) -> bool:
        """Is arm configuration `q` `(5,)` clear of the table, the object and the arm's own base?"""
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
        return not bool(np.any(arm & (dist < limit)))

    def plan(self, q_from: np.ndarray, q_to: np.ndarray, seed: int) -> np.ndarray | None:
        """A collision-free joint path `(k, 5)` from `q_from` to `q_to`, simplified; None if none was found."""
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou

        if not (self.valid(q_from) and self.valid(q_to)):
            return None

        with _OMPL_LOCK, quiet(ou):
            ou.RNG.setSeed(seed % (2**31 - 1) + 1)  # OMPL refuses 0
            space = ob.RealVectorStateSpace(5)
            space.setBounds(bounds(ob, KATANA_LIMITS[:, 0].tolist(), KATANA_LIMITS[:, 1].tolist()))
            setup = og.SimpleSetup(space)
            setup.setStateValidityChecker(lambda state: self.valid(np.array([state[i] for i in range(5)])))
            si = setup.getSpaceInformation()
            si.setStateValidityCheckingResolution(CHECK_RESOLUTION)
            setup.setPlanner(og.RRTConnect(si))
            start, goal = space.allocState(), space.allocState()
            for i in range(5):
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
            return np.array([[path.getState(k)[i] for i in range(5)] for k in range(path.getStateCount())])


def timed(path: np.ndarray, dt: float) -> np.ndarray:
    """A joint trajectory `(k, 6)` [t, q1..q5] through the waypoints of `path` `(k, 5)`, in whole control periods.

    Each segment takes as many periods of `dt` [s] as its slowest joint needs at
    APPROACH_SPEED of its speed limit.
    """
    times = [0.0]
    for a, b in itertools.pairwise(path):
        periods = max(1, int(np.ceil(np.max(np.abs(b - a) / (APPROACH_SPEED * KATANA_SPEEDS)) / dt)))
        times.append(times[-1] + periods * dt)
    return np.column_stack([times, path])
