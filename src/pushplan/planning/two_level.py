"""The global planner: BUILD RRT (Algorithm 1) over object poses, extended by the local push planner."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import ClassVar

import numpy as np

from pushplan.config.problem import Problem
from pushplan.errors import PushplanError
from pushplan.geometry.poses import (
    GoalRegion,
    Pose,
    as_pose,
    quat_mul,
    random_poses,
    rho,
    translation_error,
    yaw_quat,
)
from pushplan.planning.base import Progress, StopReason, TerminationCondition, default_workers
from pushplan.planning.greedy import Greedy
from pushplan.planning.local import LocalPushPlanner
from pushplan.planning.simulate import Outcome
from pushplan.result.plan import Plan, PlannedPush, PlanStats, obstacle_prediction
from pushplan.result.tree import Tree
from pushplan.sim.world import World

UNIFORM_HEIGHT = 0.2
"""Uniform SE(3) sampling draws heights from the table top up to this [m]."""
GOAL_PATIENCE = 3
"""A node from which this many extensions towards the goal found no push is no longer extended towards it."""


class TwoLevelRRT:
    """The paper's two-level planner on one problem, as `plan_with` validated it; `plan()` runs it."""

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
        self.problem = problem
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
        self.region = GoalRegion.of(self.goal, problem.planner, self.world.symmetry)
        """The poses that reach the goal."""

    def distance(self, poses: np.ndarray, target: Pose) -> np.ndarray:
        """What nearest-neighbour selection and the best node minimise: rho, or where the goal leaves the
        orientation free (`PlannerConfig.free_rotation`) the distance [m]."""
        if self.problem.planner.free_rotation:
            return translation_error(poses, target)
        return rho(poses, target, self.world.diameter, self.world.symmetry)

    def satisfied(self, pose: Pose) -> bool:
        """SATISFIED: within the goal's translation and rotation tolerances."""
        return pose in self.region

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
    model: ClassVar[str] = "mujoco"

    def plan(self) -> Plan:
        """BUILD RRT until the goal is reached or the planner settings' budget is spent (see `solve`)."""
        return self.solve(TerminationCondition.of(self.problem.planner))

    def solve(self, termination: TerminationCondition) -> Plan:
        """BUILD RRT until `termination` says stop; the best plan found so far.

        Ctrl-C stops the search and returns the best plan so far, marked as interrupted.
        """
        problem, cfg, world = self.problem, self.problem.planner, self.world
        rng = np.random.default_rng(problem.seed)
        start = self.settled_start()
        search = Search(start, world.snapshot(), float(self.distance(start, self.goal)), self.satisfied(start))
        with LocalPushPlanner(world, cfg, rng, self.workers, stop=lambda: termination.interrupted) as local:
            try:
                while (stop_reason := termination.reason(search.iteration, len(search.tree), search.reached)) is None:
                    self.iterate(search, local, rng, termination)
            except KeyboardInterrupt:
                stop_reason = StopReason.INTERRUPTED
        tree, path = search.tree, search.tree.path_to(search.best)
        planned = [
            PlannedPush(
                o.push, o.periods, o.pose, world.resting_face(o.pose), node, obstacle_prediction(world, o.state)
            )
            for node in path[1:]
            for o in search.edges[node]
        ]
        stats = PlanStats.of_search(
            local.spent,
            local.pushes_simulated,
            timed=True,
            nodes=len(tree),
            iterations=search.iteration,
            workers=self.workers,
            planner="two-level",
        ).ended(termination.elapsed(), stop_reason)
        success = stop_reason == StopReason.GOAL
        return Plan(problem, start, self.goal, planned, success, tree, path, stats)

    def settled_start(self) -> Pose:
        """The object placed where the search starts (the problem's start, or `start_pose` and the like), settled."""
        problem, world = self.problem, self.world
        world.place_object(world.placement_pose(problem.start, "start") if self.start_pose is None else self.start_pose)
        if self.start_obstacles is not None:
            world.place_obstacles(self.start_obstacles)
        if self.start_configuration is not None:
            world.driver.hold(self.start_configuration)
        world.settle(problem.planner.settle_time)
        return world.object_pose()

    def iterate(
        self, search: Search, local: LocalPushPlanner, rng: np.random.Generator, termination: TerminationCondition
    ) -> None:
        """One iteration of BUILD RRT: a random target, the nearest node extended towards it, `progress` told."""
        cfg, s = self.problem.planner, search
        s.iteration += 1
        bias = cfg.goal_bias
        if cfg.goal_backoff:
            bias *= 0.5 ** min(3, s.stalls // cfg.goal_backoff)
        target = self.random_state(rng, bias)
        to_goal = target is self.goal
        # The nearest node may be a dead end for the goal (no push there brings the object
        # closer): after GOAL_PATIENCE failures the goal is sought from the next nearest.
        patient = to_goal and min(s.goal_failures) < GOAL_PATIENCE
        near = s.tree.nearest(target, self.distance, np.array(s.goal_failures) < GOAL_PATIENCE if patient else None)
        chain = local.extend(
            s.states[near],
            s.tree.poses[near],
            target,
            done=self.satisfied,
            deadline=termination.deadline,
            most=cfg.max_pushes_to_goal if to_goal else None,
        )
        if to_goal and not chain:
            s.goal_failures[near] += 1
        closest = s.distances[s.best]
        if chain:
            s.goal_failures.append(0)
            node = s.tree.add(chain[-1].pose, near, s.iteration, termination.elapsed())
            s.states.append(chain[-1].state)
            s.edges.append(chain)
            s.distances.append(float(self.distance(chain[-1].pose, self.goal)))
            if s.distances[-1] < s.distances[s.best]:
                s.best = node
            # extend() stops at the first push that reaches the goal: only the last can.
            if self.satisfied(chain[-1].pose):
                s.best, s.reached = node, True
        # Goal-directed extensions that stop bringing the tree closer back the goal bias off.
        s.stalls = 0 if s.distances[s.best] < closest else s.stalls + to_goal
        if self.progress is not None:
            added, now = (chain[-1].pose, near) if chain else (None, -1), termination.elapsed()
            self.progress(
                Progress.at(s.tree.poses[s.best], self.goal, self.world, s.iteration, len(s.tree), now, *added)
            )


class Search:
    """BUILD RRT's state: the tree, each node's simulator state, edge and distance to the goal, the best node."""

    def __init__(self, start: Pose, state: np.ndarray, distance: float, reached: bool) -> None:
        self.tree = Tree()
        self.tree.add(start, -1, 0, 0.0)
        self.states = [state]
        self.edges: list[list[Outcome]] = [[]]
        """The pushes of the edge that leads to each node (the root's: none)."""
        self.distances = [distance]
        self.goal_failures = [0]
        """Extensions towards the goal from each node that found no push."""
        self.best = 0
        """The node nearest the goal."""
        self.reached = reached
        self.iteration = 0
        self.stalls = 0
        """Goal-directed extensions in a row that brought the tree no closer."""


def paper(problem: Problem) -> Problem:
    """`problem` with the paper's local planner: an edge towards the goal chains no more pushes than any other."""
    cfg = dataclasses.replace(problem.planner, max_pushes_to_goal=problem.planner.max_pushes_per_edge)
    return dataclasses.replace(problem, planner=cfg)


class TwoLevel(TwoLevelRRT):
    """`two-level`, the default: greedy's chain first, then the tree.

    With `greedy_start` P > 0, the greedy planner (patience P) runs first, unless a fixture crosses the straight
    way from start to goal (`World.way_blocked`: on every such trap of the clutter suite greedy pushed the object
    into it and waited out its patience there); where it reaches the goal, its chain
    is the first solution, found as fast as greedy finds it. The tree then searches from the start as
    `greedy_start = 0` would (the same plan, seed for seed), and its plan, which improvement shortens far more
    than a greedy chain (on the default flip 8 pushes against about 20), replaces the chain once found; if the
    budget runs out (or Ctrl-C comes) before it does, the chain is the plan (its stop reason "goal", or
    "interrupted"). Both searches share the time limit; an iteration or node limit applies to each on its own.
    Ctrl-C while greedy runs stops there. `start_pose` and the like are the tree's alone: replanning from an
    observed state (`pushplan.execution.loop`) runs `TwoLevelRRT` itself.
    """

    def solve(self, termination: TerminationCondition) -> Plan:
        patience, world = self.problem.planner.greedy_start, self.world
        if not patience or world.way_blocked(world.placement_pose(self.problem.start, "start"), self.goal):
            return super().solve(termination)
        fresh = world.snapshot()
        chain = Greedy(self.problem, self.progress, self.workers, patience, world).solve(termination)
        if chain.stats.stop_reason == StopReason.INTERRUPTED:
            return chain  # Ctrl-C while greedy ran: no tree
        report, shift = self.progress, chain.stats.nodes - 1
        end = Progress.at(chain.final_pose, self.goal, world, 0, 0, 0.0)  # greedy's best: where its chain ends
        found = len(chain.pushes) if chain.success else 0

        def after_greedy(p: Progress) -> None:
            """Told after greedy's nodes: the tree's node k > 0 is node k + shift of both, the best the better one."""
            best = p if p.best_rho <= end.best_rho else end
            kept = {k: getattr(best, k) for k in ("best_rho", "best_translation_m", "best_rotation_deg")}
            parent = p.node_parent + shift if p.node_parent > 0 else p.node_parent
            report(dataclasses.replace(p, nodes=p.nodes + shift, node_parent=parent, pushes=p.pushes or found, **kept))

        self.progress = None if report is None else after_greedy
        world.restore(fresh)  # the tree starts from the World as greedy found it
        try:
            tree = super().solve(termination)
        finally:
            self.progress = report
        result = _joined(chain, tree, tree.success or not chain.success)
        first = {"first_solution_s": chain.stats.wall_time_s, "first_solution_sim_steps": chain.stats.sim_steps}
        s = result.stats  # its iterations, stop reason and planner: the tree's, or the chain's
        summed = tree.stats.adding(chain.stats.cost(), chain.stats.pushes_simulated)  # greedy times no physics
        nodes = len(result.tree)  # as told: both searches' nodes, one start
        summed = dataclasses.replace(
            summed, iterations=s.iterations, planner=s.planner, nodes=nodes, **(first if chain.success else {})
        )
        interrupted = tree.stats.stop_reason == StopReason.INTERRUPTED
        result.stats = summed.ended(termination.elapsed(), StopReason.INTERRUPTED if interrupted else s.stop_reason)
        return result


def _joined(chain: Plan, tree: Plan, trees: bool) -> Plan:
    """The tree's plan (`trees`) or the chain's, its tree both searches' nodes as `progress` told them: the
    chain's, then the tree's after the start, numbered after them."""
    n = len(chain.tree) - 1

    def moved(node: int) -> int:
        return node + n if node > 0 else node

    c, t = chain.tree, tree.tree
    parents = c.parents + [moved(k) for k in t.parents[1:]]
    joined = Tree(
        c.poses + t.poses[1:], parents, c.iterations + t.iterations[1:], (c.times or []) + (t.times or [])[1:]
    )
    if not trees:
        return dataclasses.replace(chain, tree=joined)
    pushes = [dataclasses.replace(p, node=moved(p.node)) for p in tree.pushes]
    return dataclasses.replace(tree, tree=joined, pushes=pushes, path=[moved(k) for k in tree.path])


class PaperRRT(TwoLevelRRT):
    """`two-level-paper`: the two-level RRT with the paper's local planner, as published (no improvement)."""

    improves = False

    def __init__(self, problem: Problem, progress: Callable[[Progress], None] | None = None, workers: int = 1) -> None:
        super().__init__(paper(problem), progress, workers)


class SingleLevelRRT(TwoLevelRRT):
    """`single-level`: the same RRT with one best-of-N push per edge (no local search)."""

    reports_progress = False

    def __init__(self, problem: Problem, progress: Callable[[Progress], None] | None = None, workers: int = 1) -> None:
        single = dataclasses.replace(problem.planner, max_pushes_per_edge=1, max_failures=1, max_pushes_to_goal=1)
        super().__init__(dataclasses.replace(problem, planner=single), workers=workers)
