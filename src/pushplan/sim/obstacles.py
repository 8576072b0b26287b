"""Obstacles on the table: fixtures (walls, blocks, posts) and movable objects, as plain data, and their checks.

An `Obstacle` is plain data, like the rest of a `SceneConfig`: a box, a cylinder or a
wall (a box with a wall's default size, always fixed) standing on the table at (x, y)
(both required: no obstacle stands at the origin by default), turned by yaw. What a kind
is (default size, round or not, fixed or not) is one entry of `OBSTACLE_KINDS`; nothing
outside this module and `sim.build` asks which kind an obstacle is. In the model
(`sim.build.add_obstacles`) a static obstacle is a geom fixed to the world; a movable one
is a free body that the object (or the finger) can push, simulated and settled with the
object, its state part of every snapshot. A movable obstacle may be given
`max_displacement`: how far its centre may end up from where it started, in the plane.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from pushplan.errors import InvalidSetting
from pushplan.geometry.poses import yaw_quat

ObstacleKind = Literal["box", "cylinder", "wall"]


@dataclass(frozen=True)
class ObstacleShape:
    """What one kind of obstacle is: its default size and its two properties (`sim.build` makes its MuJoCo geom)."""

    default_size: tuple[float, float, float]
    """Full extents [m] of an obstacle given no size."""
    round: bool = False
    """A cylinder standing upright: its size is (diameter, diameter, height), its footprint a disc."""
    fixed: bool = False
    """Always fixed to the table (never movable)."""


OBSTACLE_KINDS: dict[str, ObstacleShape] = {
    "box": ObstacleShape((0.06, 0.06, 0.06)),
    "cylinder": ObstacleShape((0.05, 0.05, 0.10), round=True),
    "wall": ObstacleShape((0.30, 0.02, 0.08), fixed=True),
}
"""The obstacle kinds by name (the names of `ObstacleKind`); default sizes: box (x, y, z), cylinder
(diameter, diameter, height), wall (length, thickness, height)."""
assert tuple(OBSTACLE_KINDS) == get_args(ObstacleKind)
STATIC_RGBA = (0.36, 0.40, 0.47, 1.0)
"""Fixtures are drawn slate grey ..."""
MOVABLE_RGBA = (0.95, 0.60, 0.15, 1.0)
"""... movable obstacles orange."""
TABLE_BEYOND_WORKSPACE = 0.15
"""The table top reaches at least this far beyond the workspace on every side [m] (`sim.build`)."""
MAX_SIZE = 2.0
"""No extent of an obstacle may exceed this [m]."""


@dataclass(frozen=True)
class Obstacle:
    """Something on the table besides the object: fixed (a wall, a block) or movable (another object)."""

    kind: ObstacleKind = "box"
    """`box`, `cylinder`, or `wall` (a box with a wall's default size, always fixed)."""
    size: tuple[float, float, float] | None = None
    """Full extents [m]: box and wall (x, y, z) before the yaw; cylinder (diameter, diameter, height).
    None: the kind's default: box 0.06 m cube, cylinder 0.05 m across and 0.10 m tall, wall 0.30 x 0.02 x 0.08 m."""
    x: float = field(kw_only=True)
    """Centre of its footprint on the table, x [m] (required) ..."""
    y: float = field(kw_only=True)
    """... and y [m] (required)."""
    yaw_deg: float = 0.0
    """Its turn about the vertical [deg]. It stands on the table (its bottom at z = 0)."""
    movable: bool = False
    """False: fixed to the table; True: a free body the object and the finger can push."""
    mass: float = 0.2
    """[kg] (movable only)."""
    friction: float | None = None
    """Sliding friction coefficient of the obstacle against everything it touches (table, object, finger);
    None: the scene's object-table friction."""
    max_displacement: float | None = None
    """Movable only: how far its centre may end up from (x, y) in the plane [m]; None: anywhere on the
    table, inside the workspace."""

    @property
    def shape(self) -> ObstacleShape:
        """What its kind is (`OBSTACLE_KINDS`)."""
        return OBSTACLE_KINDS[self.kind]

    @property
    def extents(self) -> tuple[float, float, float]:
        """Full extents [m], the kind's default if none were given."""
        return self.shape.default_size if self.size is None else self.size

    def footprint(self) -> np.ndarray:
        """The corners of its footprint's bounding rectangle on the table, `(4, 2)` [m]."""
        sx, sy, _ = self.extents
        if self.shape.round:
            sy = sx  # a disc's bounding square, whatever the yaw
        yaw = math.radians(self.yaw_deg)
        rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        corners = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [sx / 2, sy / 2]
        return corners @ rot.T + [self.x, self.y]

    def quat(self) -> list[float]:
        """Its orientation, [w x y z]: the yaw about the vertical."""
        return yaw_quat(math.radians(self.yaw_deg)).tolist()


def obstacle_key(i: int, name: str = "") -> str:
    """The setting of obstacle `i` (from 0, as in `scene.obstacles` and the flags), or of its field `name`:
    `scene.obstacles[2].size` (a problem file names it `obstacle[2].size`: `problem.file_key`)."""
    return f"scene.obstacles[{i}]" + (f".{name}" if name else "")


def validate_obstacles(obstacles: tuple[Obstacle, ...], workspace: tuple[float, float, float, float]) -> None:
    """Check a scene's obstacles against its workspace; raise InvalidSetting naming the first bad one and its field."""
    x0, x1, y0, y1 = workspace
    margin = TABLE_BEYOND_WORKSPACE
    if not isinstance(obstacles, tuple):
        raise InvalidSetting("scene.obstacles", f"must be a tuple of Obstacle, got {type(obstacles).__name__}")
    for i, ob in enumerate(obstacles):
        key = functools.partial(obstacle_key, i)
        if not isinstance(ob, Obstacle):
            raise InvalidSetting(key(), f"must be an Obstacle, got {ob!r}")
        if ob.kind not in OBSTACLE_KINDS:
            raise InvalidSetting(key("kind"), f"must be one of {', '.join(OBSTACLE_KINDS)}, got {ob.kind!r}")
        size = ob.extents
        if (
            not isinstance(size, (tuple, list))
            or len(size) != 3
            or not all(_number(v) and 0 < v <= MAX_SIZE for v in size)
        ):
            raise InvalidSetting(key("size"), f"must be 3 numbers above 0 and up to {MAX_SIZE} m, got {_show(size)}")
        if ob.shape.round and size[0] != size[1]:
            raise InvalidSetting(key("size"), f"of a {ob.kind} is (diameter, diameter, height), got {list(size)}")
        for name in ("x", "y", "yaw_deg"):
            if not _number(getattr(ob, name)):
                raise InvalidSetting(key(name), f"must be a finite number, got {getattr(ob, name)!r}")
        if not isinstance(ob.movable, bool):
            raise InvalidSetting(key("movable"), f"must be true or false, got {ob.movable!r}")
        if ob.shape.fixed and ob.movable:
            raise InvalidSetting(key("movable"), f"is refused: a {ob.kind} is fixed to the table; use kind = 'box'")
        if not (_number(ob.mass) and 0 < ob.mass <= 100):
            raise InvalidSetting(key("mass"), f"must be a number above 0 and up to 100 kg, got {ob.mass!r}")
        if ob.friction is not None and not (_number(ob.friction) and 0 <= ob.friction <= 5):
            raise InvalidSetting(key("friction"), f"must be a number from 0 to 5, got {ob.friction!r}")
        if ob.max_displacement is not None:
            if not ob.movable:
                raise InvalidSetting(key("max_displacement"), "is for movable obstacles (movable = true)")
            if not (_number(ob.max_displacement) and ob.max_displacement >= 0):
                raise InvalidSetting(
                    key("max_displacement"), f"must be a number of metres from 0 up, got {ob.max_displacement!r}"
                )
        (fx0, fy0), (fx1, fy1) = ob.footprint().min(axis=0), ob.footprint().max(axis=0)
        if fx0 < x0 - margin or fx1 > x1 + margin or fy0 < y0 - margin or fy1 > y1 + margin:
            raise InvalidSetting(
                key(),
                f"at ({ob.x}, {ob.y}) is off the table: its footprint must lie within {margin} m of the "
                f"workspace x [{x0}, {x1}], y [{y0}, {y1}]",
            )
        if ob.movable and not (x0 <= ob.x <= x1 and y0 <= ob.y <= y1):
            raise InvalidSetting(
                key(),
                f"at ({ob.x}, {ob.y}) is movable, so it must start inside the workspace "
                f"x [{x0}, {x1}], y [{y0}, {y1}] (where it must stay)",
            )


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _show(value: object) -> object:
    return list(value) if isinstance(value, tuple) else value
