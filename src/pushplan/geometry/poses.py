"""Poses, quaternions and the paper's pose metric rho (eqs. 2-4).

A pose is `(7,) [x y z qw qx qy qz]`: world frame, metres, MuJoCo's quaternion order.
Every function takes a single pose or a stack `(n, 7)` and broadcasts.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from pushplan.errors import PushplanError, short

Pose = np.ndarray
"""`(7,) [x y z qw qx qy qz]`, world frame, metres."""


def finite_numbers(value: object, shape: tuple[int, ...], name: str, what: str) -> np.ndarray:
    """`value` (a list of numbers, nested to `shape`) as a float array, or ValueError `NAME must be WHAT, got ...`.

    A dimension of -1 in `shape` takes any length; booleans and strings are not numbers.
    """
    try:
        array = np.asarray(value, dtype=float)
        numeric = np.asarray(value).dtype.kind in "iuf" and not _holds_bool(value)
    except (TypeError, ValueError):
        array, numeric = np.zeros(0), False
    fits = array.ndim == len(shape) and all(n in (-1, m) for n, m in zip(shape, array.shape, strict=True))
    if not (numeric and fits and np.all(np.isfinite(array))):
        raise ValueError(f"{name} must be {what}, finite, got {short(value)}")
    return array


def _holds_bool(value: object) -> bool:
    """Is there a True or False among `value`'s items (nested lists too)? JSON's `true` is no number."""
    if isinstance(value, (list, tuple)):
        return any(_holds_bool(v) for v in value)
    return isinstance(value, (bool, np.bool_))


def as_pose(value: object, name: str = "pose") -> Pose:
    """Return `value` as a float `(7,)` pose with a unit quaternion, or raise naming `name`."""
    try:
        pose = finite_numbers(value, (7,), name, "7 numbers [x y z qw qx qy qz]")
    except ValueError as err:
        raise PushplanError(str(err)) from None
    norm = np.linalg.norm(pose[3:])
    if norm < 1e-9:
        raise PushplanError(f"{name} has a zero quaternion")
    return np.concatenate([pose[:3], pose[3:] / norm])


def quat_mul(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Hamilton product q1 * q2 of `(..., 4) [w x y z]` quaternions."""
    w1, x1, y1, z1 = np.moveaxis(np.asarray(q1, dtype=float), -1, 0)
    w2, x2, y2, z2 = np.moveaxis(np.asarray(q2, dtype=float), -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse, for unit quaternions)."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_from_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Unit quaternion rotating by `angle` [rad] about `axis` (any length > 0)."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def yaw_quat(yaw: float) -> np.ndarray:
    """Rotation by `yaw` [rad] about the world's vertical axis."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def quat_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The shortest rotation taking direction `u` onto direction `v`."""
    u = np.asarray(u, dtype=float) / np.linalg.norm(u)
    v = np.asarray(v, dtype=float) / np.linalg.norm(v)
    c = float(np.dot(u, v))
    if c < -1 + 1e-12:
        # Opposite directions: any axis perpendicular to u will do.
        other = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        return quat_from_axis_angle(np.cross(u, other), np.pi)
    q = np.concatenate([[1.0 + c], np.cross(u, v)])
    return q / np.linalg.norm(q)


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors `(..., 3)` by unit quaternions `(..., 4)`."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w, r = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(r, v)
    return v + w * t + np.cross(r, t)


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """`(3, 3)` rotation matrix of one unit quaternion."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def transform_points(pose: Pose, points: np.ndarray) -> np.ndarray:
    """Body-frame points `(n, 3)` to world frame under `pose`."""
    return rotate(pose[3:], points) + pose[:3]


def random_quat(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Uniformly distributed rotations (Shoemake's method): `(4,)` or `(n, 4)`."""
    u1, u2, u3 = rng.random((3,) if n is None else (3, n))
    a, b = np.sqrt(1 - u1), np.sqrt(u1)
    q = np.stack(
        [
            a * np.sin(2 * np.pi * u2),
            a * np.cos(2 * np.pi * u2),
            b * np.sin(2 * np.pi * u3),
            b * np.cos(2 * np.pi * u3),
        ],
        axis=-1,
    )
    return q


Symmetry = Literal["none", "axis", "yaw", "box"]
"""Which turns of the object leave a pose the same, for the rotation error, rho and the goal test:
`none`: every turn counts (faces told apart); `axis`: a spin about the object's own z axis does not
count (a cylinder's axis); `yaw`: a turn about the world's vertical does not count (only the face on
the table matters); `box`: the 180-degree turns about the object's x, y and z axes do not count."""
SYMMETRIES: tuple[str, ...] = ("none", "axis", "yaw", "box")


def _closeness(q: np.ndarray, goal: np.ndarray, symmetry: str) -> np.ndarray:
    """max |q . g'| over the symmetric copies g' of `goal`: cos(half the smallest turn from q to them)."""
    q, goal = np.asarray(q, dtype=float), np.asarray(goal, dtype=float)
    if symmetry == "yaw":  # g' = yaw * goal: the world-frame turn from goal to q, its twist about z removed
        w, _, _, z = np.moveaxis(quat_mul(q, quat_conj(goal)), -1, 0)
        return np.sqrt(w * w + z * z)
    w, x, y, z = np.moveaxis(quat_mul(quat_conj(goal), q), -1, 0)  # the body-frame turn from goal to q
    if symmetry == "axis":  # g' = goal * spin about the body z axis
        return np.sqrt(w * w + z * z)
    if symmetry == "box":  # g' = goal * (1, x, y or z half-turn)
        return np.max(np.abs(np.stack([w, x, y, z])), axis=0)
    return np.abs(w)


def rotation_distance(q1: np.ndarray, q2: np.ndarray, symmetry: str = "none") -> np.ndarray:
    """Eq. (2): (2/pi) * min(acos(q.q'), acos(q.(-q'))) in [0, 1]; with a `symmetry`, the least over `q2`'s copies."""
    if symmetry == "none":
        dot = np.abs(np.sum(np.asarray(q1) * np.asarray(q2), axis=-1))
    else:
        dot = _closeness(q1, q2, symmetry)
    return (2.0 / np.pi) * np.arccos(np.clip(dot, 0.0, 1.0))


def rho(x1: Pose, x2: Pose, diameter: float, symmetry: str = "none") -> np.ndarray:
    """Eq. (4): 1/2 rotation distance + 1/2 position distance / L, L = `diameter` [m]."""
    x1 = np.asarray(x1, dtype=float)
    x2 = np.asarray(x2, dtype=float)
    trans = np.linalg.norm(x1[..., :3] - x2[..., :3], axis=-1)
    return 0.5 * rotation_distance(x1[..., 3:], x2[..., 3:], symmetry) + 0.5 * trans / diameter


def rho_to(
    target: Pose, diameter: float, symmetry: str = "none", position_only: bool = False
) -> Callable[[Sequence[float]], float]:
    """rho(pose, target) of eq. (4) as a fast scalar function of one pose.

    The same formula as `rho`, in plain floats: it runs once per control period
    inside the push loop, where numpy's per-call overhead would dominate.
    `position_only` (a goal that leaves the orientation free): the position half alone,
    so that a push is judged by how much nearer it brings the object, not by how it turns it.
    """
    tx, ty, tz, tw, ti, tj, tk = (float(v) for v in target)
    half_over_l = 0.5 / diameter

    if position_only:

        def position_distance(pose: Sequence[float]) -> float:
            x, y, z = pose[0], pose[1], pose[2]
            return half_over_l * math.sqrt((x - tx) ** 2 + (y - ty) ** 2 + (z - tz) ** 2)

        return position_distance

    if symmetry == "none":

        def distance(pose: Sequence[float]) -> float:
            x, y, z, w, i, j, k = pose
            dot = min(1.0, abs(w * tw + i * ti + j * tj + k * tk))
            return math.acos(dot) / math.pi + half_over_l * math.sqrt((x - tx) ** 2 + (y - ty) ** 2 + (z - tz) ** 2)

        return distance

    goal = np.array([tw, ti, tj, tk])

    def symmetric_distance(pose: Sequence[float]) -> float:
        x, y, z = pose[0], pose[1], pose[2]
        dot = min(1.0, float(_closeness(np.asarray(pose[3:7], dtype=float), goal, symmetry)))
        return math.acos(dot) / math.pi + half_over_l * math.sqrt((x - tx) ** 2 + (y - ty) ** 2 + (z - tz) ** 2)

    return symmetric_distance


def translation_error(x1: Pose, x2: Pose) -> np.ndarray:
    """Distance between the positions [m]."""
    return np.linalg.norm(np.asarray(x1)[..., :3] - np.asarray(x2)[..., :3], axis=-1)


def rotation_error_deg(x1: Pose, x2: Pose, symmetry: str = "none") -> np.ndarray:
    """Angle of the rotation taking one orientation to the other [deg], in [0, 180].

    With a `symmetry` (see `Symmetry`): the smallest angle from `x1` to a symmetric copy of `x2`.
    """
    if symmetry != "none":
        c = np.clip(
            _closeness(np.asarray(x1, dtype=float)[..., 3:], np.asarray(x2, dtype=float)[..., 3:], symmetry), 0, 1
        )
        return np.degrees(2.0 * np.arctan2(np.sqrt(np.maximum(0.0, 1.0 - c * c)), c))
    # atan2 of the relative quaternion stays exact near zero, where acos(dot) loses digits.
    rel = quat_mul(quat_conj(np.asarray(x1, dtype=float)[..., 3:]), np.asarray(x2, dtype=float)[..., 3:])
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(rel[..., 1:], axis=-1), np.abs(rel[..., 0])))


def random_poses(rng: np.random.Generator, n: int, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """`(n, 7)` poses: positions uniform in the box [low, high] `(3,)`, rotations uniform."""
    positions = rng.uniform(low, high, size=(n, 3))
    return np.concatenate([positions, random_quat(rng, n)], axis=1)


@dataclass(frozen=True, eq=False)
class GoalRegion:
    """The poses within `meters` [m] and `degrees` [deg] (the turn up to `symmetry`) of `center` `(7,)`: the one
    goal test (`pose in region`) of every planner, improvement, execution and replay."""

    center: Pose
    meters: float
    degrees: float
    symmetry: str = "none"

    @classmethod
    def of(cls, goal: Pose, cfg: Any, symmetry: str = "none") -> GoalRegion:
        """`goal` within the planner's tolerances (`cfg`: a `PlannerConfig`, its `goal_tolerance_m` [m] and
        `goal_tolerance_deg` [deg])."""
        return cls(goal, cfg.goal_tolerance_m, cfg.goal_tolerance_deg, symmetry)

    def __contains__(self, pose: Pose) -> bool:
        return bool(
            translation_error(pose, self.center) <= self.meters
            and rotation_error_deg(pose, self.center, self.symmetry) <= self.degrees
        )
