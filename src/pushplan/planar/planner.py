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
from shapely.geometry import LineString

from pushplan.planar.model import PlanarModel
from pushplan.planar.travel import Travel, path_length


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

    def perform(self, stroke: Stroke) -> bool:
        """Move the disc along the stroke's travel and line; False once the table will take no more."""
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
    simulated: int = 0
    """Pushes simulated so far."""

    def distance(self, poses: np.ndarray) -> np.ndarray:
        """How far poses `(..., 3)` are from the goal [m]: the shift, and the turn weighed by the outline's
        turning arm (so that equal distances lose about equal coverage)."""
        d = poses[..., :2] - self.goal[:2]
        turn = wrap(poses[..., 2] - self.goal[2]) * self.model.footprint.turn_arm
        return np.sqrt(np.sum(d * d, -1) + turn * turn)

    def coverage(self, pose: np.ndarray) -> float:
        return self.model.footprint.coverage(pose, self.goal)

    def choose(self, pose: np.ndarray, disc: np.ndarray, rng: np.random.Generator) -> Stroke | None:
        """The best of N sampled pushes from the object at `pose` `(3,)`, the disc at `disc` `(2,)`."""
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
        outward_b = np.stack([tangent[:, 1], -tangent[:, 0]], -1)  # the exterior ring runs counter-clockwise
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
        ok = self.travel.clear(pose, start)
        overlap, _, _ = self.model.contact(np.repeat(pose[None], n, 0), near)
        ok &= overlap.max(axis=1) < 0.0
        if not ok.any():
            return None
        start, direction = start[ok], direction[ok]
        ends = start + direction * (cfg.approach_m + reach)
        track, discs = self.model.sweep(np.repeat(pose[None], len(start), 0), start, ends, step=step)
        self.simulated += len(start)
        dist = self.distance(track)  # (S + 1, K)
        best = np.argmin(dist, axis=0)
        k = np.arange(len(start))
        after, end, left = track[best, k], discs[best, k], dist[best, k]
        inside = self._in_arena(after)
        went = shapely.linestrings(np.stack([np.repeat(disc[None], len(start), 0), start], 1))
        crosses = shapely.intersects(went, self.travel.keep_out(pose))
        # Round the object rather than through it: half its girth further, about.
        detour = np.where(crosses, math.pi * (fp.radius + r), 0.0)
        score = left + cfg.travel_weight * (np.linalg.norm(start - disc, axis=1) + detour)
        score = np.where(inside & (best > 0) & (left < now), score, np.inf)
        for i in np.argsort(score, kind="stable")[:8]:
            if not np.isfinite(score[i]):
                return None
            way = self.travel.path(pose, disc, start[i])
            if way is not None:
                return Stroke(way, start[i], end[i], after[i])
        return None

    def _in_arena(self, poses: np.ndarray) -> np.ndarray:
        """Which object poses `(K, 3)` keep the whole outline inside the arena."""
        x0, y0, x1, y1 = self.travel.free.bounds
        margin = self.model.radius  # the free box is the arena shrunk by the disc's radius
        pts = np.concatenate(self.model.footprint.polygons)
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        x = poses[:, 0:1] + c * pts[:, 0] - s * pts[:, 1]
        y = poses[:, 1:2] + s * pts[:, 0] + c * pts[:, 1]
        lo_x, lo_y, hi_x, hi_y = x0 - margin, y0 - margin, x1 + margin, y1 + margin
        return (x.min(1) > lo_x) & (x.max(1) < hi_x) & (y.min(1) > lo_y) & (y.max(1) < hi_y)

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
    while not reached(pose) and pushes < max_pushes:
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
        more = table.perform(stroke)
        pushes += 1
        pose, disc = table.observe()
        poses.append(pose.tolist())
        if not more:
            break
        off = np.linalg.norm(pose[:2] - stroke.predicted[:2])
        turned = abs(math.degrees(float(wrap(pose[2] - stroke.predicted[2]))))
        if off > cfg.replan_m or turned > cfg.replan_deg:
            chain = []
    return Episode(bool(reached(pose)), planner.coverage(pose), pushes, max(replans, 0), plan_s, poses)


def stroke_length(stroke: Stroke) -> float:
    """How far the disc moves for `stroke`: its travel and its line [m]."""
    return path_length(stroke.travel) + float(np.linalg.norm(stroke.end - stroke.start))


def line_of(stroke: Stroke) -> LineString:
    return LineString([stroke.start, stroke.end])
