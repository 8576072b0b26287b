"""The global planner: BUILD RRT (Algorithm 1) over object poses, extended by the local push planner."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from pushplan.errors import PushplanError
from pushplan.local_planner import LocalPushPlanner, Outcome
from pushplan.plan import Plan, PlannedPush, PlanStats, obstacle_prediction
from pushplan.planner_base import TerminationCondition, Tree
from pushplan.poses import (
    Pose,
    as_pose,
    quat_mul,
    random_poses,
    rho,
    rho_to,
    rotation_error_deg,
    translation_error,
    within_tolerance,
    yaw_quat,
)
from pushplan.problem import PlannerConfig, Problem
from pushplan.world import World

UNIFORM_HEIGHT = 0.2
"""Uniform SE(3) sampling draws heights from the table top up to this [m]."""
GOAL_PATIENCE = 3
"""A node from which this many extensions towards the goal found no push is no longer extended towards it."""


@dataclass(frozen=True)
class Progress:
    """What a planner reports after every iteration (greedy: every round), about the nodes it has told so far."""

    iteration: int
    nodes: int
    best_rho: float
    best_translation_m: float
    best_rotation_deg: float
    elapsed_s: float
    node_pose: Pose | None = None
    """The node this iteration added, `(7,)`, or None if it added none."""
    node_parent: int = -1
    """That node's parent, numbered in the order the nodes were told (the start is node 0)."""
    phase: str = "tree"
    """What the planner is doing: "greedy" (the default planner's greedy start), "tree", "shortening" (path
    improvement: `iteration` is then its change tried, `nodes` the tree's with the plan's so far), or "done" (the
    last report, after everything: its counts are the plan's stats)."""
    pushes: int = 0
    """The pushes of the plan that reaches the goal, once there is one (0: none yet)."""
    share: float = 0.0
    """While shortening: the share of its budget spent, 0 to 1."""

    @classmethod
    def at(
        cls,
        best: Pose,
        goal: Pose,
        world: World,
        iteration: int,
        nodes: int,
        elapsed_s: float,
        node_pose: Pose | None = None,
        node_parent: int = -1,
    ) -> Progress:
        """The report of a search whose node nearest the goal is at `best` (rho up to `world`'s symmetry)."""
        rho_best = float(rho(best, goal, world.diameter, world.symmetry))
        off_m, off_deg = float(translation_error(best, goal)), float(rotation_error_deg(best, goal, world.symmetry))
        return cls(iteration, nodes, rho_best, off_m, off_deg, elapsed_s, node_pose, node_parent)

    def news(self) -> str:
        """One line for a person (the command's status line, `--view`'s panel): the phase, nodes, how far."""
        if self.phase == "shortening":
            return f"shortening: try {self.iteration + 1}, {self.pushes} pushes, {self.share:.0%} of its patience spent"
        off = f"{self.best_translation_m * 100:.1f} cm / {self.best_rotation_deg:.1f} deg from the goal"
        found = f", a plan of {self.pushes} pushes found" if self.pushes else ""
        return f"planning ({self.phase}): {self.nodes} nodes, best {off} (rho {self.best_rho:.3f}){found}"

    @classmethod
    def of_plan(cls, plan: Plan) -> Progress:
        """The last report, phase "done": the plan's own counts, time and distance to the goal."""
        s, pushes = plan.stats, len(plan.pushes) if plan.success else 0
        off = plan.goal_distance, plan.translation_error_m, plan.rotation_error_deg
        return cls(s.iterations, s.nodes, *off, s.wall_time_s, phase="done", pushes=pushes)


class TwoLevelRRT:
    """The paper's two-level planner on one problem; `plan()` runs it."""

    def __init__(
        self,
        problem: Problem,
        progress: Callable[[Progress], None] | None = None,
        workers: int | None = None,
        start_pose: Pose | None = None,
        start_configuration: np.ndarray | None = None,
        start_obstacles: np.ndarray | None = None,
    ) -> None:
        """`start_pose` `(7,)`, if given, replaces the problem's start placement (replanning from an observed
        pose); `start_configuration` `(n,)` [rad], if given, is where the robot is at the start instead of
        where it waits; `start_obstacles` `(m, 7)`, if given, where the movable obstacles are at the start
        (observed) instead of where the problem puts them."""
        self.problem = problem.validated()
        self.start_pose = None if start_pose is None else as_pose(start_pose, "start_pose")
        self.start_configuration = None if start_configuration is None else np.asarray(start_configuration, float)
        self.start_obstacles = None if start_obstacles is None else np.asarray(start_obstacles, float)
        self.progress = progress
        self.workers = default_workers() if workers is None else workers
        if not isinstance(self.workers, int) or self.workers < 1:
            raise PushplanError(f"workers must be a positive integer, got {workers!r}")
        self.world = World(problem.scene, problem.symmetry)
        self.goal = self.world.placement_pose(problem.goal, "goal")
        """The goal pose, `(7,)`."""

    def distance(self, poses: np.ndarray, target: Pose) -> np.ndarray:
        """What nearest-neighbour selection and the best node minimise: rho, or where the goal leaves the
        orientation free (`PlannerConfig.free_rotation`) the distance [m]."""
        if self.problem.planner.free_rotation:
            return translation_error(poses, target)
        return rho(poses, target, self.world.diameter, self.world.symmetry)

    def satisfied(self, pose: Pose) -> bool:
        """SATISFIED: within the goal's translation and rotation tolerances."""
        return within_tolerance(pose, self.goal, self.problem.planner, self.world.symmetry)

    def random_state(self, rng: np.random.Generator, goal_bias: float | None = None) -> Pose:
        """RANDOM STATE: the goal with probability `goal_bias` (default the planner's), else a stable (or uniform
        SE(3)) pose.

        A pose is drawn again while the object there would be out of the robot's reach or overlap a fixed obstacle.
        """
        cfg, world = self.problem.planner, self.world
        if rng.random() < (cfg.goal_bias if goal_bias is None else goal_bias):
            return self.goal
        x0, x1, y0, y1 = self.problem.scene.workspace
        while True:  # only where the robot reaches (the finger: anywhere, at the first draw)
            if cfg.sampling == "uniform":
                pose = random_poses(rng, 1, np.array([x0, y0, 0.0]), np.array([x1, y1, UNIFORM_HEIGHT]))[0]
            else:
                faces = list(world.rest)
                z, quat = world.rest[faces[rng.integers(len(faces))]]
                yaw = rng.uniform(-math.pi, math.pi)
                x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
                pose = np.concatenate([[x, y, z], quat_mul(yaw_quat(yaw), quat)])
            if world.in_reach(pose[0], pose[1]) and not world.overlaps_static(pose):
                return pose

    improves: ClassVar[bool] = True
    draws_n: ClassVar[bool] = True
    reports_progress: ClassVar[bool] = True

    def plan(self) -> Plan:
        """BUILD RRT until the goal is reached or the planner settings' budget is spent (see `solve`)."""
        return self.solve(TerminationCondition.of(self.problem.planner))

    def solve(self, termination: TerminationCondition) -> Plan:
        """BUILD RRT until `termination` says stop; the best plan found so far.

        Ctrl-C stops the search and returns the best plan so far, marked as interrupted.
        """
        problem, cfg, world = self.problem, self.problem.planner, self.world
        rng = np.random.default_rng(problem.seed)
        world.place_object(world.placement_pose(problem.start, "start") if self.start_pose is None else self.start_pose)
        if self.start_obstacles is not None:
            world.place_obstacles(self.start_obstacles)
        if self.start_configuration is not None:
            world.driver.hold(self.start_configuration)
        world.settle(cfg.settle_time)
        start = world.object_pose()
        local = LocalPushPlanner(world, cfg, rng, self.workers, stop=lambda: termination.interrupted)

        tree = Tree()
        tree.add(start, -1, 0, 0.0)
        states = [world.snapshot()]
        edges: list[list[Outcome]] = [[]]
        distances = [float(self.distance(start, self.goal))]
        goal_failures = [0]
        best = 0
        reached = self.satisfied(start)
        iteration = stalls = 0
        try:
            while (stop_reason := termination.reason(iteration, len(tree), reached)) is None:
                iteration += 1
                bias = cfg.goal_bias
                if cfg.goal_backoff:
                    bias *= 0.5 ** min(3, stalls // cfg.goal_backoff)
                target = self.random_state(rng, bias)
                to_goal = target is self.goal
                # The nearest node may be a dead end for the goal (no push there brings the object
                # closer): after GOAL_PATIENCE failures the goal is sought from the next nearest.
                patient = to_goal and min(goal_failures) < GOAL_PATIENCE
                near = tree.nearest(target, self.distance, np.array(goal_failures) < GOAL_PATIENCE if patient else None)
                chain = local.extend(
                    states[near],
                    tree.poses[near],
                    target,
                    done=self.satisfied,
                    deadline=termination.deadline,
                    most=cfg.max_pushes_to_goal if to_goal else None,
                )
                if to_goal and not chain:
                    goal_failures[near] += 1
                closest = distances[best]
                if chain:
                    goal_failures.append(0)
                    node = tree.add(chain[-1].pose, near, iteration, termination.elapsed())
                    states.append(chain[-1].state)
                    edges.append(chain)
                    distances.append(float(self.distance(chain[-1].pose, self.goal)))
                    if distances[-1] < distances[best]:
                        best = node
                    # extend() stops at the first push that reaches the goal: only the last can.
                    if self.satisfied(chain[-1].pose):
                        best, reached = node, True
                # Goal-directed extensions that stop bringing the tree closer back the goal bias off.
                stalls = 0 if distances[best] < closest else stalls + to_goal
                if self.progress is not None:
                    added, now = (chain[-1].pose, near) if chain else (None, -1), termination.elapsed()
                    self.progress(Progress.at(tree.poses[best], self.goal, world, iteration, len(tree), now, *added))
        except KeyboardInterrupt:
            stop_reason = "interrupted"
        finally:
            local.close()

        path = tree.path_to(best)
        planned = [
            PlannedPush(
                o.push, o.periods, o.pose, world.resting_face(o.pose), node, obstacle_prediction(world, o.state)
            )
            for node in path[1:]
            for o in edges[node]
        ]
        wall = termination.elapsed()
        times = local.times()
        stats = PlanStats(
            wall_time_s=wall,
            sim_steps=local.sim_steps,
            sim_steps_per_s=local.sim_steps / wall if wall > 0 else 0.0,
            nodes=len(tree),
            iterations=iteration,
            pushes_simulated=local.pushes_simulated,
            settle_cap_hits=local.settle_cap_hits,
            stop_reason=stop_reason,
            workers=self.workers,
            planner="two-level",
            physics_s=times["physics"],
            ik_s=times["ik"],
            ompl_s=times["ompl"],
        )
        return Plan(problem, start, self.goal, planned, stop_reason == "goal", tree.to_dict(), path, stats)


def greedy_step(
    local: LocalPushPlanner, world: World, state: np.ndarray, pose: Pose, target: Pose, cfg: PlannerConfig
) -> Outcome | None:
    """The best of N pushes from `state` towards `target`, or None when none lowers rho to it: one step of a
    greedy chain (the greedy baseline, and path improvement's shortcuts)."""
    zeta = rho_to(target, world.diameter, world.symmetry, cfg.free_rotation)(pose.tolist())
    best = local.select_action(state, pose, target)
    return None if best is None or best.rho >= zeta else best


def default_workers() -> int:
    """All the cores this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def plan(problem: Problem, progress: Callable[[Progress], None] | None = None, workers: int | None = None) -> Plan:
    """Plan pushes for `problem` with the paper's two-level RRT as published (`two-level-paper`: no improvement).

    `workers` simulate candidates (default: all cores); `pushplan.plan` is the default planner, which improves it.
    """
    result = TwoLevelRRT(paper(problem), progress, workers).plan()
    result.stats = dataclasses.replace(result.stats, planner="two-level-paper")  # stats.planner says how it was made
    return result


def paper(problem: Problem) -> Problem:
    """`problem` with the paper's local planner: an edge towards the goal chains no more pushes than any other."""
    cfg = dataclasses.replace(problem.planner, max_pushes_to_goal=problem.planner.max_pushes_per_edge)
    return dataclasses.replace(problem, planner=cfg)
