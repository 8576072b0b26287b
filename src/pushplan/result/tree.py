"""The tree a planner grew: object poses and their parents, plan.json's `tree`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pushplan.geometry.poses import Pose


@dataclass
class Tree:
    """The nodes a planner grew: object poses, each node's parent (the root's: -1), and the iteration and time
    [s] at which it was added. Node 0 is the root (the start)."""

    poses: list[Pose] = field(default_factory=list)
    parents: list[int] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    times: list[float] | None = field(default_factory=list)
    """When each node was added [s]; None for a tree read from a plan.json that does not say."""

    def __len__(self) -> int:
        return len(self.poses)

    def add(self, pose: Pose, parent: int, iteration: int, time_s: float) -> int:
        """Add a node; its index."""
        self.poses.append(pose)
        self.parents.append(parent)
        self.iterations.append(iteration)
        if self.times is not None:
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

    def copy(self) -> Tree:
        """A tree of the same nodes that grows apart from this one."""
        times = None if self.times is None else list(self.times)
        return Tree(list(self.poses), list(self.parents), list(self.iterations), times)

    def to_dict(self) -> dict[str, Any]:
        """plan.json's `tree` (`{}` for a tree of no nodes)."""
        if not self.poses:
            return {}
        data = {"poses": [np.asarray(p).tolist() for p in self.poses], "parents": self.parents}
        data["iterations"] = self.iterations
        return data if self.times is None else {**data, "time_s": self.times}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Tree:
        """The tree of a plan.json's `tree`, already checked (`pushplan.result.schema`)."""
        times = data.get("time_s")
        return cls(
            [np.asarray(p, dtype=float) for p in data.get("poses", [])],
            list(data.get("parents", [])),
            list(data.get("iterations", [])),
            None if times is None else [float(t) for t in times],
        )
