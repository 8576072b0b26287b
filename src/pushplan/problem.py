"""What to solve: the scene, the start and goal placements, the planner's settings and the seed.

A `Problem` is plain data: it can be built, validated, saved to TOML and loaded again
without planning. Defaults are the paper's set-up (section III) where it gives one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import tomli_w

from pushplan.errors import InvalidSetting, PushplanError, did_you_mean, short
from pushplan.poses import SYMMETRIES, Symmetry
from pushplan.robots.registry import RobotName, robot_for
from pushplan.scene.kinds import make_object
from pushplan.scene.objects import DEFAULT_FACES, ObjectKind, ObjectShape
from pushplan.scene.obstacles import Obstacle, obstacle_key, validate_obstacles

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
    (`scene.build.add_support`; calibration fits it); None: on the face's own corners, as MuJoCo's box contacts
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


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the two-level RRT (Algorithms 1-4)."""

    pushes: int = 8
    """N: random pushes tried per local-planner iteration (the paper: 4, 8, 12)."""
    push_distance: float = 0.05
    """d: how far the push line is extended beyond each surface point [m]."""
    push_speed: float = 0.1
    """Finger speed along the push line [m/s]."""
    dt: float = 0.05
    """Control period: rho is checked every dt of simulated time [s]."""
    epsilon: float = 0.05
    """The local planner stops once rho to its target is below this."""
    max_pushes_per_edge: int = 5
    """Most pushes chained into one tree edge (the paper: typically 2-5)."""
    max_failures: int = 2
    """Local-planner iterations with no improving push (in all, per edge) before it gives up."""
    max_pushes_to_goal: int = 100
    """Most pushes chained into an edge towards the goal: it runs on like greedy while rho falls (the paper's
    planner, `two-level-paper`: `max_pushes_per_edge`, as towards any other target)."""
    greedy_start: int = 20
    """The default planner (`two-level`) first runs the greedy planner, giving up after this many rounds of N pushes
    in a row lower rho no further, unless a fixture crosses the straight way from start to goal: where it reaches
    the goal its chain is the first solution, and the tree's plan, searched for as with 0 (off), replaces it once
    found (see `baselines.TwoLevel`)."""
    goal_bias: float = 0.5
    """Probability that RANDOM STATE returns the goal."""
    goal_backoff: int = 0
    """After this many goal-directed extensions in a row that bring no node closer to the goal, the goal
    bias halves (again after as many more, down to an eighth); a node closer to the goal restores it.
    0: the goal bias stays as it is."""
    sampling: Literal["stable", "uniform"] = "stable"
    """RANDOM STATE: `stable` resting poses on the table, or the paper's `uniform` SE(3)."""
    goal_tolerance_m: float = 0.02
    """The goal is reached within this translation [m] ..."""
    goal_tolerance_deg: float = 10.0
    """... and this rotation [deg]."""
    time_limit: float = 300.0
    """Wall-clock budget [s]."""
    max_nodes: int = 20_000
    """Most nodes in the tree (a trap grows a tree of 1000 within a minute: the time limit is the budget that binds)."""
    max_iterations: int = 100_000
    """Most RRT iterations (candidate poses drawn)."""
    settle_time: float = 3.0
    """Longest simulated time allowed for the object to come to rest after a push [s]."""
    improve: float = 60.0
    """Most wall time spent improving (shortening) a solution once found [s], within the time limit; 0: none."""
    improve_tries: int = 400
    """Most candidate changes tried while improving (with `improve_patience`, a count budget: the same seed, the
    same improved plan)."""
    improve_patience: int = 8
    """Improving a plan of n pushes stops after this x n candidate changes in a row (at least 5) change nothing."""
    improve_effort: float = 1.0
    """Shortening stops when it stops paying: once the steps it has simulated since its last gain pass this x
    (n - 1) x the steps the search simulated to its first solution (n: the plan's pushes, n - 1 the most it can
    still save: a plan of 2 pushes has little left to gain). Counted in simulated steps, not seconds, so the plan
    is the same on any machine. 0: no such limit (the time limits, `improve_tries` and `improve_patience` only)."""
    robust: int = 0
    """K: score every candidate push also on K perturbed copies of the model (0: on the model alone)."""
    robust_mode: Literal["expected", "worst"] = "expected"
    """Score of a candidate over the model and its copies: the mean rho, or the largest."""
    robust_friction: float = 0.3
    """Copies' friction factors lie within 1 +- this."""
    robust_mass: float = 0.2
    """Copies' mass factors lie within 1 +- this."""
    robust_com: float = 0.01
    """Copies' centre of mass is moved by up to this [m]."""
    robust_pose: float = 0.005
    """Copies' object is moved by up to this [m] and turned by up to this [rad] before the push."""

    @property
    def free_rotation(self) -> bool:
        """Does the goal leave the orientation free (a rotation tolerance of 180 degrees: position only)?

        Then every planner judges pushes by the position half of rho alone (`poses.rho_to`)."""
        return self.goal_tolerance_deg >= 180.0


@dataclass(frozen=True)
class Placement:
    """An object at rest on the table: centre of mass at (x, y) (the object's own: `com_offset` leaves poses be), turned
    by yaw, on a face."""

    x: float
    """Where the object's centre of mass rests on the table, x [m] (required) ..."""
    y: float
    """... and y [m] (required)."""
    yaw_deg: float = 0.0
    """Its turn about the vertical [deg]."""
    face: str | int | tuple[float, float, float] | None = None
    """The face on the table: its name (`a` or `b` for the polyflap), its index in the object's list
    (`pushplan faces`), or the body-frame direction that faces the table (`[0, 0, -1]`: the nearest
    face's); None: the object's first stable face."""
    symmetry: Symmetry | None = None
    """Goal only: which turns of the object count as the same pose (see `poses.Symmetry`): `none`,
    `axis` (spin about the object's own z axis), `yaw` (turn about the vertical), `box` (half-turns
    about its axes); None: the object's own (a cylinder: `axis`; the others: `none`)."""


DEFAULT_START = (0.0, -0.14)
"""Where the default problem's object starts [m] ..."""
DEFAULT_GOAL = (0.0, 0.14)
"""... and where it should go: 28 cm on, as in the paper's example."""


@dataclass(frozen=True)
class Problem:
    """A full planning problem.

    A start or goal left out (None) is the default problem's: the object at `DEFAULT_START` /
    `DEFAULT_GOAL`, yaw 0, on the faces the object names for it (the polyflap: `a`, then `b`, the
    paper's flip; a box or cylinder: its first stable face for both). After construction both are
    always a `Placement`.
    """

    scene: SceneConfig = field(default_factory=SceneConfig)
    start: Placement | None = None
    goal: Placement | None = None
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    seed: int = 0
    """Seed of every random draw (a non-negative integer): the same problem and seed give the same plan."""

    def __post_init__(self) -> None:
        faces = DEFAULT_FACES.get(self.scene.object, (None, None))
        for name, xy, face in (("start", DEFAULT_START, faces[0]), ("goal", DEFAULT_GOAL, faces[1])):
            if getattr(self, name) is None:
                object.__setattr__(self, name, Placement(*xy, 0.0, face))

    @property
    def symmetry(self) -> str:
        """The symmetry of the goal: the goal's, else the object's own."""
        return self.goal.symmetry or make_object(self.scene).symmetry

    def validated(self) -> Problem:
        """Check every field; return self, or raise PushplanError naming the bad one."""
        validate_scene(self.scene)
        validate_planner(self.planner)
        shape = make_object(self.scene)
        for name, place in (("start", self.start), ("goal", self.goal)):
            _check_placement(name, place, self.scene, shape)
        if self.start.symmetry is not None:
            raise InvalidSetting("start.symmetry", "is the goal's: set it in [goal]")
        if self.goal.symmetry is not None and self.goal.symmetry not in SYMMETRIES:
            raise InvalidSetting("goal.symmetry", f"must be one of {', '.join(SYMMETRIES)}, got {self.goal.symmetry!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise InvalidSetting("seed", f"must be a non-negative integer, got {self.seed!r}")
        return self

    def to_dict(self, folder: str | Path | None = None) -> dict[str, Any]:
        """Plain nested dict (the TOML and plan.json form); None fields are left out.

        The obstacles are the top-level list `obstacle` (TOML's `[[obstacle]]`), absent when there are none.
        With `folder`, the files the scene names (`FILE_KEYS`) are named relative to it (where the dict is written).
        """
        data = _drop_none(dataclasses.asdict(self))
        obstacles = data["scene"].pop("obstacles")
        if obstacles:
            data["obstacle"] = [_drop_none(o) for o in obstacles]
        if folder is not None:
            for key in FILE_KEYS:
                if key in data["scene"]:
                    data["scene"][key] = relative_path(data["scene"][key], folder)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "problem") -> Problem:
        """Build from the nested dict form, naming unknown keys and wrong types."""
        if not isinstance(data, dict):
            raise PushplanError(f"{source}: expected a table of settings")
        _check_keys(data, {"scene", "start", "goal", "planner", "seed", "obstacle"}, source)
        if isinstance(data.get("scene"), dict) and "obstacles" in data["scene"]:
            raise PushplanError(f"{source}: [scene]: write obstacles as [[obstacle]] tables, not scene.obstacles")
        kwargs: dict[str, Any] = {}
        for key, kind in (
            ("scene", SceneConfig),
            ("start", Placement),
            ("goal", Placement),
            ("planner", PlannerConfig),
        ):
            if key in data:
                kwargs[key] = _build(kind, data[key], f"{source}: [{key}]")
        if "seed" in data:
            kwargs["seed"] = data["seed"]
        if "obstacle" in data:
            tables = data["obstacle"]
            if not isinstance(tables, list):
                raise PushplanError(f"{source}: obstacle must be an array of tables ([[obstacle]]), got {tables!r}")
            where = [f"{source}: {file_key(obstacle_key(i))}" for i in range(len(tables))]  # FILE: obstacle[i]
            obstacles = tuple(_build(Obstacle, t, w) for t, w in zip(tables, where, strict=True))
            kwargs["scene"] = dataclasses.replace(kwargs.get("scene", SceneConfig()), obstacles=obstacles)
        return cls(**kwargs)

    @classmethod
    def from_file_dict(cls, data: dict[str, Any], path: str | Path) -> Problem:
        """`from_dict(data)` validated, a bad setting named with the file it came from."""
        try:
            return cls.from_dict(files_resolved(data, Path(path).parent), str(path)).validated()
        except InvalidSetting as err:
            raise err.named(f"{path}: {file_key(err.key)}") from None

    def save(self, path: str | Path) -> None:
        """Write as TOML (the files it names relative to its folder, as `load` reads them)."""
        Path(path).write_text(tomli_w.dumps(self.to_dict(Path(path).parent)))

    @classmethod
    def load(cls, path: str | Path) -> Problem:
        """Read a TOML problem file (or a problem shipped with pushplan, by name: see `problem_path`); validate it."""
        path = problem_path(path)
        return cls.from_file_dict(read_problem_file(path), path)


FILE_KEYS = ("mesh", "robot_file")
"""The scene keys that name a file: in a problem file named relative to that file, in plan.json to the plan's folder."""


def files_resolved(data: Any, folder: Path) -> Any:
    """The problem dict `data` with the files its scene names (`FILE_KEYS`) read relative to `folder`, made absolute:
    where they are, whatever the working folder."""
    scene = data.get("scene") if isinstance(data, dict) else None
    for key in FILE_KEYS:
        named = scene.get(key) if isinstance(scene, dict) else None
        if isinstance(named, str):
            scene = {**scene, key: str((folder / Path(named).expanduser()).resolve())}
            data = {**data, "scene": scene}
    return data


def relative_path(named: str, folder: str | Path) -> str:
    """`named` (relative to the working folder, or absolute) as a path relative to `folder`, with `/` between parts."""
    target, folder = Path(named).expanduser().resolve(), Path(folder).resolve()
    try:
        return Path(os.path.relpath(target, folder)).as_posix()
    except ValueError:  # another drive (Windows): no relative path leads there
        return target.as_posix()


SHIPPED = resources.files("pushplan") / "problems"
"""Problem files that ship with the package (package data), named by `shipped_problems`."""


def shipped_problems() -> list[str]:
    """Names of the problems shipped with pushplan."""
    return sorted(p.name.removesuffix(".toml") for p in SHIPPED.iterdir() if p.name.endswith(".toml"))


def problem_path(path: str | Path) -> Path:
    """`path` itself, or, for a bare name that is no file (`default`), the shipped problem file of that name."""
    path = Path(path)
    shipped = SHIPPED / f"{path}.toml"
    if not path.exists() and path.suffix == "" and len(path.parts) == 1 and shipped.is_file():
        return Path(str(shipped))
    return path


def read_problem_file(path: Path) -> dict[str, Any]:
    """The TOML file's tables as a dict, or one readable error."""
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        names = ", ".join(shipped_problems())
        raise PushplanError(f"problem file not found: {path} (shipped problems, by name: {names})") from None
    except (OSError, UnicodeDecodeError) as err:
        raise PushplanError(f"cannot read problem file {path}: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise PushplanError(f"{path} is not valid TOML: {err}") from None


def file_key(key: str) -> str:
    """A setting's key as a problem file names it: `scene.friction` as it is, obstacle `i`'s (`scene.obstacles[i]`,
    `[[obstacle]]` table `i` from 0) as `obstacle[i]`."""
    return re.sub(r"^scene\.obstacles\[", "obstacle[", key)


def dict_digest(data: dict[str, Any]) -> str:
    """SHA-256 (hex) of a JSON-able dict, independent of key order and spacing."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def parse_placement(text: str, name: str) -> Placement:
    """Parse `X,Y,YAW_DEG[,FACE]` as given on the command line."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) not in (3, 4):
        raise PushplanError(f"--{name} must be X,Y,YAW_DEG[,FACE], got {text!r}")
    try:
        x, y, yaw = (float(p) for p in parts[:3])
    except ValueError:
        raise PushplanError(f"--{name} must be X,Y,YAW_DEG[,FACE] with numbers, got {text!r}") from None
    return Placement(x, y, yaw, parts[3] if len(parts) == 4 else None)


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


def validate_planner(cfg: PlannerConfig) -> None:
    if not isinstance(cfg.robust, int) or isinstance(cfg.robust, bool) or not 0 <= cfg.robust <= 64:
        raise InvalidSetting("planner.robust", f"must be an integer from 0 to 64, got {cfg.robust!r}")
    if cfg.robust_mode not in ("expected", "worst"):
        raise InvalidSetting("planner.robust_mode", f"must be expected or worst, got {cfg.robust_mode!r}")
    for name, upper in (("robust_friction", 0.9), ("robust_mass", 0.9), ("robust_com", 0.05), ("robust_pose", 0.05)):
        _positive(f"planner.{name}", getattr(cfg, name), upper=upper, allow_zero=True)
    positive = ("pushes", "max_pushes_per_edge", "max_failures", "max_pushes_to_goal", "max_nodes", "max_iterations")
    for name in (*positive, "improve_patience"):
        value = getattr(cfg, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise InvalidSetting(f"planner.{name}", f"must be a positive integer, got {value!r}")
    # The line's start must leave the finger outside the object: d above the tip radius.
    if not (_number(cfg.push_distance) and 0.02 <= cfg.push_distance <= 1.0):
        raise InvalidSetting("planner.push_distance", f"must be a number from 0.02 to 1 m, got {cfg.push_distance!r}")
    _positive("planner.push_speed", cfg.push_speed, upper=2.0)
    _positive("planner.dt", cfg.dt, upper=1.0)
    _positive("planner.epsilon", cfg.epsilon, upper=1.0)
    _positive("planner.goal_tolerance_m", cfg.goal_tolerance_m, upper=1.0)
    _positive("planner.goal_tolerance_deg", cfg.goal_tolerance_deg, upper=180.0)
    _positive("planner.time_limit", cfg.time_limit, upper=1e7)
    _positive("planner.settle_time", cfg.settle_time, upper=60.0)
    _positive("planner.goal_bias", cfg.goal_bias, upper=1.0, allow_zero=True)
    _positive("planner.improve", cfg.improve, upper=1e7, allow_zero=True)
    _positive("planner.improve_effort", cfg.improve_effort, upper=1e6, allow_zero=True)
    for name in ("improve_tries", "goal_backoff", "greedy_start"):
        value = getattr(cfg, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise InvalidSetting(f"planner.{name}", f"must be a non-negative integer (0: off), got {value!r}")
    if cfg.sampling not in ("stable", "uniform"):
        raise InvalidSetting("planner.sampling", f"must be stable or uniform, got {cfg.sampling!r}")


def _number(value: Any) -> bool:
    """Is `value` a finite number (not a boolean)?"""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _positive(name: str, value: Any, upper: float, allow_zero: bool = False) -> None:
    ok = _number(value)
    if not ok or value < 0 or (value == 0 and not allow_zero) or value > upper:
        within = f"from 0 to {upper:g}" if allow_zero else f"above 0 and at most {upper:g}"
        raise InvalidSetting(name, f"must be a number {within}, got {value!r}")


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


def _check_placement(name: str, place: Placement, scene: SceneConfig, shape: ObjectShape) -> None:
    values = (place.x, place.y, place.yaw_deg)
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values):
        raise InvalidSetting(name, f"must have finite numbers x, y, yaw_deg, got {list(values)}")
    x0, x1, y0, y1 = scene.workspace
    if not (x0 <= place.x <= x1 and y0 <= place.y <= y1):
        raise InvalidSetting(
            name, f"position ({place.x}, {place.y}) is off the workspace x [{x0}, {x1}], y [{y0}, {y1}] on the table"
        )
    robot = robot_for(scene)
    if not robot.reaches(place.x, place.y):
        raise InvalidSetting(
            name,
            f"position ({place.x}, {place.y}) is out of the {robot.name} arm's reach: it must be {robot.reach_text()}",
        )
    if place.face is not None:
        try:
            shape.face_name(place.face)
        except PushplanError as err:
            raise InvalidSetting(f"{name}.face", str(err)) from None


def _check_keys(data: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(data) - allowed, key=str)
    if unknown:
        key = str(unknown[0])
        guess = did_you_mean(key, allowed)
        raise PushplanError(
            f"{where}: unknown key {key!r}{guess or '; allowed: ' + ', '.join(sorted(allowed))}"
            + (f" ({len(unknown) - 1} more unknown: {', '.join(map(repr, unknown[1:]))})" if len(unknown) > 1 else "")
        )


def _build(kind: type, data: Any, where: str) -> Any:
    if not isinstance(data, dict):
        raise PushplanError(f"{where}: expected a table of settings, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(kind)}
    _check_keys(data, set(fields), where)
    kwargs = {}
    for key, value in data.items():
        if isinstance(value, dict):  # no setting is a table of its own
            raise PushplanError(f"{where}: {key} must be a value, not a table, got {short(value)}")
        kwargs[key] = _frozen(value)
    missing = [f.name for f in fields.values() if f.default is dataclasses.MISSING and f.name not in kwargs]
    if missing:
        raise PushplanError(f"{where}: missing key {missing[0]!r}")
    return kind(**kwargs)


def _frozen(value: Any) -> Any:
    """A TOML or JSON value as a setting holds it: lists (nested too) as tuples, so that a config stays hashable."""
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, dict):
        return {k: _frozen(v) for k, v in value.items()}
    return value


def _drop_none(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _drop_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, tuple):
        return list(value)
    return value
