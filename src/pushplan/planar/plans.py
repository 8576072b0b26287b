"""The `planar` planner: a problem with `[model] kind = "planar"` planned on the planar model, and its replay.

A plan's pushes are horizontal lines at the object's mid-height, each with the disc's `travel` round the object
to the line's start; every predicted pose is the model's, so a replay (`replay`) repeats it exactly.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import ClassVar

import numpy as np

from pushplan.actions.pushes import Push
from pushplan.config.problem import Placement, Problem
from pushplan.errors import PushplanError
from pushplan.geometry.poses import Pose
from pushplan.planning.base import Progress, StopReason, TerminationCondition
from pushplan.result.plan import Plan, PlannedPush, PlanStats
from pushplan.sim.kinds import make_object
from pushplan.sim.objects import ObjectShape

CLEAR_M = 0.03
"""Where the problem does not say, the disc starts this far clear of the object, on its -y side [m]."""


class PlanarPushPlanner:
    """Best-of-N planar pushes with travel in the cost (`planar.planner.PlanarPlanner`) on the problem's object."""

    improves: ClassVar[bool] = False
    draws_n: ClassVar[bool] = False
    reports_progress: ClassVar[bool] = False
    model: ClassVar[str] = "planar"

    def __init__(self, problem: Problem, progress: Callable[[Progress], None] | None = None, workers: int = 1) -> None:
        from pushplan.planar import require_shapely

        require_shapely()
        if problem.model.kind != "planar":
            raise PushplanError(
                f"the planar planner plans a problem with [model] kind = 'planar', not {problem.model.kind}"
            )
        self.problem = problem
        self.setup = PlanarSetup.of(problem)

    def solve(self, termination: TerminationCondition) -> Plan:
        clock = time.perf_counter()
        setup, problem = self.setup, self.problem
        planner = setup.planner()
        rng = np.random.default_rng(problem.seed)
        pose, disc = setup.start.copy(), setup.disc.copy()
        strokes = []
        failures = 0
        while len(strokes) < planner.config.max_pushes and not setup.reached(pose) and failures < 5:
            if termination.interrupted or termination.elapsed() > problem.planner.time_limit:
                break
            stroke = planner.choose(pose, disc, rng)
            if stroke is None:
                failures += 1
                continue
            pose = planner.model.push(pose, np.stack([stroke.start, stroke.end]))  # the prediction a replay repeats
            strokes.append((stroke, pose))
            disc = stroke.end
        pushes = [setup.planned(s, after, i + 1) for i, (s, after) in enumerate(strokes)]
        success = setup.reached(pose)
        reason = (
            StopReason.GOAL
            if success
            else StopReason.INTERRUPTED
            if termination.interrupted
            else StopReason.TIME_LIMIT
            if termination.elapsed() > problem.planner.time_limit
            else StopReason.LOCAL_MINIMUM
        )
        stats = PlanStats(
            wall_time_s=time.perf_counter() - clock,
            nodes=len(pushes) + 1,
            iterations=len(pushes) + failures,
            pushes_simulated=(len(pushes) + failures) * planner.config.candidates,
            stop_reason=reason,
            planner="planar",
        )
        return Plan(problem, setup.pose3d(setup.start), setup.pose3d(setup.goal), pushes, success, stats=stats)


class PlanarSetup:
    """A planar problem's pieces: the object's footprint and model, its start and goal, the disc, the goal test."""

    def __init__(self, problem: Problem, shape: ObjectShape) -> None:
        from pushplan.planar.model import PlanarModel, PlanarParams
        from pushplan.planar.shape import polygons_footprint

        scene, model = problem.scene, problem.model
        self.problem = problem
        self.height = float(-np.min(shape.hull[:, 2]))
        """Where the centre of mass is above the table, the object lying as modelled [m]."""
        cog = np.asarray(scene.com_offset or (0.0, 0.0, 0.0), dtype=float)[:2]
        self.footprint = polygons_footprint(footprint_polygons(shape), cog.tolist())
        if model.gyration is not None:
            self.footprint = type(self.footprint)(self.footprint.polygons, self.footprint.cog, model.gyration)
        self.model = PlanarModel(self.footprint, model.radius, PlanarParams(mu=model.friction))
        self.start, self.goal = planar_pose(problem.start), planar_pose(problem.goal)
        self.disc = np.asarray(model.disc if model.disc is not None else self._clear_of(self.start), dtype=float)
        x0, x1, y0, y1 = scene.workspace
        self.arena = model.arena or (x0, y0, x1, y1)

    @classmethod
    def of(cls, problem: Problem) -> PlanarSetup:
        shape = make_object(problem.scene)
        for name in ("start", "goal"):
            face = getattr(problem, name).face
            if face is not None and shape.face_name(face) != shape.faces[0].name:
                raise PushplanError(
                    f"the planar model pushes the {shape.kind} lying as modelled (face {shape.faces[0].name}): "
                    f"{name}.face {face!r} is another"
                )
        return cls(problem, shape)

    def planner(self):
        from pushplan.planar.planner import PlanarConfig, PlanarPlanner
        from pushplan.planar.travel import Travel

        share = self.problem.planner.goal_coverage  # a coverage goal: the planner's own stops there too
        config = PlanarConfig() if share is None else PlanarConfig(coverage=share, plan_coverage=share)
        travel = Travel(self.footprint, self.model.radius, self.arena)
        return PlanarPlanner(self.model, travel, self.goal.copy(), config)

    def reached(self, pose: np.ndarray) -> bool:
        """The problem's goal test: the coverage above `goal_coverage`, else within the pose tolerances."""
        cfg = self.problem.planner
        if cfg.goal_coverage is not None:
            return self.footprint.coverage(pose, self.goal) > cfg.goal_coverage
        from pushplan.planar.planner import wrap

        off = float(np.linalg.norm(pose[:2] - self.goal[:2]))
        turned = abs(math.degrees(float(wrap(pose[2] - self.goal[2]))))
        return off <= cfg.goal_tolerance_m and turned <= cfg.goal_tolerance_deg

    def pose3d(self, pose: np.ndarray) -> Pose:
        from pushplan.planar.shape import pose3d

        return pose3d(pose, self.height)

    def planned(self, stroke, after: np.ndarray, node: int) -> PlannedPush:
        """A stroke as a plan's push: its line at mid-height at the planner's push speed, its travel beside."""
        z = self.height
        push = Push(np.array([*stroke.start, z]), np.array([*stroke.end, z]), self.problem.planner.push_speed)
        periods = push.periods(self.problem.planner.dt)
        return PlannedPush(push, periods, self.pose3d(after), None, node, travel=np.asarray(stroke.travel))

    def _clear_of(self, pose: np.ndarray) -> np.ndarray:
        reach = self.footprint.radius + self.model.radius + CLEAR_M
        return pose[:2] + np.array([0.0, -reach])


def footprint_polygons(shape: ObjectShape) -> list[list[list[float]]]:
    """The object's convex parts seen from above, lying as modelled: one polygon (convex hull) each [m]."""
    from shapely import MultiPoint

    polygons = []
    for geom in shape.geoms:
        if geom.vertices is not None:
            points = np.asarray(geom.vertices, dtype=float)[:, :2] + np.asarray(geom.pos[:2])
        elif geom.type == "box":
            hx, hy = geom.size[0], geom.size[1]
            points = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) + np.asarray(geom.pos[:2])
        else:  # a cylinder standing: its disc as a 32-gon
            angles = np.linspace(0.0, 2 * math.pi, 32, endpoint=False)
            points = geom.size[0] * np.stack([np.cos(angles), np.sin(angles)], 1) + np.asarray(geom.pos[:2])
        hull = MultiPoint(points.tolist()).convex_hull
        polygons.append([list(c) for c in hull.exterior.coords[:-1]])
    return polygons


def planar_pose(place: Placement) -> np.ndarray:
    return np.array([place.x, place.y, math.radians(place.yaw_deg)])


class PlanarForward:
    """The planar model as a problem's forward model (`sim.forward.ForwardModel`): each push's line from where
    the last left the object, as the planner predicted it."""

    def __init__(self, problem: Problem) -> None:
        self.setup = PlanarSetup.of(problem)
        self.now = self.setup.start.copy()

    def pose(self) -> Pose:
        return self.setup.pose3d(self.now)

    def obstacle_poses(self) -> np.ndarray:
        return np.zeros((0, 7))

    def push(self, push: Push, periods: int) -> None:
        self.now = self.setup.model.push(self.now, np.stack([push.start[:2], push.end[:2]]))

    def reached(self) -> bool:
        return self.setup.reached(self.now)
