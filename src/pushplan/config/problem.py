"""What to solve: the scene, the start and goal placements, the planner's settings and the seed.

A `Problem` is plain data: it can be built, validated, saved to TOML and loaded again
without planning. Defaults are the paper's set-up (section III) where it gives one.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from pushplan.config.checks import _build, _check_keys, _drop_none
from pushplan.config.files import FILE_KEYS, file_key, files_resolved, problem_path, read_problem_file, relative_path
from pushplan.config.model import ModelConfig, validate_model
from pushplan.config.planner import PlannerConfig, validate_planner
from pushplan.config.scene import SceneConfig, validate_scene
from pushplan.errors import InvalidSetting, PushplanError
from pushplan.geometry.poses import SYMMETRIES, Symmetry
from pushplan.robots.registry import robot_for
from pushplan.sim.kinds import make_object
from pushplan.sim.objects import DEFAULT_FACES, ObjectShape
from pushplan.sim.obstacles import Obstacle, obstacle_key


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
    """Goal only: which turns of the object count as the same pose (see `geometry.poses.Symmetry`): `none`,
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
    model: ModelConfig = field(default_factory=ModelConfig)
    """What predicts a push (`[model]`): MuJoCo, or the planar model of a world where nothing lifts."""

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
        validate_model(self.model)
        if self.planner.goal_coverage is not None and self.model.kind != "planar":
            raise InvalidSetting("planner.goal_coverage", "is a planar model's goal test: set [model] kind = 'planar'")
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
        if self.model == ModelConfig():
            del data["model"]  # the default model: a problem file need not say it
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
        _check_keys(data, {"scene", "start", "goal", "planner", "seed", "obstacle", "model"}, source)
        if isinstance(data.get("scene"), dict) and "obstacles" in data["scene"]:
            raise PushplanError(f"{source}: [scene]: write obstacles as [[obstacle]] tables, not scene.obstacles")
        kwargs: dict[str, Any] = {}
        for key, kind in (
            ("scene", SceneConfig),
            ("start", Placement),
            ("goal", Placement),
            ("planner", PlannerConfig),
            ("model", ModelConfig),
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
