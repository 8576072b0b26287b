"""`Plan`: the result of planning, its pushes and what each is predicted to do, and its JSON form (plan.json)."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from pushplan.actions.pushes import Push
from pushplan.config.files import FILE_KEYS, dict_digest, file_key, files_resolved, write_json_atomic
from pushplan.config.problem import Problem
from pushplan.errors import InvalidSetting, PushplanError, short
from pushplan.geometry.poses import (
    Pose,
    as_pose,
    finite_numbers,
    rho,
    rotation_error_deg,
    translation_error,
)
from pushplan.result.schema import (
    SCHEMA,
    _boolean,
    _check_files,
    _check_kind,
    _check_summary,
    _integer,
    _list,
    _not_a_json_number,
    _reason,
    _table,
    _tree,
    bundled,
    file_sha256,
)
from pushplan.result.tree import Tree
from pushplan.robots.base import Robot
from pushplan.robots.registry import robot_for
from pushplan.sim.kinds import make_object
from pushplan.sim.world import World


@dataclass(frozen=True)
class PlannedPush:
    """One push of a plan and what the planner predicts it does."""

    push: Push
    periods: int
    """Control periods of dt the finger moves along the line before it withdraws."""
    pose: Pose
    """Predicted settled object pose after the push, `(7,)`."""
    face: str | None
    """Face the object rests on after the push (plan.json's `resting_face`, also by that name)."""
    node: int
    """The tree node this push's edge leads to."""
    obstacles: np.ndarray | None = None
    """Predicted settled poses of the movable obstacles after the push, `(m, 7)`; None when there are none
    (plan.json's `obstacle_poses`, also by that name)."""
    travel: np.ndarray | None = None
    """Where the pusher goes before the push, `(n, 2)` [m] in the plane, its way round the object to the line's
    start (the planar model, whose pusher cannot lift); None: it lifts over (MuJoCo's finger and arms)."""

    @property
    def resting_face(self) -> str | None:
        """`face`, by plan.json's name for it."""
        return self.face

    @property
    def obstacle_poses(self) -> np.ndarray | None:
        """`obstacles`, by plan.json's name for them."""
        return self.obstacles

    def to_dict(self, dt: float, robot: Robot) -> dict[str, Any]:
        data = {
            **self.push.to_dict(),
            **robot.write_motion(self.push.motion, self.periods),
            "periods": self.periods,
            "duration_s": self.periods * dt,
            "pose": self.pose.tolist(),
            "resting_face": self.face,
            "node": self.node,
        }
        if self.obstacles is not None:
            data["obstacle_poses"] = self.obstacles.tolist()
        if self.travel is not None:
            data["travel"] = self.travel.tolist()
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any], robot: Robot) -> PlannedPush:
        """Read and check one push; `robot` reads and checks its motion (an arm's joint trajectories).

        A bad key raises ValueError (KeyError for a missing one) that names it: `speed must be > 0, got -0.1`.
        """
        if not isinstance(data, dict):
            raise ValueError(f"must be a table of start, end, speed, periods ..., got {short(data)}")
        periods, node = (_integer(data[key], key) for key in ("periods", "node"))
        if periods < 1:
            raise ValueError(f"periods must be at least 1 (a push runs one control period or more), got {periods}")
        push = Push.from_dict(data, robot.read_motion(data, periods))
        obstacles = None
        if "obstacle_poses" in data:
            obstacles = finite_numbers(data["obstacle_poses"], (-1, 7), "obstacle_poses", "rows of 7 numbers")
            obstacles = np.array([as_pose(p, "obstacle_poses") for p in obstacles]).reshape(-1, 7)
        _check_kind(data["duration_s"], "float", "duration_s")
        face = data["resting_face"]
        if face is not None and not isinstance(face, str):
            raise ValueError(f"resting_face must be a face's name or null, got {short(face)}")
        travel = None if "travel" not in data else finite_numbers(data["travel"], (-1, 2), "travel", "rows of x, y")
        return cls(push, periods, as_pose(data["pose"]), face, node, obstacles, travel)


@dataclass(frozen=True)
class SimCost:
    """What simulating cost: physics steps, settle caps hit, and time [s] in MuJoCo's stepping, the arm's IK and its
    approach planning (OMPL). Costs add and subtract (`after - before`: what happened in between)."""

    steps: int = 0
    caps: int = 0
    physics_s: float = 0.0
    ik_s: float = 0.0
    ompl_s: float = 0.0

    def __add__(self, other: SimCost) -> SimCost:
        return SimCost(*(a + b for a, b in zip(dataclasses.astuple(self), dataclasses.astuple(other), strict=True)))

    def __sub__(self, other: SimCost) -> SimCost:
        return SimCost(*(a - b for a, b in zip(dataclasses.astuple(self), dataclasses.astuple(other), strict=True)))

    @classmethod
    def of(cls, world: World) -> SimCost:
        """What `world` has simulated since it was made."""
        robot = world.driver.times()
        return cls(world.sim_steps, world.settle_cap_hits, world.physics_s, robot["ik"], robot["ompl"])


@dataclass(frozen=True)
class PlanStats:
    """What planning a plan took: plan.json's `stats` (docs/plan-json.md), one record for every planner.

    Every planner fills the fields up to `workers`; a field that is None was not recorded (`physics_s`, `ik_s`
    and `ompl_s` the two-level planners' own, the `improve` ones there only after improvement) and is left out
    of plan.json. `first_solution_s` is None where no solution was found as well (written as null beside
    `first_solution_sim_steps`). Keys that a plan.json has and no field names are kept in `extra`, so a plan
    re-serialises to the stats it was read with.
    """

    wall_time_s: float = 0.0
    """Search and improvement [s]."""
    sim_steps: int = 0
    """MuJoCo steps simulated, search and improvement."""
    sim_steps_per_s: float = 0.0
    """The search's steps per second of the search's wall time."""
    nodes: int = 0
    """Tree nodes grown, the root and improvement's included (greedy: its chain; OMPL: the poses its pushes reached)."""
    iterations: int = 0
    """The search's iterations (OMPL: the pushes it propagated)."""
    pushes_simulated: int = 0
    """Candidate pushes simulated, search and improvement."""
    settle_cap_hits: int = 0
    stop_reason: str = ""
    """A `pushplan.planning.base.StopReason` (plan.json: its text, such as "goal" or "time_limit"); read from a
    file, the text as written."""
    workers: int = 1
    planner: str | None = None
    """The `pushplan.planning.registry.PLANNERS` name it was planned with."""
    physics_s: float | None = None
    """Wall time inside MuJoCo's stepping, the arm's IK and its approach planning [s], summed over the workers."""
    ik_s: float | None = None
    ompl_s: float | None = None
    first_solution_s: float | None = None
    """When the search found a plan that reaches the goal [s]; None if it found none."""
    first_solution_sim_steps: int | None = None
    """The steps the search simulated (to its first solution, where it found one), before improvement."""
    improve_s: float | None = None
    improve_tries: int | None = None
    pushes_before_improve: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    """What a plan.json's stats hold that no field names (none of the planners here writes any)."""

    @classmethod
    def of_search(cls, cost: SimCost, pushes: int, *, timed: bool, **fields: Any) -> PlanStats:
        """A search's stats: what its candidates `cost`, `pushes` of them, the times too where it is `timed`,
        and the other `fields`."""
        times = {"physics_s": cost.physics_s, "ik_s": cost.ik_s, "ompl_s": cost.ompl_s} if timed else {}
        return cls(sim_steps=cost.steps, settle_cap_hits=cost.caps, pushes_simulated=pushes, **times, **fields)

    def cost(self) -> SimCost:
        """What was simulated, as a `SimCost` (a time not recorded: 0)."""
        return SimCost(
            self.sim_steps, self.settle_cap_hits, self.physics_s or 0.0, self.ik_s or 0.0, self.ompl_s or 0.0
        )

    def adding(self, cost: SimCost, pushes: int) -> PlanStats:
        """These stats with `cost` and `pushes` candidates more simulated; its times only where these record them."""
        times = {}
        if self.physics_s is not None:
            times = {"physics_s": self.physics_s + cost.physics_s, "ik_s": (self.ik_s or 0.0) + cost.ik_s}
            times["ompl_s"] = (self.ompl_s or 0.0) + cost.ompl_s
        steps, caps = self.sim_steps + cost.steps, self.settle_cap_hits + cost.caps
        return dataclasses.replace(
            self, sim_steps=steps, settle_cap_hits=caps, pushes_simulated=self.pushes_simulated + pushes, **times
        )

    def ended(self, wall: float, stop_reason: str) -> PlanStats:
        """These stats of a search that stopped for `stop_reason` after `wall` [s]."""
        per_s = self.sim_steps / wall if wall > 0 else 0.0
        return dataclasses.replace(self, wall_time_s=wall, sim_steps_per_s=per_s, stop_reason=stop_reason)

    def to_dict(self) -> dict[str, Any]:
        """plan.json's form: the fields in order, those not recorded left out, then `extra`."""
        data: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "first_solution_s":
                if value is not None or self.first_solution_sim_steps is not None:
                    data[f.name] = value
            elif f.name != "extra" and (value is not None or f.default is not None):
                data[f.name] = value
        return {**data, **self.extra}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PlanStats:
        """Read plan.json's stats; a field the file lacks keeps the field's default.

        A value not of its field's kind (a finite number, an integer, a string; null where the field may be None)
        raises ValueError naming it."""
        names = {f.name for f in fields(cls)} - {"extra"}
        known = {k: v for k, v in data.items() if k in names}
        for f in fields(cls):
            if f.name in known:
                _check_kind(known[f.name], str(f.type), f"stats.{f.name}")
        return cls(**known, extra={k: v for k, v in data.items() if k not in names})


@dataclass(frozen=True)
class Outcome:
    """Where a plan ends, as plan.json states it."""

    final_pose: Pose
    """`(7,)`, the object's settled pose after the last push."""
    success: bool
    """Is `final_pose` within the goal tolerances?"""
    goal_distance: float
    """rho from `final_pose` to the goal."""


@dataclass
class Plan:
    """A push plan from the problem's start towards its goal."""

    problem: Problem
    start_pose: Pose
    goal_pose: Pose
    pushes: list[PlannedPush]
    success: bool
    tree: Tree = field(default_factory=Tree)
    """The nodes the planner grew (plan.json's `tree`)."""
    path: list[int] = field(default_factory=list)
    """Tree nodes from the root to the plan's last node."""
    stats: PlanStats = field(default_factory=PlanStats)
    """What planning it took (plan.json's `stats`)."""
    written: Outcome | None = None
    """What the plan.json it was loaded from says the plan ends in (`final_pose`, `success`, `goal_distance`),
    which `replay` checks; None for a plan made in memory (then its own `final_pose`, `success`, `goal_distance`)."""

    @property
    def final_pose(self) -> Pose:
        """The last push's predicted pose (the start's without pushes)."""
        return self.pushes[-1].pose if self.pushes else self.start_pose

    @property
    def claimed(self) -> Outcome:
        """Where the plan says it ends: as its file has it (`written`), else as its pushes predict."""
        return self.written or Outcome(self.final_pose, self.success, self.goal_distance)

    @property
    def final_obstacle_poses(self) -> np.ndarray | None:
        """The movable obstacles' predicted poses at the end, `(m, 7)`; None without movable obstacles or pushes."""
        return self.pushes[-1].obstacles if self.pushes else None

    @property
    def goal_distance(self) -> float:
        return float(rho(self.final_pose, self.goal_pose, self.problem.scene.diameter, self.problem.symmetry))

    @property
    def translation_error_m(self) -> float:
        return float(translation_error(self.final_pose, self.goal_pose))

    @property
    def rotation_error_deg(self) -> float:
        return float(rotation_error_deg(self.final_pose, self.goal_pose, self.problem.symmetry))

    def cost(self) -> dict[str, Any]:
        """What the plan costs to execute (`cost_of`)."""
        return cost_of(self.pushes, self.problem)

    def to_dict(self, folder: str | Path | None = None) -> dict[str, Any]:
        """The plan.json form; with `folder` (where it is written), the files its problem names relative to it."""
        dt = self.problem.planner.dt
        robot = robot_for(self.problem.scene)
        problem = self.problem.to_dict(folder)
        files = {f"scene.{key}": file_sha256(getattr(self.problem.scene, key)) for key in self.files}
        return {
            "schema": SCHEMA,
            "success": self.success,
            "cost": self.cost(),
            "goal_distance": self.goal_distance,
            "translation_error_m": self.translation_error_m,
            "rotation_error_deg": self.rotation_error_deg,
            "final_pose": self.final_pose.tolist(),
            "start_pose": self.start_pose.tolist(),
            "goal_pose": self.goal_pose.tolist(),
            "pushes": [p.to_dict(dt, robot) for p in self.pushes],
            "seed": self.problem.seed,
            "problem": problem,
            "problem_digest": dict_digest(problem),
            **({"file_sha256": files} if files else {}),
            "robot": robot.describe(),
            "path": self.path,
            "tree": self.tree.to_dict(),
            "stats": self.stats.to_dict(),
        }

    @property
    def files(self) -> list[str]:
        """The scene keys (of `FILE_KEYS`) that name a file in this plan's problem."""
        return [key for key in FILE_KEYS if getattr(self.problem.scene, key) is not None]

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "plan", folder: str | Path = ".") -> Plan:
        """Build from the plan.json form; refuse it if its problem no longer matches its `problem_digest`, or a file
        it names (read relative to `folder`, the plan's) is missing or not the one it was planned with (`file_sha256`).
        """
        if data.get("schema") != SCHEMA:
            raise PushplanError(f"{source} is not a pushplan plan (schema {data.get('schema')!r}, expected {SCHEMA!r})")
        if "problem_digest" not in data:
            raise PushplanError(f"{source} is not a valid plan: it has no 'problem_digest'")
        digest = data["problem_digest"]
        if not isinstance(data.get("problem"), dict) or dict_digest(data["problem"]) != digest:
            raise PushplanError(
                f"{source}: its problem is not the one it was planned for (the problem_digest differs): "
                "plan that problem again instead of editing the plan"
            )
        if isinstance(data.get("problem"), dict):
            data = {**data, "problem": files_resolved(data["problem"], Path(folder))}
            _check_files(data, source)
        try:
            problem = Problem.from_dict(data["problem"], f"{source}: problem").validated()
        except KeyError as err:
            raise PushplanError(f"{source} is not a valid plan: it has no {err.args[0]!r}") from None
        except InvalidSetting as err:
            raise err.named(f"{source}: problem.{file_key(err.key)}") from None
        robot = robot_for(problem.scene)
        pushes = data.get("pushes")
        if not isinstance(pushes, list):
            raise PushplanError(f"{source} is not a valid plan: pushes must be a list of pushes, got {short(pushes)}")
        read, faces = [], [face.name for face in make_object(problem.scene).faces]
        for i, entry in enumerate(pushes):
            try:
                planned = PlannedPush.from_dict(entry, robot)
                if planned.face is not None and planned.face not in faces:
                    raise ValueError(f"resting_face {planned.face!r} is not a face of the object ({', '.join(faces)})")
                read.append(planned)
            except (KeyError, TypeError, ValueError, PushplanError) as err:
                raise PushplanError(f"{source}: push {i + 1} (pushes[{i}]): {_reason(err)}") from None
        if "robot" not in data:
            raise PushplanError(f"{source} is not a valid plan: it has no 'robot'")
        if data["robot"] != robot.describe():
            raise PushplanError(f"{source}: its robot {short(data['robot'])} is not its problem's, {robot.describe()}")
        try:
            _check_summary(data)
            path = [_integer(n, "path") for n in _list(data["path"], "path")]
            return cls(
                problem=problem,
                start_pose=as_pose(data["start_pose"], "start_pose"),
                goal_pose=as_pose(data["goal_pose"], "goal_pose"),
                pushes=read,
                success=_boolean(data["success"], "success"),
                tree=Tree.from_dict(_tree(data["tree"], path)),
                path=path,
                stats=PlanStats.from_dict(_table(data["stats"], "stats")),
                written=_written(data),
            )
        except (KeyError, TypeError, ValueError, PushplanError) as err:
            raise PushplanError(f"{source} is not a valid plan: {_reason(err)}") from None

    def save(self, path: str | Path) -> None:
        """Write plan.json atomically (a reader never sees a half-written file), its mesh file copied beside it.

        The plan names its files relative to its folder, so that the folder can be moved, sent or committed whole.
        """
        path = Path(path)
        problem = bundled(self.problem, path.parent)
        write_json_atomic(path, dataclasses.replace(self, problem=problem).to_dict(path.parent))

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        path = Path(path)
        try:
            data = json.loads(path.read_text(), parse_constant=_not_a_json_number)
        except FileNotFoundError:
            raise PushplanError(f"plan file not found: {path}") from None
        except (OSError, UnicodeDecodeError) as err:
            raise PushplanError(f"cannot read plan file {path}: {err}") from None
        except ValueError as err:  # json.JSONDecodeError among them
            if path.suffix.lower() == ".toml":
                raise PushplanError(
                    f"{path} is a problem file, not a plan: plan it first (pushplan plan --problem {path})"
                ) from None
            raise PushplanError(f"{path} is not a plan file (not JSON: {err})") from None
        if not isinstance(data, dict):
            raise PushplanError(f"{path} is not a pushplan plan")
        return cls.from_dict(data, str(path), path.parent)


def _written(data: dict[str, Any]) -> Outcome:
    """What plan.json says the plan ends in: its `final_pose`, `success` and `goal_distance`."""
    distance = data["goal_distance"]
    if not (isinstance(distance, (int, float)) and not isinstance(distance, bool) and math.isfinite(distance)):
        raise ValueError(f"goal_distance must be a finite number, got {short(distance)}")
    return Outcome(as_pose(data["final_pose"], "final_pose"), _boolean(data["success"], "success"), float(distance))


def cost_of(pushes: list[PlannedPush], problem: Problem) -> dict[str, Any]:
    """What `pushes` cost to execute: `pushes`; `finger_path_m`, the distance the finger travels along its
    lines while pushing (control periods x dt x speed, summed); with an arm `arm_motion_s`, the duration of
    every push's approach, push and retreat trajectories, summed [s] (None without an arm); where the pusher
    travels in the plane between pushes (the planar model), `travel_m`, the length of its ways [m]."""
    dt, robot = problem.planner.dt, robot_for(problem.scene)
    times = [robot.motion_time(p.push.motion, p.periods) for p in pushes]
    travels = [p.travel for p in pushes if p.travel is not None]
    return {
        "pushes": len(pushes),
        "finger_path_m": sum(p.periods * dt * p.push.speed for p in pushes),
        "arm_motion_s": None if None in times else sum(times),
        **(
            {"travel_m": sum(float(np.sum(np.linalg.norm(np.diff(w, axis=0), axis=1))) for w in travels)}
            if travels
            else {}
        ),
    }


def obstacle_prediction(world: World, state: np.ndarray) -> np.ndarray | None:
    """What a planned push records of the movable obstacles at the settled `state`: their poses, or None if none."""
    return world.obstacle_poses(state) if world.movable else None
