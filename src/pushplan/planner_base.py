"""What every planner is: set up on a problem, then `solve(termination) -> Plan` (in the spirit of OMPL's
`ob::Planner`), polling one `TerminationCondition`, and growing a `Tree` of object poses.

A planner is one class with this interface plus one line in `pushplan.baselines.PLANNERS`; code outside it
never asks which one it is.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from pushplan.plan import Plan
from pushplan.poses import Pose
from pushplan.problem import PlannerConfig


class Planner(Protocol):
    """A planner set up on one problem (`__init__(problem, workers, progress)`); `solve` runs it."""

    improves: ClassVar[bool]
    """Its first solution is then shortened (`pushplan.improve`)."""
    draws_n: ClassVar[bool]
    """It draws N candidate pushes at a time (so robust push scoring applies, and `workers` speed it up)."""
    reports_progress: ClassVar[bool]
    """It tells `progress` after every iteration (so `--view` can watch it)."""

    def solve(self, termination: TerminationCondition) -> Plan:
        """Plan until `termination` says stop; the best plan found so far."""
        ...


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

    def reason(self, iterations: int, nodes: int = 0, reached: bool = False) -> str | None:
        """Why to stop now ("goal", "interrupted", "max_iterations", "max_nodes", "time_limit"), or None."""
        if reached:
            return "goal"
        if self.interrupted:
            return "interrupted"
        if self.max_iterations is not None and iterations >= self.max_iterations:
            return "max_iterations"
        if self.max_nodes is not None and nodes >= self.max_nodes:
            return "max_nodes"
        if self.elapsed() >= self.time_limit:
            return "time_limit"
        return None


@dataclass
class Tree:
    """The nodes a planner grew: object poses, each node's parent (the root's: -1), and the iteration and time
    [s] at which it was added. Node 0 is the root (the start)."""

    poses: list[Pose] = field(default_factory=list)
    parents: list[int] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    times: list[float] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.poses)

    def add(self, pose: Pose, parent: int, iteration: int, time_s: float) -> int:
        """Add a node; its index."""
        self.poses.append(pose)
        self.parents.append(parent)
        self.iterations.append(iteration)
        self.times.append(time_s)
        return len(self.poses) - 1

    def nearest(
        self, target: Pose, distance: Callable[[np.ndarray, Pose], np.ndarray], allowed: np.ndarray | None = None
    ) -> int:
        """The node nearest `target` by `distance(poses (n, 7), target) -> (n,)`, among the `allowed` `(n,)` ones."""
        d = distance(np.array(self.poses), target)
        return int(np.argmin(d if allowed is None else np.where(allowed, d, np.inf)))

    def path_to(self, node: int) -> list[int]:
        """The nodes from the root to `node`."""
        path = [node]
        while self.parents[path[-1]] != -1:
            path.append(self.parents[path[-1]])
        return path[::-1]

    def to_dict(self) -> dict[str, Any]:
        """The tree as `Plan.tree` keeps it (and plan.json writes it)."""
        return {
            "poses": [p.tolist() for p in self.poses],
            "parents": self.parents,
            "iterations": self.iterations,
            "time_s": self.times,
        }
