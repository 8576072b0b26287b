"""The pusher's way round the object between pushes, where it cannot lift: a shortest path in the plane.

The disc keeps `clearance` [m] from the object's outline (its centre `radius + clearance` away) and stays inside
the arena. The path is the shortest one in the visibility graph of the inflated outline's corners: straight
where the way is clear, round the object where it is not.
"""

from __future__ import annotations

import heapq

import numpy as np
import shapely
import shapely.ops
from shapely.geometry import LineString, Point, Polygon, box
from shapely.prepared import prep

from pushplan.planar.shape import Footprint

CLEARANCE_M = 0.012
"""How far the disc's edge keeps from the object's outline while it travels [m] ..."""
TIGHT_CLEARANCE_M = 0.004
"""... or, where there is no such way (the object near a wall), this far."""


class Travel:
    """Ways for a disc of `radius` [m] round `footprint` placed at a pose, inside `arena` (x0, y0, x1, y1) [m]."""

    def __init__(self, footprint: Footprint, radius: float, arena: tuple[float, float, float, float]) -> None:
        self.footprint = footprint
        self.radius = radius
        x0, y0, x1, y1 = arena
        self.free = box(x0 + radius, y0 + radius, x1 - radius, y1 - radius)
        """Where the disc's centre may be."""

    def keep_out(self, pose: np.ndarray, clearance: float = CLEARANCE_M) -> Polygon:
        """Where the disc's centre must not go while travelling, with the object at planar `pose`."""
        return self.footprint.placed(pose).buffer(self.radius + clearance, quad_segs=3)

    def reachable(self, pose: np.ndarray, disc: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Which disc centres `(K, 2)` the disc at `disc` can travel to with the object at `pose`, `(K,)`: those in
        the same piece of the free plane (the object near a wall cuts it in two), `TIGHT_CLEARANCE_M` kept."""
        free = self.free.difference(self.keep_out(pose, TIGHT_CLEARANCE_M * 0.9))
        pieces = list(getattr(free, "geoms", [free]))
        if not pieces:
            return np.zeros(len(points), dtype=bool)
        here = Point(disc)
        piece = min(pieces, key=lambda g: g.distance(here))  # the disc just after a push touches the object
        return shapely.contains_xy(piece, points[:, 0], points[:, 1])

    def path(self, pose: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """The shortest way `(n, 2)` from `start` to `goal` with the object at `pose`, keeping `CLEARANCE_M` from
        it where it can and `TIGHT_CLEARANCE_M` where it must; None if there is no way.

        `start` may lie inside the clearance (the disc where its last push left it): it first backs straight
        away from the object to the nearest clear point.
        """
        way = self._path(pose, start, goal, CLEARANCE_M)
        return way if way is not None else self._path(pose, start, goal, TIGHT_CLEARANCE_M)

    def _path(self, pose: np.ndarray, start: np.ndarray, goal: np.ndarray, clearance: float) -> np.ndarray | None:
        out = self.keep_out(pose, clearance)
        inner = self.keep_out(pose, clearance * 0.9)
        head: list[np.ndarray] = []
        if inner.contains(Point(start)):
            nearest = shapely.ops.nearest_points(out.exterior, Point(start))[0]
            away = np.asarray(nearest.coords[0]) - start
            start_out = start + away * (1.0 + 1e-3 / max(np.linalg.norm(away), 1e-9))
            head = [np.asarray(start, float)]
            start = start_out
        if inner.contains(Point(goal)) or not self.free.buffer(1e-9).contains(Point(goal)):
            return None
        nodes = [np.asarray(start, float), np.asarray(goal, float)]
        # The corners of the free plane round the object: the inflated outline's, and where it meets the walls.
        region = self.free.difference(out)
        for piece in getattr(region, "geoms", [region]):
            for ring in (piece.exterior, *piece.interiors):
                nodes += list(np.asarray(ring.coords[:-1]))
        prepared = prep(inner)

        def visible(a: int, b: int) -> bool:
            return not prepared.intersects(LineString([nodes[a], nodes[b]]))

        if visible(0, 1):
            way = [nodes[0], nodes[1]]
        else:
            way = _dijkstra(nodes, visible)
            if way is None:
                return None
        return np.asarray(head + way)


def _dijkstra(nodes: list[np.ndarray], visible) -> list[np.ndarray] | None:
    best = {0: 0.0}
    came: dict[int, int] = {}
    queue = [(0.0, 0)]
    done: set[int] = set()
    while queue:
        cost, i = heapq.heappop(queue)
        if i in done:
            continue
        done.add(i)
        if i == 1:
            way = [1]
            while way[-1] != 0:
                way.append(came[way[-1]])
            return [nodes[j] for j in reversed(way)]
        for j in range(len(nodes)):
            if j in done or j == i or not visible(i, j):
                continue
            c = cost + float(np.linalg.norm(nodes[j] - nodes[i]))
            if c < best.get(j, np.inf):
                best[j], came[j] = c, i
                heapq.heappush(queue, (c, j))
    return None
