"""`pushplan plan`: its settings are the problem's own dataclasses (`--scene.*`, `--planner.*`: every key of a
problem file is a flag), with the problem file's values (if any) as their defaults, so a flag overrides only what
the user gave."""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import tyro
from tyro.constructors import ConstructorRegistry, StructTypeInfo

from pushplan.cli.common import console, naming, output_folder, pool_size, validated
from pushplan.cli.flags import REGISTRY, parse, stepping_aside
from pushplan.config.files import files_resolved, problem_path, read_problem_file
from pushplan.config.model import ModelConfig
from pushplan.config.planner import PlannerConfig
from pushplan.config.problem import Problem, parse_placement
from pushplan.config.scene import SceneConfig
from pushplan.errors import PushplanError
from pushplan.geometry.poses import Symmetry
from pushplan.planning.base import StopReason
from pushplan.planning.registry import DEFAULT_PLANNERS, PLANNERS, PlannerName

SHORT_FLAGS = {
    "--pushes": "planner.pushes",
    "--time-limit": "planner.time_limit",
    "--max-nodes": "planner.max_nodes",
    "--robust": "planner.robust",
    "--robot": "scene.robot",
}
"""Flags `plan` has had from the start, each a short form of one problem setting."""


@dataclasses.dataclass(frozen=True)
class PlanCommand:
    """Plan pushes from start to goal and write OUT/plan.json.

    With no options: the paper's flip problem (polyflap on flange a, goal 28 cm away on flange b),
    pushed by the Katana arm. With --problem FILE: that problem (its robot: finger unless it says
    otherwise); every flag given overrides the file's value, every flag left out keeps it (the
    defaults shown are the file's). Short forms: --pushes, --time-limit, --max-nodes and --robust
    of --planner.*, --robot of --scene.robot.
    Exit 0 when the goal is reached, 1 when the budget ran out (the best plan is still written), 2: bad input.
    """

    problem: Annotated[Path | None, tyro.conf.arg(help_behavior_hint="(default: the paper's flip problem)")] = None
    """TOML problem file, or the name of one shipped with pushplan: default, box, cylinder, clutter, mjcf_panda,
    pusht."""
    start: Annotated[
        str | None, tyro.conf.arg(metavar="X,Y,YAW_DEG[,FACE]", help_behavior_hint="(default: the problem's)")
    ] = None
    """Start: centre of mass at X, Y [m], turned YAW_DEG, resting on FACE (left out: the object's first stable face)."""
    goal: Annotated[
        str | None, tyro.conf.arg(metavar="X,Y,YAW_DEG[,FACE]", help_behavior_hint="(default: the problem's)")
    ] = None
    """Goal, as for start."""
    symmetry: Annotated[Symmetry | None, tyro.conf.arg(help_behavior_hint="(default: the problem's)")] = None
    """Which turns of the object at the goal count as the same pose: none, axis (its spin about its own z
    axis), yaw (a turn about the vertical), box (half-turns about its axes); the problem's own if left out
    (a cylinder: axis; the others: none)."""
    out: Path = Path("pushplan-out")
    """Output folder for plan.json."""
    workers: int = 0
    """Workers simulating candidate pushes (this process and worker processes); 0: all cores.
    The plan does not depend on it."""
    planner: Annotated[
        PlannerName | None, tyro.conf.arg(help_behavior_hint="(default: two-level; planar for a planar problem)")
    ] = None
    """Which planner: the two-level RRT, its plan then shortened (`two-level-paper`: the paper's as published), a
    baseline (see `pushplan bench`), or `planar` (the planar model's, for a problem with [model] kind = planar)."""
    seed: int = 0
    """Seed of every random draw."""
    view: bool = False
    """Watch the tree grow in the browser (http://127.0.0.1:8080; pip install 'pushplan[view]'), then look around the
    plan there until Ctrl-C."""
    scene: SceneConfig = dataclasses.field(default_factory=lambda: SceneConfig(robot="katana"))
    settings: Annotated[PlannerConfig, tyro.conf.arg(name="planner")] = dataclasses.field(default_factory=PlannerConfig)

    @classmethod
    def run(cls, args: list[str], heard: list[int] | None = None) -> int:
        """`pushplan plan ARGS`: the flags read with the problem file's values (if any) as their defaults, then
        planning.

        `heard`: the Ctrl-Cs noted so far (`pushplan.__main__`), which keep being noted until planning starts.
        """
        defaults, tables = cls.defaults(args)
        with warnings.catch_warnings():  # a file's value of the wrong type: named by the validation below, in one line
            warnings.filterwarnings("ignore", module=r"tyro\.")
            command = parse(cls, args, "pushplan plan", default=defaults)
        flags = _typed_flags(args)
        prob = validated(command.problem_of(tables), flags, command.problem)
        command = dataclasses.replace(command, planner=command.planner or DEFAULT_PLANNERS[prob.model.kind])
        workers = pool_size(command.workers)
        if command.view and not PLANNERS[command.planner].reports_progress:
            raise PushplanError(
                f"--view cannot watch the {command.planner} planner; view its plan with `pushplan view`"
            )
        # Some settings are found bad only once the model is built (an obstacle over the start): named the same way.
        with output_folder(command.out) as out, naming(flags, command.problem):
            return _plan(command, prob, workers, out / "plan.json", heard)

    @classmethod
    def defaults(cls, args: list[str]) -> tuple[PlanCommand, dict[str, Any]]:
        """The defaults for these arguments: the problem file's values if `--problem` is among them; its tables."""
        path = _flag_value(args, "--problem")
        if path is None:
            return cls(), {}
        path = problem_path(path)
        data = read_problem_file(path)
        # Checked once the flags are in (`plan`): a flag may mend what the file has wrong, e.g. its robot_file.
        prob = Problem.from_dict(files_resolved(data, path.parent), str(path))
        return cls(problem=path, seed=prob.seed, scene=prob.scene, settings=prob.planner), data

    def problem_of(self, tables: dict[str, Any]) -> Problem:
        """The problem these settings make; a start or goal neither given nor in the file is the object's default."""
        start = parse_placement(self.start, "start") if self.start is not None else None
        goal = parse_placement(self.goal, "goal") if self.goal is not None else None
        if self.problem is not None:
            loaded = Problem.from_dict(tables, str(self.problem))
            start = start or (loaded.start if "start" in tables else None)
            goal = goal or (loaded.goal if "goal" in tables else None)
        model = loaded.model if self.problem is not None else ModelConfig()
        problem = Problem(scene=self.scene, start=start, goal=goal, planner=self.settings, seed=self.seed, model=model)
        if self.symmetry is None:
            return problem
        return dataclasses.replace(problem, goal=dataclasses.replace(problem.goal, symmetry=self.symmetry))


def _plan(command: PlanCommand, prob: Problem, workers: int | None, target: Path, heard: list[int] | None) -> int:
    """Plan `prob` with `command`'s planner on `workers`, write `target`; with --view, then serve the plan.

    Ctrl-C (or one in `heard`, before) stops planning at its next poll: the plan so far is written, the summary
    says "interrupted", exit 130.
    """
    from pushplan.planning.base import Progress, TerminationCondition
    from pushplan.planning.registry import plan_with

    termination = TerminationCondition.of(prob.planner)
    with console.status(f"planning with {command.planner} ...") as status, _interrupting(termination, heard):

        def show(p: Progress) -> None:
            status.update(f"{p.news()}, {p.elapsed_s:.0f} s")

        watch = None
        if command.view:
            from pushplan.viewer import LiveView

            watch = LiveView(prob)
        progress = show if watch is None else lambda p: (show(p), watch.progress(p))
        result = plan_with(command.planner, prob, workers=workers, progress=progress, termination=termination)
    code = _report_plan(result, target)
    if termination.interrupted:
        if watch is not None:
            watch.close()  # no second Ctrl-C to leave the viewer
        return 130
    if watch is not None:
        watch.serve(result)
    return code


@contextlib.contextmanager
def _interrupting(termination: Any, heard: list[int] | None) -> Iterator[None]:
    """Ctrl-C interrupts `termination` (the planner stops at its next poll) instead of raising, while inside;
    after, it raises again (where `heard` was being noted: as Python's own handler does)."""
    if heard:
        termination.interrupt()
    try:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: termination.interrupt())
    except ValueError:  # not the main thread: Ctrl-C is not ours to hear
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler if heard is not None else previous)


def _report_plan(result: Any, target: Path) -> int:
    """Write the plan to `target` and say in one line what it reached; the exit code (0: the goal, else 1)."""
    result.save(target)
    s, cfg = result.stats, result.problem.planner
    distance = f"{result.translation_error_m * 100:.2f} cm and {result.rotation_error_deg:.2f} deg from it"
    if cfg.goal_coverage is not None:
        distance += f", goal {cfg.goal_coverage:.0%} covered or more"
    if result.success:
        word = f"reached the goal: {distance}"
    else:
        word = (
            f"did not reach the goal ({s.stop_reason}): {distance}, tolerance "
            f"{cfg.goal_tolerance_m * 100:g} cm and {cfg.goal_tolerance_deg:g} deg"
        )
    cost = result.cost()
    motion = f", arm motion {cost['arm_motion_s']:.1f} s" if cost["arm_motion_s"] is not None else ""
    first = s.first_solution_s
    timing = f"{s.wall_time_s:.1f} s" if first is None else f"first solution {first:.1f} s, {s.wall_time_s:.1f} s"
    if s.stop_reason == StopReason.INTERRUPTED:
        word = f"interrupted: {word}" if result.success else word
    print(
        f"{word} (rho {result.goal_distance:.4f}); {len(result.pushes)} pushes (finger path "
        f"{cost['finger_path_m']:.2f} m{motion}), {s.nodes} nodes, {s.iterations} iterations, {timing}; "
        f"wrote {target}"
    )
    return 0 if result.success else 1


def _flag_value(args: list[str], flag: str) -> str | None:
    """The value given to `flag` in `args` (`--flag VALUE` or `--flag=VALUE`), the last one if several; None if none."""
    value = None
    for i, token in enumerate(args):
        if token == flag and i + 1 < len(args):
            value = args[i + 1]
        elif token.startswith(flag + "="):
            value = token[len(flag) + 1 :]
    return value


def _typed_flags(args: list[str]) -> dict[str, str]:
    """Settings given as flags in `args`: setting (`planner.time_limit`) -> flag as typed (`--time-limit`)."""
    flags = {}
    for token in args:
        if token.startswith("--"):
            flag = token.split("=", 1)[0]
            flags[SHORT_FLAGS.get(flag, flag[2:].replace("-", "_"))] = flag
    return flags


_SHORT_FORMS = {tuple(key.split(".")): flag for flag, key in SHORT_FLAGS.items()}
_CONFIGS = {PlannerConfig: "planner", SceneConfig: "scene"}


@REGISTRY.struct_rule
@stepping_aside
def _short_flags(info: StructTypeInfo) -> Any:
    """The problem's configs as tyro would make them, with `plan`'s short flags as aliases of their settings."""
    if info.type not in _CONFIGS:
        return None
    spec = ConstructorRegistry.get_struct_spec(info)  # tyro's own rule (this one steps aside)
    table = _CONFIGS[info.type]

    def aliased(field: Any) -> Any:
        flag = _SHORT_FORMS.get((table, field.name))
        if flag is None:
            return field
        return dataclasses.replace(field, type=Annotated[field.type, tyro.conf.arg(aliases=(flag,))])

    return dataclasses.replace(spec, fields=tuple(aliased(f) for f in spec.fields))
