"""A planar object: the footprint it presses on the table, as a union of convex polygons in its body frame.

Poses here are planar, `(3,)` [x y yaw] of the body frame's origin in the table frame [m, rad]; they turn into
pushplan's 3D poses with `pose3d` (the object lying on its footprint, z given).

Coverage is the goal test of a foreign world like Push-T: the area of the goal footprint that the object's
footprint covers, over the goal's area (gym-pusht's `_get_coverage`, computed with shapely as it is).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon

from pushplan.geometry.poses import Pose


@dataclass(frozen=True)
class Footprint:
    """A union of convex polygons, each `(k, 2)` [m] counter-clockwise, in the body frame; `cog` `(2,)` [m].

    `cog` is the point the object turns about when pushed (its centre of gravity as the physics sets it, which
    need not be the area's centroid: gym-pusht's T turns about (0, 45) mm, its area's centroid is (0, 40.7) mm).
    `gyration` [m] is the radius of gyration about `cog` (sqrt(I / m)), which sets how far a push off the
    centre turns the object rather than moving it.
    """

    polygons: tuple[np.ndarray, ...]
    cog: np.ndarray
    gyration: float

    @cached_property
    def outline(self) -> Polygon:
        """The union as one shapely polygon in the body frame."""
        return shapely.union_all([Polygon(p) for p in self.polygons])

    @cached_property
    def area(self) -> float:
        return float(self.outline.area)

    @cached_property
    def radius(self) -> float:
        """The largest distance of the outline from `cog` [m]."""
        return float(max(np.linalg.norm(np.asarray(p) - self.cog, axis=1).max() for p in self.polygons))

    @cached_property
    def turn_arm(self) -> float:
        """The area's mean distance from its centroid [m]: a turn of t rad uncovers about as much area as a shift
        of `turn_arm * t` (so this weighs the angle in `distance` the way coverage weighs it)."""
        c = np.asarray(self.outline.centroid.coords[0])
        lo, hi = np.asarray(self.outline.bounds[:2]), np.asarray(self.outline.bounds[2:])
        grid = np.stack(np.meshgrid(*(np.linspace(a, b, 60) for a, b in zip(lo, hi, strict=True))), -1).reshape(-1, 2)
        inside = shapely.contains_xy(self.outline, grid[:, 0], grid[:, 1])
        return float(np.linalg.norm(grid[inside] - c, axis=1).mean())

    @cached_property
    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Every polygon's edges, `(P, E, 2)` start points and `(P, E, 2)` end points, polygons padded by repeats."""
        most = max(len(p) for p in self.polygons)
        starts = np.stack([np.concatenate([p, np.repeat(p[-1:], most - len(p), 0)]) for p in self.polygons])
        ends = np.stack(
            [np.concatenate([np.roll(p, -1, 0), np.repeat(p[:1], most - len(p), 0)]) for p in self.polygons]
        )
        return starts, ends

    def placed(self, pose: np.ndarray) -> Polygon:
        """The outline at planar `pose` in the table frame."""
        x, y, yaw = (float(v) for v in pose)
        return affinity.translate(affinity.rotate(self.outline, yaw, origin=(0, 0), use_radians=True), x, y)

    def coverage(self, pose: np.ndarray, goal: np.ndarray) -> float:
        """The share of the goal's area that the object at `pose` covers (gym-pusht's test), in [0, 1]."""
        return float(self.placed(pose).intersection(self.placed(goal)).area / self.area)


def polygons_footprint(polygons: list[list[list[float]]], cog: list[float] | None = None) -> Footprint:
    """A footprint of uniform density from polygon vertex lists [m] (each convex, either winding), its centre of
    gravity `cog` if given, else the area's centroid; the radius of gyration is the uniform solid's about it."""
    polys = tuple(_ccw(np.asarray(p, dtype=float)) for p in polygons)
    whole = MultiPolygon([Polygon(p) for p in polys])
    centre = np.asarray(whole.centroid.coords[0]) if cog is None else np.asarray(cog, dtype=float)
    # The second moment of each polygon about `centre` (the shoelace sums), area-weighted to unit mass.
    second = 0.0
    for p in polys:
        q = p - centre
        x0, y0, x1, y1 = q[:, 0], q[:, 1], np.roll(q[:, 0], -1), np.roll(q[:, 1], -1)
        cross = x0 * y1 - x1 * y0
        second += float(np.sum(cross * (x0 * x0 + x0 * x1 + x1 * x1 + y0 * y0 + y0 * y1 + y1 * y1)) / 12.0)
    return Footprint(polys, centre, math.sqrt(second / whole.area))


def _ccw(p: np.ndarray) -> np.ndarray:
    signed = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    return p if signed > 0 else p[::-1].copy()


def pose3d(pose: np.ndarray, z: float) -> Pose:
    """A planar pose as pushplan's `(7,)` [x y z qw qx qy qz], the object upright at height `z`."""
    x, y, yaw = (float(v) for v in pose)
    return np.array([x, y, z, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def pose2d(pose: Pose) -> np.ndarray:
    """pushplan's `(7,)` pose as planar `(3,)` [x y yaw] (its turn about the vertical)."""
    qw, qx, qy, qz = pose[3:7]
    return np.array([pose[0], pose[1], math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))])
