"""The greedy baseline (`greedy`): no tree; the best of N pushes towards the goal while rho falls, until
GREEDY_PATIENCE rounds in a row find no push that lowers it (a local minimum). The default planner starts with
its chain (`planning.two_level.TwoLevel`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import ClassVar

import numpy as np

from pushplan.config.problem import Problem
from pushplan.geometry.poses import GoalRegion
from pushplan.planning.base import Link, Progress, StopReason, TerminationCondition, chain_plan
from pushplan.planning.local import Chain, LocalPushPlanner
from pushplan.planning.simulate import Outcome
from pushplan.result.plan import Plan, PlanStats, obstacle_prediction
from pushplan.sim.world import World

GREEDY_PATIENCE = 20
"""Rounds of N pushes in a row with none lowering rho after which greedy is at a local minimum."""


class Greedy:
    """`greedy`: best of N pushes towards the goal, again and again, while rho falls; no tree, no backtracking."""

    improves: ClassVar[bool] = True
    draws_n: ClassVar[bool] = True
    reports_progress: ClassVar[bool] = True
    model: ClassVar[str] = "mujoco"

    def __init__(
        self,
        problem: Problem,
        progress: Callable[[Progress], None] | None = None,
        workers: int = 1,
        patience: int = GREEDY_PATIENCE,
        world: World | None = None,
    ) -> None:
        """`progress` is told after every round, as the tree's is after every iteration: its chain is a tree
        whose node i is the parent of node i + 1 (the start is node 0). It runs on `world` (default: one of its
        own), a World of `problem` as made."""
        self.problem, self.progress, self.workers, self.patience = problem, progress, workers, patience
        self.world = world

    def solve(self, termination: TerminationCondition) -> Plan:
        problem, workers = self.problem, self.workers
        cfg = problem.planner
        world = self.world or World(problem.scene, problem.symmetry)
        goal = world.placement_pose(problem.goal, "goal")
        start = world.place_at_rest(problem.start, cfg.settle_time, "start")
        chain, links = Chain(world.snapshot(), start), []
        region = GoalRegion.of(goal, cfg, problem.symmetry)

        def told(chain: Chain, best: Outcome | None) -> None:
            """A round done: its push kept as a link, and `progress` told."""
            if best is not None:
                obstacles = obstacle_prediction(world, best.state)
                links.append(Link(best.push, best.periods, best.pose, chain.rounds, termination.elapsed(), obstacles))
            if self.progress is not None:
                added, now = (chain.pose, len(links) - 1) if best is not None else (None, -1), termination.elapsed()
                report = Progress.at(chain.pose, goal, world, chain.rounds, len(links) + 1, now, *added)
                pushes = len(links) if chain.pose in region else 0
                self.progress(dataclasses.replace(report, phase="greedy", pushes=pushes))

        with LocalPushPlanner(
            world, cfg, np.random.default_rng(problem.seed), workers, stop=lambda: termination.interrupted
        ) as local:
            chain.reason = termination.reason(0, 1, start in region)
            try:
                if chain.reason is None:
                    local.chain_inplace(
                        chain,
                        goal,
                        patience=self.patience,
                        done=lambda o: o.pose in region,
                        halt=lambda c: termination.reason(c.rounds, len(c.outcomes) + 1),
                        told=told,
                    )
            except KeyboardInterrupt:
                chain.reason = StopReason.INTERRUPTED
        nodes = len(links) + 1
        stats = PlanStats.of_search(
            local.spent, local.pushes_simulated, timed=False, iterations=chain.rounds, nodes=nodes, workers=workers
        )
        return chain_plan(problem, world, start, goal, links, chain.reason, termination.elapsed(), stats)
