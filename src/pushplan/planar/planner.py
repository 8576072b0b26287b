"""Planning planar pushes: the local push planner's best-of-N chain, on the planar model, with travel.

Each choice samples N pushes, each aimed at a random point of the object's outline at a random angle to its
inward normal, simulates all N at once in the planar model while the distance to the goal keeps falling (the
paper's interruption: a push ends where it stops helping), and keeps the one with the lowest distance plus the
cost of the disc's travel to it. A chain of such choices is a plan; executed, it is replanned from the observed
pose whenever the world leaves the prediction (`execute`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import shapely

from pushplan.planar.model import PlanarModel
from pushplan.planar.travel import Travel

TRIED_WAYS = 48
"""The best pushes of a choice whose travel is searched for, in order, until one can be reached."""
WALL_M = 0.003
"""The object's outline keeps this far off the arena's walls [m]."""
ESCAPE_M = 0.06
"""A push off the walls runs up to this far [m] ..."""
ESCAPE_GAIN_M = 0.003
"""... and must take the object at least this much further off them."""
STUCK_GAIN = 0.2
"""A choice whose best push takes less than this share off the distance to the goal looks one push ahead ..."""
LOOKAHEAD = 6
"""... from each of this many of its best pushes."""


@dataclass(frozen=True)
class PlanarConfig:
    """How planar pushes are chosen; lengths in metres."""

    candidates: int = 192
    """N: pushes simulated per choice."""
    max_push_m: float = 0.12
    """The longest push tried."""
    max_angle_deg: float = 40.0
    """A push's line is at most this far from the outline's inward normal where it aims."""
    gap_m: float = 0.004
    """The push's line starts this far (plus the disc's radius) off the outline ..."""
    approach_m: float = 0.016
    """... and the disc comes in along it from this far further back, where its travel ends."""
    travel_weight: float = 0.02
    """A metre of travel costs as much as this much distance to the goal [m]."""
    coverage: float = 0.95
    """The goal is reached when the object covers more than this share of the goal's area."""
    plan_coverage: float = 0.985
    """A plan chains pushes until the model predicts this coverage (margin for the world's differences)."""
    max_pushes: int = 40
    """The longest chain a plan may have."""
    lookahead_above_m: float = 0.01
    """Only further from the goal than this [m] (nearer, every push gains little and that is fine)."""
    replan_m: float = 1.0e-3
    """Execution replans when the object ends further than this from where the plan has it [m] ..."""
    replan_deg: float = 0.5
    """... or turned more than this from it [deg]."""


@dataclass(frozen=True)
class Stroke:
    """One planar push: the disc's travel to it, its line, and the pose the model predicts after it."""

    travel: np.ndarray
    """`(n, 2)` [m]: from where the disc is to the line's start."""
    start: np.ndarray
    """`(2,)` [m]: where the push's line starts (the travel's end)."""
    end: np.ndarray
    """`(2,)` [m]: where it ends."""
    predicted: np.ndarray
    """`(3,)` [x y yaw]: the object's pose after it, as the model predicts."""

    def to_dict(self) -> dict:
        return {
            "travel": self.travel.tolist(),
            "start": self.start.tolist(),
            "end": self.end.tolist(),
            "predicted": self.predicted.tolist(),
        }


class PlanarTable(Protocol):
    """A world where a disc pushes an object in the plane (gym-pusht, or the planar model itself)."""

    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's planar pose `(3,)` and the disc's centre `(2,)` [m]."""
        ...

    def perform(self, stroke: Stroke) -> None:
        """Move the disc along the stroke's travel, then along its line."""
        ...

    @property
    def done(self) -> bool:
        """The table takes no more strokes (its goal test held, or its time is up)."""
        ...


def wrap(angle: np.ndarray | float) -> np.ndarray | float:
    """An angle in [-pi, pi)."""
    return (np.asarray(angle) + math.pi) % (2 * math.pi) - math.pi


@dataclass
class PlanarPlanner:
    """Chooses planar pushes of `model`'s disc towards `goal` `(3,)`, in the arena that `travel` keeps to."""

    model: PlanarModel
    travel: Travel
    goal: np.ndarray
    config: PlanarConfig = field(default_factory=PlanarConfig)

    def distance(self, poses: np.ndarray) -> np.ndarray:
        """How far poses `(..., 3)` are from the goal [m]: the shift, and the turn weighed by the outline's
        turning arm (so that equal distances lose about equal coverage)."""
        d = poses[..., :2] - self.goal[:2]
        turn = wrap(poses[..., 2] - self.goal[2]) * self.model.footprint.turn_arm
        return np.sqrt(np.sum(d * d, -1) + turn * turn)

    def coverage(self, pose: np.ndarray) -> float:
        return self.model.footprint.coverage(pose, self.goal)

    def choose(self, pose: np.ndarray, disc: np.ndarray, rng: np.random.Generator) -> Stroke | None:
        """The best of N sampled pushes from the object at `pose` `(3,)`, the disc at `disc` `(2,)`.

        Where the best of them gains little (the object in a corner, or turned the wrong way for any push that
        brings it nearer), each of the few best is judged by the best push that can follow it instead; where none
        helps at all, the push that takes the object furthest off the walls is the choice (a T against a wall has
        no side to push it on towards the goal).
        """
        found = self._candidates(pose, disc, rng)
        escaping = found is None or not np.isfinite(found[4]).any()
        if escaping:
            found = self._candidates(pose, disc, rng, off_walls=True)
        if found is None:
            return None
        start, end, after, left, score = found
        now = float(self.distance(pose))
        order = np.argsort(score, kind="stable")
        order = order[np.isfinite(score[order])]
        if not len(order):
            return None
        if not escaping and left[order[0]] > (1.0 - STUCK_GAIN) * now and now > self.config.lookahead_above_m:
            ahead = np.full(len(score), np.inf)
            for i in order[:LOOKAHEAD]:
                then = self._candidates(after[i], end[i], rng)
                if then is not None and np.isfinite(then[4]).any():
                    ahead[i] = score[i] - left[i] + float(np.min(then[4]))
            order = (
                np.argsort(ahead, kind="stable")[: int(np.isfinite(ahead).sum())] if np.isfinite(ahead).any() else order
            )
        for i in order[:TRIED_WAYS]:
            way = self.travel.path(pose, disc, start[i])
            if way is not None:
                return Stroke(way, start[i], end[i], after[i])
        return None

    def _candidates(
        self, pose: np.ndarray, disc: np.ndarray, rng: np.random.Generator, *, off_walls: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """N sampled pushes simulated: their line's start and end `(K, 2)`, the pose after `(K, 3)`, the distance
        left `(K,)` and the score `(K,)` (distance and travel; inf for a push that does not help or leaves the
        arena). `off_walls`: pushes run while they take the object off the walls, scored by how far."""
        cfg, fp, r = self.config, self.model.footprint, self.model.radius
        n = cfg.candidates
        now = float(self.distance(pose))
        step = float(np.clip(now / 25.0, 2e-4, 1e-3))
        reach = float(np.clip(2.5 * now + 0.004, 0.006, cfg.max_push_m))
        # Aim points on the outline, by arc length, and the outward normals there (body frame).
        ring = np.asarray(fp.outline.exterior.coords)
        seg = np.diff(ring, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        where = rng.random(n) * lengths.sum()
        edge = np.minimum(np.searchsorted(np.cumsum(lengths), where, side="right"), len(seg) - 1)
        along = (where - np.concatenate([[0.0], np.cumsum(lengths)])[edge]) / lengths[edge]
        aim_b = ring[edge] + along[:, None] * seg[edge]
        tangent = seg[edge] / lengths[edge, None]
        outward_b = np.stack([tangent[:, 1], -tangent[:, 0]], -1)  # right of a counter-clockwise ring
        if not fp.outline.exterior.is_ccw:
            outward_b = -outward_b
        c, s = math.cos(pose[2]), math.sin(pose[2])
        rot = np.array([[c, -s], [s, c]])
        aim = aim_b @ rot.T + pose[:2]
        outward = outward_b @ rot.T
        tilt = np.radians(cfg.max_angle_deg) * (2 * rng.random(n) - 1)
        ct, st = np.cos(tilt), np.sin(tilt)
        inward = -outward
        direction = np.stack([ct * inward[:, 0] - st * inward[:, 1], st * inward[:, 0] + ct * inward[:, 1]], -1)
        near = aim + outward * (r + cfg.gap_m)
        start = near - direction * cfg.approach_m
        ok = self.travel.reachable(pose, disc, start)
        overlap, _, _ = self.model.contact(np.repeat(pose[None], n, 0), near)
        ok &= overlap.max(axis=1) < 0.0
        if not ok.any():
            return None
        start, near, direction = start[ok], near[ok], direction[ok]
        # The disc meets nothing on its way from `start` to `near`: the simulation starts there.
        gap = float(self._wall_gap(pose[None])[0])
        objective = (lambda p: -self._wall_gap(p)) if off_walls else self.distance
        after, end, progress, steps = self.model.push_while_falling(
            np.repeat(pose[None], len(start), 0),
            near,
            near + direction * max(reach, ESCAPE_M * off_walls),
            objective,
            step=step,
        )
        left = self.distance(after)
        # Off the walls, or at least no nearer to them than now.
        inside = self._wall_gap(after) >= min(WALL_M, gap)
        went = shapely.linestrings(np.stack([np.repeat(disc[None], len(start), 0), start], 1))
        crosses = shapely.intersects(went, self.travel.keep_out(pose))
        # Round the object rather than through it: half its girth further, about.
        detour = np.where(crosses, math.pi * (fp.radius + r), 0.0)
        score = (progress if off_walls else left) + cfg.travel_weight * (np.linalg.norm(start - disc, axis=1) + detour)
        helps = -progress > gap + ESCAPE_GAIN_M if off_walls else left < now
        score = np.where(inside & (steps > 0) & helps, score, np.inf)
        return start, end, after, left, score

    def _wall_gap(self, poses: np.ndarray) -> np.ndarray:
        """How far the object's outline keeps inside the arena at poses `(K, 3)` [m] (negative: through a wall)."""
        x0, y0, x1, y1 = self.travel.free.bounds
        r = self.model.radius  # the free box is the arena shrunk by the disc's radius
        pts = np.concatenate(self.model.footprint.polygons)
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        x = poses[:, 0:1] + c * pts[:, 0] - s * pts[:, 1]
        y = poses[:, 1:2] + s * pts[:, 0] + c * pts[:, 1]
        return np.minimum.reduce([x.min(1) - (x0 - r), (x1 + r) - x.max(1), y.min(1) - (y0 - r), (y1 + r) - y.max(1)])

    def plan(self, pose: np.ndarray, disc: np.ndarray, rng: np.random.Generator) -> list[Stroke]:
        """A chain of strokes until the model's coverage of the goal reaches `plan_coverage`."""
        chain: list[Stroke] = []
        failures = 0
        while len(chain) < self.config.max_pushes and self.coverage(pose) < self.config.plan_coverage:
            stroke = self.choose(pose, disc, rng)
            if stroke is None:
                failures += 1
                if failures >= 5:
                    break
                continue
            chain.append(stroke)
            pose, disc = stroke.predicted, stroke.end
        return chain


@dataclass(frozen=True)
class Episode:
    """What a closed-loop execution on a planar table did."""

    success: bool
    """The table's own goal test held at the end."""
    coverage: float
    """The goal's share covered at the end."""
    pushes: int
    """Strokes performed."""
    replans: int
    """How often the plan was made again from an observed pose."""
    plan_s: float
    """Time spent planning and replanning [s]."""
    poses: list[list[float]]
    """The observed poses, the first at the start, one after each stroke."""


def execute(
    planner: PlanarPlanner,
    table: PlanarTable,
    rng: np.random.Generator,
    *,
    reached: Callable[[np.ndarray], bool] | None = None,
    max_pushes: int = 60,
) -> Episode:
    """Run the plan on `table` closed loop: replan whenever the observed pose leaves the predicted one.

    `reached(pose)` is the table's goal test (default: the planner's coverage above `config.coverage`).
    """
    cfg = planner.config
    reached = reached or (lambda p: planner.coverage(p) > cfg.coverage)
    pose, disc = table.observe()
    poses = [pose.tolist()]
    plan_s, replans, pushes = 0.0, -1, 0
    chain: list[Stroke] = []
    while not reached(pose) and not table.done and pushes < max_pushes:
        if not chain:
            t0 = time.perf_counter()
            chain = planner.plan(pose, disc, rng)
            plan_s += time.perf_counter() - t0
            replans += 1
            if not chain:
                break
        stroke = chain.pop(0)
        if not np.allclose(disc, stroke.travel[0]):
            # The disc is not where the plan left it: travel from where it is.
            way = planner.travel.path(pose, disc, stroke.start)
            if way is None:
                chain = []
                continue
            stroke = Stroke(way, stroke.start, stroke.end, stroke.predicted)
        table.perform(stroke)
        pushes += 1
        pose, disc = table.observe()
        poses.append(pose.tolist())
        if table.done:
            break
        off = np.linalg.norm(pose[:2] - stroke.predicted[:2])
        turned = abs(math.degrees(float(wrap(pose[2] - stroke.predicted[2]))))
        if off > cfg.replan_m or turned > cfg.replan_deg:
            chain = []
    return Episode(bool(reached(pose)), planner.coverage(pose), pushes, max(replans, 0), plan_s, poses)
