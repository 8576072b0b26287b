"""What every planner is: set up on a problem, then `solve(termination) -> Plan` (in the spirit of OMPL's
`ob::Planner`), polling one `TerminationCondition`, and growing a `Tree` of object poses.

A planner is one class with this interface plus one line in `pushplan.planning.registry.PLANNERS`; code outside it
never asks which one it is.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass, field
from enum import StrEnum
from typing import ClassVar, Protocol

import numpy as np

from pushplan.actions.pushes import Push
from pushplan.config.planner import PlannerConfig
from pushplan.config.problem import Problem
from pushplan.geometry.poses import (
    GoalRegion,
    Pose,
    rho,
    rotation_error_deg,
    translation_error,
)
from pushplan.result.plan import Plan, PlannedPush, PlanStats
from pushplan.result.tree import Tree
from pushplan.sim.world import World


class Planner(Protocol):
    """A planner set up on one problem (`__init__(problem, workers, progress)`); `solve` runs it."""

    improves: ClassVar[bool]
    """Its first solution is then shortened (`pushplan.planning.improve`)."""
    draws_n: ClassVar[bool]
    """It draws N candidate pushes at a time (so robust push scoring applies, and `workers` speed it up)."""
    reports_progress: ClassVar[bool]
    """It tells `progress` after every iteration (so `--view` can watch it)."""
    model: ClassVar[str]
    """The forward model it plans with (`[model] kind`): `mujoco`, or `planar`."""

    def solve(self, termination: TerminationCondition) -> Plan:
        """Plan until `termination` says stop; the best plan found so far."""
        ...


class StopReason(StrEnum):
    """Why a planner stopped: plan.json's `stats.stop_reason`, written as the value."""

    GOAL = "goal"
    TIME_LIMIT = "time_limit"
    MAX_ITERATIONS = "max_iterations"
    MAX_NODES = "max_nodes"
    INTERRUPTED = "interrupted"
    LOCAL_MINIMUM = "local_minimum"
    """Greedy: `patience` rounds in a row found no push that lowers rho."""
    # OMPL's verdicts (`ompl.base.PlannerStatus` as text, lower case, "_" for " "), where the condition did not stop it.
    UNKNOWN_STATUS = "unknown_status"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"
    UNRECOGNIZED_GOAL_TYPE = "unrecognized_goal_type"
    TIMEOUT = "timeout"
    APPROXIMATE_SOLUTION = "approximate_solution"
    EXACT_SOLUTION = "exact_solution"
    CRASH = "crash"
    ABORTED = "aborted"
    INFEASIBLE = "infeasible"

    @classmethod
    def of_ompl(cls, status: object) -> StopReason:
        """OMPL's verdict `status` (a `PlannerStatus`)."""
        return cls(str(status).lower().replace(" ", "_"))


@dataclass
class TerminationCondition:
    """When a planner stops: the goal reached, a budget spent (time, iterations, nodes), or `interrupt()` called.

    Planners poll it (`reason(iterations, nodes, reached)`) between iterations; a limit left None does not
    apply. The clock starts when the condition is made. `interrupt()` only sets a flag, so it is safe from a signal
    handler (the `pushplan` command's Ctrl-C): the planner stops at its next poll, with the plan so far.
    """

    time_limit: float = math.inf
    """[s]"""
    max_iterations: int | None = None
    max_nodes: int | None = None
    start: float = field(default_factory=time.perf_counter)
    """`time.perf_counter()` when the clock started."""
    interrupted: bool = False

    @classmethod
    def of(cls, cfg: PlannerConfig, nodes: bool = True) -> TerminationCondition:
        """The planner settings' budget: time and iterations, and with `nodes` the tree's size."""
        return cls(cfg.time_limit, cfg.max_iterations, cfg.max_nodes if nodes else None)

    @property
    def deadline(self) -> float:
        """`time.perf_counter()` at which the time limit runs out."""
        return self.start + self.time_limit

    def elapsed(self) -> float:
        """[s] since the clock started."""
        return time.perf_counter() - self.start

    def interrupt(self) -> None:
        """Stop at the next poll (from a progress callback, a signal handler, another thread)."""
        self.interrupted = True

    def reason(self, iterations: int, nodes: int = 0, reached: bool = False) -> StopReason | None:
        """Why to stop now (the goal reached, interrupted, an iteration, node or time limit), or None."""
        if reached:
            return StopReason.GOAL
        if self.interrupted:
            return StopReason.INTERRUPTED
        if self.max_iterations is not None and iterations >= self.max_iterations:
            return StopReason.MAX_ITERATIONS
        if self.max_nodes is not None and nodes >= self.max_nodes:
            return StopReason.MAX_NODES
        if self.elapsed() >= self.time_limit:
            return StopReason.TIME_LIMIT
        return None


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


def default_workers() -> int:
    """All the cores this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


@dataclass(frozen=True)
class Link:
    """One push of a single-chain plan: the push, its control periods, the settled pose, when it was found."""

    push: Push
    periods: int
    pose: Pose
    iteration: int
    time_s: float
    obstacles: np.ndarray | None = None
    """The movable obstacles' settled poses after the push, `(m, 7)`; None when there are none."""


def chain_plan(
    problem: Problem,
    world: World,
    start: Pose,
    goal: Pose,
    chain: list[Link],
    stop_reason: StopReason,
    wall: float,
    stats: PlanStats,
) -> Plan:
    """The Plan of one chain of pushes from `start`; its tree is the chain (`stats.nodes`: what was grown).

    `stats` is what the planner counted; its wall time, steps per second and stop reason are filled in here.
    """
    planned = [
        PlannedPush(k.push, k.periods, k.pose, world.resting_face(k.pose), i + 1, k.obstacles)
        for i, k in enumerate(chain)
    ]
    success = (chain[-1].pose if chain else start) in GoalRegion.of(goal, problem.planner, problem.symmetry)
    tree = Tree()
    tree.add(start, -1, 0, 0.0)
    for k in chain:
        tree.add(k.pose, len(tree) - 1, k.iteration, k.time_s)
    stats = dataclasses.replace(
        stats,
        wall_time_s=wall,
        sim_steps_per_s=stats.sim_steps / wall if wall > 0 else 0.0,
        stop_reason=StopReason.GOAL if success else stop_reason,
    )
    return Plan(problem, start, goal, planned, success, tree, list(range(len(chain) + 1)), stats)
