"""The scene of a problem (`[scene]`): the table, the object, the robot and the obstacles, and their checks."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from pushplan.config.checks import _number, _positive
from pushplan.errors import InvalidSetting, PushplanError
from pushplan.robots.registry import RobotName, robot_for
from pushplan.sim.kinds import ObjectKind, make_object
from pushplan.sim.objects import ObjectShape
from pushplan.sim.obstacles import Obstacle, validate_obstacles

SUPPORT_MIN = 0.1
"""The least `SceneConfig.support`: a face bearing on a patch a tenth of its size."""


@dataclass(frozen=True)
class SceneConfig:
    """The table, the object, the robot and the obstacles."""

    object: ObjectKind = "polyflap"
    """Which object is pushed (mesh: see `mesh`)."""
    size: tuple[float, float, float] | None = None
    """Full extents [m]: polyflap (flange length, width, thickness); box (x, y, z);
    cylinder (diameter, diameter, height). None: the object's default."""
    mass: float | None = None
    """Object mass [kg]; None: the object's default (a mesh: density times its volume)."""
    mesh: str | None = None
    """A mesh object's OBJ or STL file (in a problem file: relative to that file)."""
    scale: float | None = None
    """A mesh object's scale: file units times this are metres; None: 1."""
    density: float | None = None
    """A mesh object's density [kg/m^3], if no mass is given; None: 500."""
    com: tuple[float, float, float] | None = None
    """A mesh object's centre of mass in its file's frame, scaled [m]; None: that of a uniform solid."""
    com_offset: tuple[float, float, float] | None = None
    """Where the centre of mass really is: dx, dy, dz [m] from the object's own (a uniform solid's, a mesh's `com`)
    in the object's frame, inside its bounding box; the mass and the inertia about the centre of mass stay, and
    poses stay those of the object's frame. None: [0, 0, 0]."""
    rolling_friction: float | None = None
    """Rolling and torsional friction of object-table contacts [m] (MuJoCo's condim 6: the resisting torque
    is this times the normal force); None: 0.002 for objects that roll (a cylinder, a mesh), none for others."""
    support: float | None = None
    """Where the object presses on the table, for its boxes (the box, the polyflap's flanges): a face on the
    table bears on the corners of the face shrunk by this about its centre, from SUPPORT_MIN (0.1) to 1
    (`sim.build.add_support`; calibration fits it); None: on the face's own corners, as MuJoCo's box contacts
    do."""
    friction: float = 0.5
    """Sliding friction coefficient between object and table."""
    finger_friction: float = 0.3
    """Sliding friction coefficient between finger and object."""
    robot: RobotName = "finger"
    """`finger`: a free-flying sphere of radius 0.015 m; `katana`: a 5-axis Katana arm with that sphere
    on a rigid finger, standing at the table edge (it reaches only part of the workspace); `panda`: a
    7-joint Franka Panda with the same finger, standing there too; `mjcf`: an arm from `robot_file`."""
    workspace: tuple[float, float, float, float] = (-0.25, 0.25, -0.30, 0.30)
    """Where the object may be: x_min, x_max, y_min, y_max [m] on the table top (z = 0)."""
    timestep: float = 0.002
    """Physics time step [s]."""
    robot_file: str | None = None
    """`mjcf`: the arm's MJCF file (in a problem file: relative to it)."""
    tip_site: str | None = None
    """`mjcf`: the site in it at the centre of the finger's tip sphere."""
    tip_radius: float | None = None
    """`mjcf`: the radius of the tip sphere added at that site [m]; None: 0.015."""
    base: tuple[float, float, float] | None = None
    """`mjcf`: where the arm stands on the table top, x [m], y [m], yaw_deg (0: facing +x)."""
    joints: tuple[str, ...] | None = None
    """`mjcf`: the joints the planner moves, base to tip; None: every hinge joint from the base to the tip site."""
    home: tuple[float, ...] | None = None
    """`mjcf`: where the arm waits [rad], one angle per joint; None: the file's keyframe `home`, else zeros."""
    joint_speeds: tuple[float, ...] | None = None
    """`mjcf`: the joints' speed limits [rad/s]; None: 2.0 each."""
    obstacles: tuple[Obstacle, ...] = ()
    """Walls, fixtures and movable objects on the table (`[[obstacle]]` tables in a problem file)."""

    @property
    def diameter(self) -> float:
        """L of eq. (4): the diagonal of the workspace [m]."""
        x0, x1, y0, y1 = self.workspace
        return math.hypot(x1 - x0, y1 - y0)


def validate_scene(scene: SceneConfig) -> None:
    try:
        shape = make_object(scene)
    except InvalidSetting:
        raise
    except PushplanError as err:
        raise InvalidSetting("scene.object", f"is refused: {err}") from None
    if scene.com_offset is not None:
        _check_com_offset(scene.com_offset, shape)
    if scene.rolling_friction is not None:
        _positive("scene.rolling_friction", scene.rolling_friction, upper=0.1, allow_zero=True)
    support = scene.support
    if support is not None and not (_number(support) and SUPPORT_MIN <= support <= 1.0):
        raise InvalidSetting("scene.support", f"must be a number from {SUPPORT_MIN} to 1, got {support!r}")
    _positive("scene.friction", scene.friction, upper=5.0, allow_zero=True)
    _positive("scene.finger_friction", scene.finger_friction, upper=5.0, allow_zero=True)
    _positive("scene.timestep", scene.timestep, upper=0.01)
    ws = scene.workspace
    if (
        not isinstance(ws, (tuple, list))
        or len(ws) != 4
        or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in ws)
    ):
        raise InvalidSetting("scene.workspace", f"must be 4 finite numbers x_min, x_max, y_min, y_max, got {ws}")
    if not (ws[0] < ws[1] and ws[2] < ws[3]) or max(abs(v) for v in ws) > 2.0:
        raise InvalidSetting("scene.workspace", f"must have x_min < x_max and y_min < y_max within 2 m, got {list(ws)}")
    validate_obstacles(scene.obstacles, scene.workspace)
    robot_for(scene)  # an unknown robot, or one that cannot be made, says why


def _check_com_offset(offset: Any, shape: ObjectShape) -> None:
    low, high = shape.hull.min(axis=0), shape.hull.max(axis=0)
    box = ", ".join(f"{axis} [{lo:.4g}, {hi:.4g}]" for axis, lo, hi in zip("xyz", low, high, strict=True))
    numbers = isinstance(offset, (tuple, list)) and len(offset) == 3
    numbers = numbers and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in offset)
    if not (numbers and all(math.isfinite(v) for v in offset) and all(low <= offset) and all(offset <= high)):
        shown = list(offset) if isinstance(offset, (tuple, list)) else offset
        raise InvalidSetting(
            "scene.com_offset",
            f"must be 3 finite numbers dx, dy, dz [m] inside the {shape.kind}'s bounding box {box} "
            f"(its frame), got {shown!r}",
        )
