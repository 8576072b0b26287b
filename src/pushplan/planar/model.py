"""The planar quasi-static pushing model: a disc pusher against a footprint on a table.

The classic model of pushing a slider on a plane (Lynch and Mason's limit surface, with Lee and Cutkosky's
ellipsoidal approximation): the object moves slowly, so the pusher's contact force balances the table's
friction, and the object's twist (about its centre of gravity) is the limit surface's normal at that wrench,
`twist = diag(1, 1, 1 / c^2) wrench` for an ellipsoid of ratio `c` [m]. The contact is Coulomb's with the
pusher's friction coefficient `mu`: the contact sticks while its force lies inside the friction cone and slides
along the cone's edge otherwise.

The same equations hold for a world without table friction whose bodies keep no velocity from one step to the
next (gym-pusht's pymunk space, damping 0): there each step's contact impulse resolves the pusher's overlap,
and the body's velocity is the inverse mass matrix times that impulse, an ellipsoid of ratio c = the radius
of gyration. So the model family spans both, by its three numbers: `c`, `mu` and the centre of gravity.

A push moves the disc's centre along a straight line in steps of `step` [m]; at each step the object moves just
enough to clear the disc (the quasi-static motion over that step). Everything is vectorised over many pushes
at once, the way the planner tries candidates: thousands of pushes per second on one core.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pushplan.planar.shape import Footprint


@dataclass(frozen=True)
class PlanarParams:
    """The model's numbers; None keeps the footprint's own."""

    mu: float = 0.0
    """The pusher-object friction coefficient (0: frictionless contact, as in gym-pusht)."""
    gyration: float | None = None
    """The limit surface's ratio c [m] (None: the footprint's radius of gyration)."""
    cog_shift: tuple[float, float] = (0.0, 0.0)
    """A shift of the turning centre from the footprint's `cog`, in the body frame [m]."""


class PlanarModel:
    """Pushes of a disc of `radius` [m] against `footprint`, predicted quasi-statically."""

    def __init__(self, footprint: Footprint, radius: float, params: PlanarParams | None = None) -> None:
        self.footprint = footprint
        self.radius = float(radius)
        self.params = params or PlanarParams()
        self.c2 = float(self.params.gyration or footprint.gyration) ** 2
        self.cog = footprint.cog + np.asarray(self.params.cog_shift, dtype=float)
        self._a, self._b = footprint.edges  # (P, E, 2)

    # --- geometry --------------------------------------------------------------------------
    def contact(self, poses: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per polygon, how far discs at `points` `(K, 2)` overlap the object at `poses` `(K, 3)`.

        Returns the overlap `(K, P)` [m] (negative: the gap), the contact point `(K, P, 2)` and the unit normal
        from the disc into the object `(K, P, 2)`, in the table frame.
        """
        cos, sin = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        d = points - poses[:, :2]
        q = np.stack([cos * d[:, 0] + sin * d[:, 1], -sin * d[:, 0] + cos * d[:, 1]], -1)  # body frame (K, 2)
        a, ab = self._a[None], (self._b - self._a)[None]  # (1, P, E, 2)
        rel = q[:, None, None, :] - a
        t = np.clip(np.sum(rel * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-18), 0.0, 1.0)
        closest = a + t[..., None] * ab  # (K, P, E, 2)
        gap = np.linalg.norm(q[:, None, None, :] - closest, axis=-1)
        nearest = np.argmin(gap, -1)  # (K, P)
        take = np.take_along_axis
        cp = take(closest, nearest[..., None, None], 2)[:, :, 0]  # (K, P, 2)
        dist = take(gap, nearest[..., None], 2)[..., 0]
        inside = np.all(ab[..., 0] * rel[..., 1] - ab[..., 1] * rel[..., 0] >= 0.0, -1)  # (K, P)
        into = np.where(inside[..., None], q[:, None] - cp, cp - q[:, None])
        norm = np.linalg.norm(into, axis=-1, keepdims=True)
        # A disc centre exactly on the outline: push along the nearest edge's inward normal.
        edge = take(ab[0][None].repeat(len(q), 0), nearest[..., None, None], 2)[:, :, 0]
        inward = np.stack([-edge[..., 1], edge[..., 0]], -1)
        fallback = inward / np.maximum(np.linalg.norm(inward, axis=-1, keepdims=True), 1e-18)
        n_body = np.where(norm > 1e-12, into / np.maximum(norm, 1e-18), fallback)
        overlap = self.radius + np.where(inside, dist, -dist)
        rot = np.stack([np.stack([cos, -sin], -1), np.stack([sin, cos], -1)], -2)  # (K, 2, 2) body -> table
        cp_w = np.einsum("kij,kpj->kpi", rot, cp) + poses[:, None, :2]
        n_w = np.einsum("kij,kpj->kpi", rot, n_body)
        return overlap, cp_w, n_w

    # --- motion ----------------------------------------------------------------------------
    def resolve(self, poses: np.ndarray, points: np.ndarray, moves: np.ndarray) -> np.ndarray:
        """The poses after discs at `points` `(K, 2)`, having just moved by `moves` `(K, 2)`, push the object clear.

        Each overlapping polygon's contact in turn (twice over, for a disc in an inside corner): the contact
        point must move out by the overlap along the normal, and along the tangent with the disc while the
        force stays within the friction cone. A polygon's contact is measured after the one before it has
        moved the object.
        """
        poses = poses.copy()
        mu, c2 = self.params.mu, self.c2
        rows = np.arange(len(poses))
        for again in range(2):
            # The disc's slide along the contact is taken up once; the second pass only clears what is left.
            slides = moves if not again else np.zeros_like(moves)
            overlap, cps, normals = self.contact(poses[rows], points[rows])
            touched = np.zeros(len(rows), dtype=bool)
            for p in range(overlap.shape[1]):
                if p > 0 and touched.any():  # the object has moved since: measure again where it did
                    moved = np.flatnonzero(touched)
                    overlap[moved], cps[moved], normals[moved] = self.contact(poses[rows[moved]], points[rows[moved]])
                hit = overlap[:, p] > 0.0
                if not hit.any():
                    continue
                j = np.flatnonzero(hit)
                k = rows[j]
                poses[k] = self._clear(poses[k], cps[j, p], normals[j, p], overlap[j, p], slides[k], mu, c2)
                touched |= hit
            rows = rows[touched]
            if not len(rows):
                break
        return poses

    def _clear(
        self,
        poses: np.ndarray,
        cp: np.ndarray,
        n: np.ndarray,
        depth: np.ndarray,
        move: np.ndarray,
        mu: float,
        c2: float,
    ) -> np.ndarray:
        cos, sin = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        cog = poses[:, :2] + np.stack(
            [cos * self.cog[0] - sin * self.cog[1], sin * self.cog[0] + cos * self.cog[1]], -1
        )
        r = cp - cog
        t = np.stack([-n[:, 1], n[:, 0]], -1)
        # The contact point's motion per unit force along n and t: J A J^T, with A = diag(1, 1, 1/c^2).
        rn = r[:, 0] * n[:, 1] - r[:, 1] * n[:, 0]
        rt = r[:, 0] * t[:, 1] - r[:, 1] * t[:, 0]
        knn, ktt, knt = 1.0 + rn * rn / c2, 1.0 + rt * rt / c2, rn * rt / c2
        slide = np.sum(move * t, -1)
        if mu > 0.0:
            # Sticking: the contact point goes out by `depth` and along with the disc by `slide`.
            det = knn * ktt - knt * knt
            fn = (ktt * depth - knt * slide) / det
            ft = (knn * slide - knt * depth) / det
            sticks = np.abs(ft) <= mu * fn
            sign = np.sign(ft)
            # (A very thin limit surface can make the slipping contact's stiffness vanish: no pull, ever.)
            fn_slip = depth / np.maximum(knn + sign * mu * knt, 1e-9)
            fn = np.where(sticks, fn, fn_slip)
            ft = np.where(sticks, ft, sign * mu * fn_slip)
        else:
            fn, ft = depth / knn, np.zeros_like(depth)
        force = fn[:, None] * n + ft[:, None] * t
        turn = (r[:, 0] * force[:, 1] - r[:, 1] * force[:, 0]) / c2
        out = poses.copy()
        # The centre of gravity moves by the force (unit mass); the body turns about it.
        new_cog = cog + force
        yaw = poses[:, 2] + turn
        c, s = np.cos(yaw), np.sin(yaw)
        out[:, 0] = new_cog[:, 0] - (c * self.cog[0] - s * self.cog[1])
        out[:, 1] = new_cog[:, 1] - (s * self.cog[0] + c * self.cog[1])
        out[:, 2] = yaw
        return out

    def sweep(
        self, poses: np.ndarray, starts: np.ndarray, ends: np.ndarray, *, step: float = 1e-3
    ) -> tuple[np.ndarray, np.ndarray]:
        """Discs moved from `starts` to `ends` `(K, 2)` against objects at `poses` `(K, 3)`.

        Returns the poses after every step, `(S + 1, K, 3)` (index 0: before the push), and the disc centres
        `(S + 1, K, 2)`; all pushes take the same number of steps S, each its own step length.
        """
        poses = np.asarray(poses, dtype=float)
        starts, ends = np.asarray(starts, dtype=float), np.asarray(ends, dtype=float)
        steps = max(1, int(np.ceil(np.max(np.linalg.norm(ends - starts, axis=1)) / step)))
        move = (ends - starts) / steps
        track, discs = [poses], [starts]
        for i in range(1, steps + 1):
            point = starts + move * i
            poses = self.resolve(poses, point, move)
            track.append(poses)
            discs.append(point)
        return np.stack(track), np.stack(discs)

    def push_while_falling(
        self,
        poses: np.ndarray,
        starts: np.ndarray,
        ends: np.ndarray,
        score: Callable[[np.ndarray], np.ndarray],
        *,
        step: float = 1e-3,
        fall: float = 1e-5,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Discs from `starts` towards `ends` `(K, 2)` against objects at `poses` `(K, 3)`, each interrupted at the
        first rise of `score(poses) -> (K,)` once it has fallen by `fall` (the paper's closed loop).

        Returns, per push, the pose where its score was lowest `(K, 3)`, the disc's centre there `(K, 2)`, that
        score `(K,)` and the steps taken to it `(K,)` (0: no step lowered the score).
        """
        poses = np.asarray(poses, dtype=float).copy()
        starts, ends = np.asarray(starts, dtype=float), np.asarray(ends, dtype=float)
        steps = max(1, int(np.ceil(np.max(np.linalg.norm(ends - starts, axis=1)) / step)))
        move = (ends - starts) / steps
        best_score = np.asarray(score(poses), dtype=float).copy()
        initial = best_score.copy()
        best_pose, best_disc = poses.copy(), starts.copy()
        best_step = np.zeros(len(poses), dtype=int)
        active = np.arange(len(poses))
        for i in range(1, steps + 1):
            point = starts[active] + move[active] * i
            poses[active] = self.resolve(poses[active], point, move[active])
            now = np.asarray(score(poses[active]), dtype=float)
            better = now < best_score[active]
            k = active[better]
            best_score[k], best_pose[k], best_disc[k], best_step[k] = now[better], poses[k], point[better], i
            rising = (now > best_score[active] + 1e-9) & (best_score[active] < initial[active] - fall)
            active = active[~rising]
            if not len(active):
                break
        return best_pose, best_disc, best_score, best_step

    def push(self, pose: np.ndarray, path: np.ndarray, *, step: float = 1e-3) -> np.ndarray:
        """The pose after the disc follows the polyline `path` `(n, 2)` from `pose` `(3,)`."""
        pose = np.asarray(pose, dtype=float)[None]
        for a, b in itertools.pairwise(path):
            pose = self.sweep(pose, a[None], b[None], step=step)[0][-1]
        return pose[0]
