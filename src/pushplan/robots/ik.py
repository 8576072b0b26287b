"""Inverse kinematics of an arm's fingertip with mink: reach a point, follow a straight line.

Solved on a kinematic model of the arm alone (the same bodies and joints as the scene's,
no table, no object, no actuators), so that IK never touches the simulator's state.
Only the tip's position is a task: the finger is a sphere, so its orientation does not
matter to a push; a light posture task settles the arm's redundant degrees of
freedom (the Katana's one and its wrist roll, the Panda's four) towards a comfortable,
finger-down configuration: the arm's `ready` turned (its pan joint) to face the point
when reaching, the line's first configuration when following one.
"""

from __future__ import annotations

import math

import mink
import numpy as np

from pushplan.robots.base import ArmLike

REACH_TOLERANCE = 1e-3
"""The tip must get this close to a point to reach it [m] ..."""
LINE_TOLERANCE = 2e-3
"""... and keep this close to a push line at every control period [m]."""
POSTURE_COST = 1e-2
"""Weight of the posture task against the tip's position (in metres)."""
SOLVE_ITERATIONS = 40
"""Most Gauss-Newton steps to reach a point from the ready posture ..."""
TRACK_ITERATIONS = 3
"""... and from one waypoint of a line to the next."""
SOLVER = "daqp"


class ArmIK:
    """Fingertip IK for `arm`, on a kinematic model of it alone (standing where the scene puts it)."""

    def __init__(self, arm: ArmLike) -> None:
        self.arm = arm
        self.model = arm.kinematic_model()
        self.configuration = mink.Configuration(self.model, arm.ready.copy())
        self.tip_task = mink.FrameTask(arm.tip_site, "site", position_cost=1.0, orientation_cost=0.0)
        self.posture = mink.PostureTask(self.model, cost=POSTURE_COST)
        self.posture.set_target(arm.ready)
        self.tasks = [self.tip_task, self.posture]
        self.limits = [mink.ConfigurationLimit(self.model)]

    def tip(self, q: np.ndarray) -> np.ndarray:
        """Forward kinematics: the centre of the finger's tip sphere at joint angles `q` `(n,)`, `(3,)` [m]."""
        self.configuration.update(np.asarray(q, dtype=float))
        return self.configuration.data.site(self.arm.tip_site).xpos.copy()

    def solve(self, point: np.ndarray) -> np.ndarray | None:
        """Joint angles `(n,)` within the limits that put the tip within REACH_TOLERANCE of `point`, or None.

        Starts from `ready` turned (the pan joint) to face the point, and leans towards that posture.
        """
        point = np.asarray(point, dtype=float)
        arm = self.arm
        seed = arm.ready.copy()
        if arm.pan is not None:
            dx, dy = point[:2] - arm.base[:2]
            turn = np.arctan2(dy, dx) - arm.yaw
            turn = (turn + math.pi) % (2 * math.pi) - math.pi if arm.yaw else turn
            seed[arm.pan] = np.clip(arm.ready[arm.pan] + arm.pan_sign * turn, *arm.limits[arm.pan])
        self.posture.set_target(seed)
        self.configuration.update(seed.copy())
        return self._converge(point, SOLVE_ITERATIONS, REACH_TOLERANCE)

    def track_line(
        self, q0: np.ndarray, start: np.ndarray, end: np.ndarray, speed: float, dt: float
    ) -> np.ndarray | None:
        """Differential IK along a straight tip line: the joint angles at every control period, `(periods + 1, n)`.

        The tip starts at `start` (`q0` puts it there) and moves towards `end` at `speed`
        [m/s], one waypoint every `dt` [s], the last one at `end`. None if at some waypoint
        the tip misses the line by more than LINE_TOLERANCE, or a joint would have to move
        faster than its speed limit: such a push is never simulated.
        """
        start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
        length = float(np.linalg.norm(end - start))
        periods = max(1, int(np.ceil(length / (speed * dt))))
        path = np.empty((periods + 1, len(self.arm.joints)))
        path[0] = q0
        self.posture.set_target(np.asarray(q0, dtype=float))
        self.configuration.update(np.asarray(q0, dtype=float).copy())
        step_limit = self.arm.speeds * dt
        for k in range(1, periods + 1):
            target = start + (end - start) * min(1.0, k * speed * dt / length)
            q = self._converge(target, TRACK_ITERATIONS, LINE_TOLERANCE)
            if q is None or np.any(np.abs(q - path[k - 1]) > step_limit):
                return None
            path[k] = q
        return path

    def _converge(self, target: np.ndarray, iterations: int, tolerance: float) -> np.ndarray | None:
        """Gauss-Newton steps from the configuration's current angles towards `target`; the angles, or None."""
        self.tip_task.set_target(mink.SE3.from_translation(target))
        site = self.configuration.data.site(self.arm.tip_site)
        for _ in range(iterations):
            if np.linalg.norm(site.xpos - target) <= tolerance * 0.5:
                break
            # dt = 1: each solve is one full (damped, limit-respecting) Gauss-Newton step.
            velocity = mink.solve_ik(self.configuration, self.tasks, 1.0, SOLVER, damping=1e-4, limits=self.limits)
            self.configuration.integrate_inplace(velocity, 1.0)
        q = self.configuration.q.copy()
        limits = self.arm.limits
        inside = np.all(q >= limits[:, 0] - 1e-9) and np.all(q <= limits[:, 1] + 1e-9)
        return q if inside and np.linalg.norm(site.xpos - target) <= tolerance else None
