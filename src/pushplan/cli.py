"""The `pushplan` command: one small function per command, each given to tyro, which makes its flags.

`plan` takes its settings as the problem's own dataclasses (`--scene.*`, `--planner.*`: every key of
a problem file is a flag), with the problem file's values (if any) as their defaults, so a flag
overrides only what the user gave. Every error, tyro's own included, is one `pushplan: error:` line
and exit 2.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import re
import signal
import sys
import types
import typing
import warnings
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import numpy as np
import tyro
from rich import progress as rich_progress
from rich.console import Console
from tyro.constructors import ConstructorRegistry, PrimitiveConstructorSpec, PrimitiveTypeInfo, StructTypeInfo

from pushplan.actions import pushes as push_ops
from pushplan.config.files import file_key, files_resolved, problem_path, read_problem_file, write_json_atomic
from pushplan.config.model import ModelConfig
from pushplan.config.planner import PlannerConfig
from pushplan.config.problem import Placement, Problem, parse_placement
from pushplan.config.scene import SceneConfig
from pushplan.errors import InvalidSetting, PushplanError, did_you_mean
from pushplan.execution.loop import ExecutionConfig
from pushplan.geometry.poses import Symmetry, rotation_error_deg, translation_error
from pushplan.planar.commands import pusht, pusht_sim
from pushplan.planning.base import Progress, TerminationCondition, default_workers
from pushplan.planning.registry import DEFAULT_PLANNERS, PLANNERS, PlannerName, plan_with
from pushplan.render.frames import CameraConfig
from pushplan.result.plan import Plan
from pushplan.result.replay import replay
from pushplan.robots.registry import KEYS as ROBOT_KEYS
from pushplan.robots.registry import RobotName
from pushplan.sim.kinds import make_object
from pushplan.sim.objects import ObjectKind
from pushplan.sim.world import World, resting_face
from pushplan.studies.bench import DEFAULT_SUITE, BenchConfig
from pushplan.studies.experiments import Executor, ExperimentConfig, failed

console = Console(stderr=True)
T = TypeVar("T")
DEFAULT_CAMERA = CameraConfig()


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
    """TOML problem file, or the name of one shipped with pushplan: default, box, cylinder, clutter, mjcf_panda."""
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


SHORT_FLAGS = {
    "--pushes": "planner.pushes",
    "--time-limit": "planner.time_limit",
    "--max-nodes": "planner.max_nodes",
    "--robust": "planner.robust",
    "--robot": "scene.robot",
}
"""Flags `plan` has had from the start, each a short form of one problem setting."""


def plan(args: list[str], heard: list[int] | None = None) -> int:
    """`pushplan plan ARGS`: the flags read with the problem file's values (if any) as their defaults, then planning.

    `heard`: the Ctrl-Cs noted so far (`pushplan.__main__`), which keep being noted until planning starts.
    """
    defaults, tables = PlanCommand.defaults(args)
    with warnings.catch_warnings():  # a file's value of the wrong type: named by the validation below, in one line
        warnings.filterwarnings("ignore", module=r"tyro\.")
        command = tyro.cli(PlanCommand, args=args, prog="pushplan plan", default=defaults, registry=REGISTRY)
    flags = _typed_flags(args)
    prob = _validated(command.problem_of(tables), flags, command.problem)
    if command.workers < 0:
        raise PushplanError(f"--workers must be 0 (all cores) or more, got {command.workers}")
    planner = command.planner or DEFAULT_PLANNERS[prob.model.kind]
    if command.view and not PLANNERS[planner].reports_progress:
        raise PushplanError(f"--view cannot watch the {planner} planner; view its plan with `pushplan view`")
    # Some settings are found bad only once the model is built (an obstacle over the start): named the same way.
    with _output_folder(command.out) as out, _naming(flags, command.problem):
        return _plan(command, prob, out / "plan.json", heard)


def _plan(command: PlanCommand, prob: Problem, target: Path, heard: list[int] | None = None) -> int:
    """Plan `prob` with `command`'s planner and workers, write `target`; with --view, then serve the plan.

    Ctrl-C (or one in `heard`, before) stops planning at its next poll: the plan so far is written, the summary
    says "interrupted", exit 130.
    """
    workers = command.workers or None
    termination = TerminationCondition.of(prob.planner)
    with (
        console.status(f"planning with {command.planner or DEFAULT_PLANNERS[prob.model.kind]} ...") as status,
        _interrupting(termination, heard),
    ):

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
def _interrupting(termination: TerminationCondition, heard: list[int] | None) -> Iterator[None]:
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


def _report_plan(result: Plan, target: Path) -> int:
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
    if s.stop_reason == "interrupted":
        word = f"interrupted: {word}" if result.success else word
    print(
        f"{word} (rho {result.goal_distance:.4f}); {len(result.pushes)} pushes (finger path "
        f"{cost['finger_path_m']:.2f} m{motion}), {s.nodes} nodes, {s.iterations} iterations, {timing}; "
        f"wrote {target}"
    )
    return 0 if result.success else 1


def replay_plan(
    plan: Annotated[Path, tyro.conf.Positional],
    video: Path | None = None,
    frames: Path | None = None,
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    camera: CameraConfig = DEFAULT_CAMERA,
    json_output: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> int:
    """Re-execute a plan open loop on a fresh simulator and compare with its final pose.

    Exit 0 when the replay ends within 1e-6 m and 1e-4 deg of the plan's final_pose, with its success and
    goal_distance (to 1e-6), 1 otherwise.

    Args:
        plan: A plan.json written by `pushplan plan`.
        video: Also write the replay as a video (e.g. out.mp4), with the goal as a green phantom.
        frames: Also write PNG key frames here: the start and the end of every push, each push's line drawn.
        fps: Video frame rate (real time).
        width: Frame width [pixels].
        height: Frame height [pixels].
        camera: Where the fixed camera looks from (default: from this direction, as near as frames the workspace,
            the goal, the object and the arm's links all through the replay).
        json_output: Print the result as one JSON object (full precision) instead of a summary.
    """
    loaded = Plan.load(plan)
    if video is not None or frames is not None:
        _render(loaded, video, frames, width, height, fps, camera)
    result = replay(loaded)
    if json_output:
        print(
            json.dumps(
                {
                    "final_pose": result.final_pose.tolist(),
                    "planned_final_pose": loaded.claimed.final_pose.tolist(),
                    "translation_diff_m": result.translation_diff_m,
                    "rotation_diff_deg": result.rotation_diff_deg,
                    **({"obstacle_diff_m": result.obstacle_diff_m} if len(result.obstacle_poses) else {}),
                    "success": result.success,
                    "goal_distance": result.goal_distance,
                    "agrees": result.agrees,
                    "disagreements": result.disagreements,
                }
            )
        )
    else:
        scene, final = loaded.problem.scene, result.final_pose
        face = resting_face(make_object(scene), final)
        if result.agrees:
            verdict = "agrees with the plan (to 1e-6 m and 1e-4 deg)"
        else:
            verdict = f"does NOT agree with the plan: {'; '.join(result.disagreements)}"
        print(
            f"replayed {len(loaded.pushes)} pushes: the {scene.object} ends {_pose_text(final, face)}, "
            f"{translation_error(final, loaded.goal_pose) * 100:.2f} cm and "
            f"{rotation_error_deg(final, loaded.goal_pose, loaded.problem.symmetry):.2f} deg from the goal; {verdict}"
        )
    return 0 if result.agrees else 1


def _render(loaded: Plan, video: Path | None, frames: Path | None, width: int, height: int, fps: int, camera) -> None:
    """Render `loaded`'s replay to a video and/or key frames, with a progress bar of simulated time."""
    from pushplan.render.frames import render_plan

    if video is not None and video.suffix.lower() not in (".mp4", ".mkv", ".avi", ".mov", ".gif"):
        raise PushplanError(f"--video must end in .mp4, .mkv, .avi, .mov or .gif, got {video}")
    columns = [*rich_progress.Progress.get_default_columns(), rich_progress.TextColumn("{task.fields[push]}")]
    with rich_progress.Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task("rendering", total=None, push="")

        def tick(done: float, total: float, push: int) -> None:
            bar.update(task, completed=done, total=total, push=f"push {push} of {len(loaded.pushes)}")

        fitted = None if camera == DEFAULT_CAMERA else camera  # no --camera.* given: framing the whole replay
        written = render_plan(loaded, video, frames, width, height, fps, fitted, tick)
    console.print(f"wrote {len(written)} files" + (f" (video {video})" if video is not None else ""))


def _pose_text(pose: np.ndarray, face: str | None) -> str:
    """Where an object is, for people: its centre in cm (rounded to 0.1 mm) and the face it rests on."""
    on = f"on face {face}" if face is not None else "on no face"
    return f"at x {pose[0] * 100:.2f} cm, y {pose[1] * 100:.2f} cm, {on}"


SIMULATE_FLAGS = {
    "planner.push_speed": "--speed",
    "scene.friction": "--friction",
    "scene.size": "--size",
    "scene.object": "--object",
    "scene.mesh": "--mesh",
    "scene.scale": "--scale",
    "start.face": "--face",
    "goal.face": "--face",
}
"""The problem settings `simulate` takes, by the flags that set them."""


def view(plan: Annotated[Path, tyro.conf.Positional], port: int = 8080, host: str = "127.0.0.1") -> int:
    """Look around a plan in the browser: the scene in 3D, a timeline over its pushes, the tree (until Ctrl-C).

    Needs the optional extra: pip install 'pushplan[view]'.

    Args:
        plan: A plan.json written by `pushplan plan`.
        port: Port to serve the page on (0: any free port; a busy one: the next free one).
        host: Address to serve on (127.0.0.1: this machine only; from elsewhere, forward the port:
            ssh -L 8080:127.0.0.1:8080 HOST).
    """
    from pushplan.viewer import require_viser, view_plan

    loaded = Plan.load(plan)
    require_viser()
    view_plan(loaded, host, port)
    return 0


def simulate(
    push: Annotated[str, tyro.conf.arg(metavar="X0,Y0,Z0:X1,Y1,Z1")],
    object: Annotated[
        ObjectKind | None, tyro.conf.arg(help_behavior_hint="(default: polyflap; mesh with --mesh)")
    ] = None,
    mesh: Path | None = None,
    scale: Annotated[float | None, tyro.conf.arg(help_behavior_hint="(default: 1)")] = None,
    size: Annotated[str | None, tyro.conf.arg(metavar="SX,SY,SZ", help_behavior_hint="(default: the object's)")] = None,
    friction: float = SceneConfig.friction,
    face: Annotated[str | None, tyro.conf.arg(help_behavior_hint="(default: the object's first stable face)")] = None,
    speed: float = PlannerConfig.push_speed,
    problem: Path | None = None,
    json_output: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> int:
    """Simulate one straight finger push on an object at rest at the origin, and print what it did.

    With --problem, the object is the problem's, at rest at its start among its obstacles
    (--object, --mesh, --scale, --size, --friction and --face do not apply).

    Args:
        push: The finger centre's line, from X0,Y0,Z0 to X1,Y1,Z1 (world frame, metres; table top at z = 0).
        object: The object, at rest with its centre above x = y = 0, yaw 0.
        mesh: A mesh object's OBJ or STL file (object mesh; its mass: density 500 kg/m^3 times its volume).
        scale: The mesh's scale: file units times this are metres.
        size: Full extents [m] (polyflap: flange length, width, thickness; cylinder: diameter, diameter, height).
        friction: Object-table friction coefficient.
        face: The face it rests on.
        speed: Finger speed [m/s].
        problem: A TOML problem file: its scene (obstacles too) and start placement, pushed by the finger.
        json_output: Print the outcome as one JSON object (full precision) instead of a summary.
    """
    if problem is not None:
        loaded = Problem.load(problem)
        arm_keys = {key: None for keys in ROBOT_KEYS.values() for key in keys}  # e.g. mjcf's robot_file
        scene = dataclasses.replace(loaded.scene, robot="finger", **arm_keys)
        prob = dataclasses.replace(loaded, scene=scene, planner=dataclasses.replace(loaded.planner, push_speed=speed))
        prob = prob.validated()
    else:
        scene = SceneConfig(
            object=object or ("mesh" if mesh is not None else "polyflap"),
            size=tuple(_numbers(size, 3, "--size").tolist()) if size else None,
            friction=friction,
            mesh=None if mesh is None else str(mesh),
            scale=scale,
        )
        at_origin = Placement(0.0, 0.0, 0.0, face)
        planner = dataclasses.replace(PlannerConfig(), push_speed=speed)
        prob = _validated(Problem(scene=scene, planner=planner, start=at_origin, goal=at_origin), SIMULATE_FLAGS)
    cfg, object = prob.planner, scene.object
    ends = push.split(":")
    if len(ends) != 2:
        raise PushplanError(f"--push must be X0,Y0,Z0:X1,Y1,Z1, got {push!r}")
    line = push_ops.Push(_numbers(ends[0], 3, "--push start"), _numbers(ends[1], 3, "--push end"), speed)
    if line.length < 1e-6:
        raise PushplanError("--push start and end are the same point")
    if min(line.start[2], line.end[2]) < push_ops.TABLE_CLEARANCE:
        raise PushplanError(f"--push must keep the finger centre at least {push_ops.TABLE_CLEARANCE} m above the table")
    with _naming({}, problem):  # an obstacle over the start is found once the model is built
        world = World(scene)
        before = world.place_at_rest(prob.start, cfg.settle_time, "start")
    if not push_ops.begin(world, line):
        inside = f"the {object} or an obstacle" if scene.obstacles else f"the {object}"
        raise PushplanError(f"--push starts with the finger inside {inside}")
    touches = world.driver.realise(line, np.zeros(push_ops.PUSH_UNIFORMS), cfg.dt) is not None  # it meets the object
    rested = push_ops.execute(world, line, line.periods(cfg.dt), cfg.dt, cfg.settle_time)
    after = world.object_pose()
    moved_m, turned_deg = float(translation_error(after, before)), float(rotation_error_deg(after, before))
    if json_output:
        print(
            json.dumps(
                {
                    "pose": after.tolist(),
                    "translation_m": moved_m,
                    "rotation_deg": turned_deg,
                    "resting_face": world.resting_face(),
                    "at_rest": rested,
                    "touched": touches,
                    **({"obstacle_poses": world.obstacle_poses().tolist()} if world.movable else {}),
                }
            )
        )
    elif not touches:
        where = _pose_text(after, world.resting_face())
        print(f"the push never touched the {object} (its line passes it by): it rests where it was, {where}")
    else:
        print(
            f"the {object} moved {moved_m * 100:.2f} cm and turned {turned_deg:.1f} deg; it ends "
            f"{_pose_text(after, world.resting_face())}, "
            + ("at rest" if rested else "still moving after the settle time")
        )
    return 0


def faces(
    problem: Annotated[str, tyro.conf.arg(metavar="FILE")],
    pictures: Annotated[Path | None, tyro.conf.arg(metavar="FOLDER")] = None,
) -> int:
    """List the faces the problem's object rests on: index, name, the body-frame direction that faces the table.

    Start and goal choose a face by its name, its index or that direction (`face = [0, 0, -1]`).

    Args:
        problem: TOML problem file, or the name of one shipped with pushplan.
        pictures: Also write a picture of the object on each stable face, FOLDER/face_<index>.png.
    """
    prob = Problem.load(problem)
    world = World(prob.scene)
    stable = world.rest
    for i, face in enumerate(world.shape.faces):
        down = ", ".join(f"{v:.3f}" for v in face.normal)
        where = f"centre of mass {stable[face.name][0] * 100:.1f} cm high" if face.name in stable else "not stable"
        print(f"{i}: {face.name:<8} down [{down}]{' (its axis; it lies on its side)' if face.round else ''}: {where}")
    if pictures is not None:
        from pushplan.render.frames import render_faces

        written = render_faces(world, pictures)
        print(f"wrote {len(written)} pictures to {pictures}")
    return 0


def experiment(
    out: Path,
    pushes: tuple[int, ...] = ExperimentConfig.pushes,
    trials: int = ExperimentConfig.trials,
    time_limit: float = ExperimentConfig.time_limit,
    workers: int = 0,
    preset: Literal["paper", "random"] = ExperimentConfig.preset,
    robot: RobotName = ExperimentConfig.robot,
    seed: int = ExperimentConfig.seed,
    max_iterations: int | None = None,
    executor: Literal["local", "ray"] = "local",
    address: str | None = None,
) -> int:
    """The paper's experiment (section III): T trials for every N, then plots and OUT/report.md.

    Each trial is appended to OUT/results.jsonl as it finishes; a rerun skips the trials already there.
    Exit 1 when some trial raised on every attempt (it is recorded as failed; a rerun tries it again).

    Args:
        out: Output folder.
        pushes: The values of N to compare.
        trials: Trials per N.
        time_limit: Planning budget per trial [s].
        workers: Trials planned at once, in worker processes; 0: all cores.
        preset: paper: the 28 cm + 90 degree flip in every trial; random: start and goal drawn per trial.
        robot: The pusher.
        seed: Seed of the experiment; each trial's seed derives from it.
        max_iterations: Also stop each trial after this many RRT iterations.
        executor: local: worker processes on this machine; ray: Ray tasks (pip install 'pushplan[ray]').
        address: With --executor ray, the cluster's address (ray start --head prints it); none: a local Ray instance.
    """
    from pushplan.render.plots import make_plots, success_table, table_markdown
    from pushplan.studies.experiments import run_experiment

    if workers < 0:
        raise PushplanError(f"--workers must be 0 (all cores) or more, got {workers}")
    cfg = ExperimentConfig(tuple(pushes), trials, time_limit, preset, robot, seed, max_iterations).validated()
    runner = Executor(executor, address).validated()
    _writable(out)
    rows = _counting("trials", lambda tick: run_experiment(cfg, out, workers or None, tick, runner))
    broken = _report_failures(rows.values())
    report = make_plots(out)
    print(table_markdown(success_table([r for r in rows.values() if not failed(r)])))
    print(f"wrote {out / 'results.jsonl'} and {report}")
    return 1 if broken else 0


def bench(
    out: Path,
    planners: Annotated[str, tyro.conf.arg(metavar="NAME,...")] = ",".join(PLANNERS),
    suite: Path = DEFAULT_SUITE,
    repeats: int = BenchConfig.repeats,
    time_limit: float = BenchConfig.time_limit,
    workers: int = 0,
    executor: Literal["local", "ray"] = "local",
    address: str | None = None,
    problems: Annotated[
        tuple[str, ...], tyro.conf.arg(metavar="NAME [NAME ...]", help_behavior_hint="(default: all)")
    ] = (),
) -> int:
    """Compare planners on a suite of problems: OUT/table.md, OUT/solved_vs_time.png, OMPL logs in OUT/ompl/.

    Each run is appended to OUT/results.jsonl as it finishes; a rerun skips the runs already there.
    Exit 1 when some run raised on every attempt (it is recorded as failed; a rerun tries it again).
    `ompl_benchmark_statistics OUT/ompl/*.log -d OUT/benchmark.db` makes a Planner Arena database.

    Args:
        out: Output folder.
        planners: Comma-separated planner names.
        suite: Folder of problem files (*.toml).
        repeats: Runs per planner and problem (repeat r plans with the problem's seed + 1000 r).
        time_limit: Budget of every run [s].
        workers: Runs at once, in worker processes (each plans with one worker); 0: all cores.
        executor: local: worker processes on this machine; ray: Ray tasks (pip install 'pushplan[ray]').
        address: With --executor ray, the cluster's address (ray start --head prints it); none: a local Ray instance.
        problems: Only these problems of the suite, by name (file stem, as table.md names them) or pattern ('box-*').
    """
    from pushplan.studies.bench import run_bench, summary, table_markdown

    if workers < 0:
        raise PushplanError(f"--workers must be 0 (all cores) or more, got {workers}")
    names = tuple(p.strip() for p in planners.split(",") if p.strip())
    cfg = BenchConfig(names, suite, repeats, time_limit, tuple(problems)).validated()
    cfg.problems()  # a bad suite is refused before anything is written
    runner = Executor(executor, address).validated()
    _writable(out)
    rows = _counting("runs", lambda tick: run_bench(cfg, out, workers or None, tick, runner))
    broken = _report_failures(rows)
    print(table_markdown(summary(rows, cfg)), end="")
    print(f"wrote {out / 'table.md'}, {out / 'solved_vs_time.png'} and {out / 'ompl'}/")
    return 1 if broken else 0


def plots(folder: Annotated[Path, tyro.conf.Positional]) -> int:
    """Figures 1-4 (PNG and PDF), the success table and report.md for an experiment folder.

    Args:
        folder: An experiment's output folder (with results.jsonl).
    """
    from pushplan.render.plots import make_plots

    print(f"wrote {make_plots(folder)}")
    return 0


def plot2d(
    plan: Annotated[Path, tyro.conf.Positional],
    out: Annotated[Path | None, tyro.conf.arg(help_behavior_hint="(default: PLAN with .png for .json)")] = None,
) -> int:
    """A top-down 2D picture of one plan: the object's outline at the start, after every push and at the end,
    the goal, each push's line as an arrow, obstacles and the workspace (matplotlib).

    Args:
        plan: A plan.json written by `pushplan plan`.
        out: The picture to write (.png, .pdf or .svg).
    """
    from pushplan.render.plots import plot_plan_2d

    loaded = Plan.load(plan)
    target = out if out is not None else plan.with_suffix(".png")
    if target.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise PushplanError(f"--out must end in .png, .pdf or .svg, got {target}")
    _writable(target.parent)
    partial = target.with_name(f".{target.name}.part{target.suffix}")  # whole or not at all
    try:
        plot_plan_2d(loaded, partial)
        partial.replace(target)
    finally:
        partial.unlink(missing_ok=True)
    print(f"wrote {target}")
    return 0


def execute(
    plan: Annotated[Path, tyro.conf.Positional],
    perturb: Annotated[str, tyro.conf.arg(metavar="friction=F,mass=M,com=C,pose=P")] = "",
    trials: Annotated[int | None, tyro.conf.arg(help_behavior_hint="(default: 20; 1 through a robot)")] = None,
    seed: int = ExecutionConfig.seed,
    closed_loop: bool = False,
    replan_time: float = ExecutionConfig.replan_time,
    workers: int = 0,
    out: Annotated[
        Path | None,
        tyro.conf.arg(help_behavior_hint="(default: execution-open.json or execution-closed.json beside the plan)"),
    ] = None,
    robot_address: Annotated[str | None, tyro.conf.arg(metavar="HOST:PORT")] = None,
    robot_timeout: float = ExecutionConfig.robot_timeout,
    record: Path | None = None,
) -> int:
    """Execute a plan on perturbed "real" worlds, or through a robot, and report how often it reaches the goal.

    Exit 0 when every trial reached the goal, 1 otherwise.

    Args:
        plan: A plan.json written by `pushplan plan`.
        perturb: Ranges: friction and mass scaled by factors within 1 +- F and 1 +- M, centre of mass
            moved up to C [m], start moved up to P [m] and turned up to P [rad]. Empty: the model itself.
        trials: How many perturbed worlds (through a robot: how many executions, one after the other).
        seed: Seed of the perturbations.
        closed_loop: Observe the object before and after every push; push it where it is, replan when it drifted.
        replan_time: Budget of one replanning [s].
        workers: Workers simulating candidate pushes when replanning; 0: all cores.
        out: The report (JSON) to write.
        robot_address: Execute through the robot that serves the protocol there (`pushplan robot-sim`, or
            yours; docs/real-table.md): one connection per trial, instead of simulated worlds.
        robot_timeout: The most the robot may take to answer, beyond a push's own duration [s].
        record: Write every push as a JSON line: pose before, push as performed, pose after, times.
    """
    from pushplan.execution.loop import execute_plan, execute_remote
    from pushplan.sim.perturb import Perturbation

    loaded = Plan.load(plan)
    perturbation = Perturbation.parse(perturb)
    if workers < 0:
        raise PushplanError(f"--workers must be 0 (all cores) or more, got {workers}")
    if not (isinstance(seed, int) and seed >= 0):
        raise PushplanError(f"--seed must be a non-negative integer, got {seed}")
    if not (replan_time > 0 and replan_time < 1e6):
        raise PushplanError(f"--replan-time must be a positive number of seconds, got {replan_time}")
    if trials is None:
        trials = ExecutionConfig.trials if robot_address is None else 1
    if not (robot_timeout > 0 and robot_timeout < 1e6):
        raise PushplanError(f"--robot-timeout must be a positive number of seconds, got {robot_timeout}")
    if robot_address is not None and perturb:
        raise PushplanError("--perturb is for simulated worlds, not a robot at --robot-address (robot-sim --perturb)")
    cfg = ExecutionConfig(
        trials,
        seed,
        closed_loop,
        replan_time=replan_time,
        workers=workers or default_workers(),
        robot_timeout=robot_timeout,
    )
    loop = "closed" if closed_loop else "open"
    target = out if out is not None else plan.parent / f"execution-{loop}.json"
    _writable(target.parent)
    if record is not None:
        _writable(record.parent)
    with contextlib.ExitStack() as stack:
        rows = stack.enter_context(record.open("w", encoding="utf-8")) if record is not None else None

        def write(row: dict) -> None:
            if rows is not None:
                rows.write(json.dumps(row) + "\n")
                rows.flush()

        if robot_address is None:
            with console.status(f"executing on {trials} perturbed worlds ..."):
                report = execute_plan(loaded, perturbation, cfg, record=write)
        else:
            with console.status(f"executing through the robot at {robot_address} ..."):
                report = execute_remote(loaded, robot_address, cfg, record=write)
    write_json_atomic(target, report)
    for trial in report["per_trial"]:
        if trial["stopped"] is not None:
            print(f"trial {trial['trial']} stopped after {trial['pushes_executed']} pushes: {trial['stopped']}")
    t, r = report["translation_error_m"], report["rotation_error_deg"]
    line = (
        f"{loop} loop: {report['success_rate']:.0%} of {trials} reached the goal; "
        f"error median {t['median'] * 100:.1f} cm / {r['median']:.1f} deg, 90th percentile {t['p90'] * 100:.1f} cm / "
        f"{r['p90']:.1f} deg, max {t['max'] * 100:.1f} cm / {r['max']:.1f} deg"
    )
    if closed_loop:
        line += (
            f"; {report['repairs']} repairs ({report['repair_time_s']:.1f} s), "
            f"{report['replans']} replans ({report['replan_time_s']:.1f} s)"
        )
    print(f"{line}; wrote {target}")
    if not closed_loop and report["success_rate"] == 0.0:
        print("no trial reached the goal open loop: try --closed-loop, which observes the object and corrects")
    return 0 if report["success_rate"] == 1.0 else 1


def robot_sim(
    plan: Annotated[Path, tyro.conf.Positional],
    port: int = 8765,
    host: str = "127.0.0.1",
    perturb: Annotated[str, tyro.conf.arg(metavar="friction=F,mass=M,com=C,pose=P")] = "",
    seed: int = ExecutionConfig.seed,
    connections: int = 0,
    engine: str = "mujoco",
) -> int:
    """Be a "real table" for `execute --robot-address`: serve the robot protocol over a perturbed simulated world.

    Each connection is a fresh world, drawn as `execute` draws trial T's (T: the
    client's hello, `execute`'s trial), with the same --perturb and --seed.

    Args:
        plan: A plan.json (its problem: the scene and the start), or a problem file (.toml).
        port: The TCP port to listen on (0: any free one; the line printed says which).
        host: The address to listen on.
        perturb: Ranges, as `execute --perturb`.
        seed: Seed of the perturbations, as `execute --seed`.
        connections: Serve this many connections, then stop; 0: until interrupted.
        engine: The world's physics: mujoco (the planner's model) or pybullet (the same scene in PyBullet,
            `pip install 'pushplan[pybullet]'`; an arm's push is its tip's line; docs/pybullet.md).
    """
    from pushplan.execution.protocol import serve_command
    from pushplan.execution.tables import table_for
    from pushplan.robots.registry import robot_for
    from pushplan.sim.perturb import Perturbation, factors_text, world_name

    problem = Problem.load(plan) if plan.suffix == ".toml" else Plan.load(plan).problem
    perturbation = Perturbation.parse(perturb)
    if not (isinstance(seed, int) and seed >= 0):
        raise PushplanError(f"--seed must be a non-negative integer, got {seed}")
    table = table_for(engine)
    kind = robot_for(problem.scene)
    served = iter(range(1 << 62))

    def session(hello: dict) -> tuple[Any, Any, dict]:
        trial = hello.get("trial", next(served))
        if not (isinstance(trial, int) and trial >= 0):
            raise PushplanError(f"a hello's trial must be a non-negative integer, got {trial!r}")
        robot, factors = table(problem, perturbation, seed, trial)
        # Another engine's world is never the model's, whatever its parameters: calibration keeps them apart.
        name = world_name(perturbation, seed, trial)
        name = name if engine == "mujoco" else f"{engine}, {name}"
        print(f"robot-sim: trial {trial}, {name}: {factors_text(factors)}", flush=True)
        return (
            robot,
            kind,
            {
                "robot": problem.scene.robot,
                "trial": trial,
                "world": name,
                "factors": factors,
            },
        )

    serve_command(session, name="robot-sim", host=host, port=port, connections=connections)
    return 0


def calibrate(
    records: Annotated[Path, tyro.conf.Positional],
    problem: Path,
    out: Path,
    max_evaluations: int = 300,
    trial: Annotated[int | None, tyro.conf.arg(help_behavior_hint="(default: every push recorded)")] = None,
) -> int:
    """Fit the scene's friction, mass, centre of mass and support to recorded pushes; write the problem with them.

    Pushes recorded in different worlds (execute --trials K on perturbed worlds, or against robot-sim --perturb,
    each trial a world of its own) are refused: fit one world with --trial.

    Args:
        records: Pushes recorded by `execute --record` (JSON lines).
        problem: The problem they were executed on: a plan.json, or a problem file (.toml).
        out: The calibrated problem file (.toml) to write.
        max_evaluations: Most simulations of the whole record the optimiser (Nelder-Mead) may run.
        trial: Fit only the pushes of this execution (execute's trial, as the records' `trial` names it).
    """
    from pushplan.execution.calibrate import calibrate as fit
    from pushplan.execution.calibrate import fitted_scene, read_records

    loaded = Problem.load(problem) if problem.suffix == ".toml" else Plan.load(problem).problem
    if max_evaluations < 1:
        raise PushplanError(f"--max-evaluations must be a positive integer, got {max_evaluations}")
    if out.suffix != ".toml":
        raise PushplanError(f"--out must be a .toml problem file, got {out}")
    _writable(out.parent)
    if trial is not None and trial < 0:
        raise PushplanError(f"--trial must be a non-negative integer, got {trial}")
    pushes, untouched = read_records(records, loaded, trial)
    if untouched:
        print(f"not fitted: rows {', '.join(map(str, untouched))} of {records} never moved the object")
    with console.status(f"fitting {len(pushes)} pushes ..."):
        fitted = fit(loaded, pushes, max_evaluations=max_evaluations)
    b, a = fitted["before"], fitted["after"]
    print(
        f"outcome error per push, median: {b['median_cm']:.2f} cm / {b['median_deg']:.2f} deg on the model, "
        f"{a['median_cm']:.2f} cm / {a['median_deg']:.2f} deg calibrated ({fitted['evaluations']} simulations)"
    )
    f = fitted["factors"]
    shift, offset = (", ".join(f"{v * 1000:+.1f}" for v in fitted[k]) for k in ("com_shift_m", "com_offset"))
    print(
        f"friction {fitted['friction']:.3f} (x{f['friction']:.3f}), finger friction {fitted['finger_friction']:.3f} "
        f"(x{f['finger_friction']:.3f}), mass {fitted['mass_kg']:.4f} kg (x{f['mass']:.3f}), "
        f"centre of mass shifted ({shift}) mm: com_offset ({offset}) mm"
        + ("" if fitted["support"] is None else f", support {fitted['support']:.2f}")
    )
    scene = fitted_scene(loaded.scene, fitted)
    partial = out.with_name(out.name + ".part")
    dataclasses.replace(loaded, scene=scene).save(partial)
    partial.replace(out)
    print(f"wrote {out}")
    return 0


def _counting(label: str, work: Callable[[Callable[[int, int], None]], T]) -> T:
    """`work(tick)` under a progress bar that `tick(done, total)` moves."""
    with rich_progress.Progress(console=console, transient=True) as bar:
        task = bar.add_task(label, total=None)
        return work(lambda done, total: bar.update(task, completed=done, total=total))


def _report_failures(rows: Iterable[dict]) -> int:
    """Say which trials raised on every attempt; how many did."""
    broken = [row for row in rows if failed(row)]
    for row in broken:
        console.print(f"trial {row['key']} failed {row['attempts']} times: {row['error']}", markup=False)
    return len(broken)


def _numbers(text: str, n: int, name: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise PushplanError(f"{name} must be {n} comma-separated numbers, got {text!r}") from None
    if values.shape != (n,) or not np.all(np.isfinite(values)):
        raise PushplanError(f"{name} must be {n} finite comma-separated numbers, got {text!r}")
    return values


def _writable(folder: Path) -> Path:
    """Create `folder` if needed and check that a file can be written there, before any work."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".pushplan-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise PushplanError(f"cannot write to output folder {folder}: {err.strerror or err}") from None
    return folder


@contextlib.contextmanager
def _output_folder(folder: Path) -> Iterator[Path]:
    """`_writable(folder)` for the command's output; a folder made here is removed again, while still empty, when
    the command fails (bad input found only once the model is built: an obstacle over the start, a busy --view)."""
    made = not folder.exists()
    _writable(folder)
    try:
        yield folder
    except PushplanError:
        if made:
            with contextlib.suppress(OSError):  # not empty: something was written, keep it
                folder.rmdir()
        raise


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


def _validated(problem: Problem, flags: dict[str, str], source: Path | None = None) -> Problem:
    """`problem.validated()`, a bad setting named as the user gave it (`_naming`)."""
    with _naming(flags, source):
        return problem.validated()


@contextlib.contextmanager
def _naming(flags: dict[str, str], source: Path | None = None) -> Iterator[None]:
    """Name a bad setting (an `InvalidSetting` raised inside) as the user gave it: by its flag, else by the problem
    file it came from (`FILE: obstacle[2].size`, `problem.file_key`), else as the API has it.

    A setting of obstacle i (`scene.obstacles[i]...`) is named by its flag `--scene.obstacles.i.KEY`, or, for one
    about the whole obstacle (it overlaps the start, it is off the table), by the flags given for it:
    `--scene.obstacles.2.x: obstacle[2] ...`.
    """
    try:
        yield
    except InvalidSetting as err:
        key = re.sub(r"\[(\d+)\]", r".\1", err.key)  # scene.obstacles[2].size -> scene.obstacles.2.size
        for candidate in (key, key.split(".")[0]):
            if candidate in flags:
                raise err.named(flags[candidate]) from None
        given = [flag for setting, flag in flags.items() if setting.startswith(key + ".")]
        if given and key.startswith("scene.obstacles."):
            raise err.named(f"{', '.join(given)}: {file_key(err.key)}") from None
        if source is not None:
            raise err.named(f"{source}: {file_key(err.key)}") from None
        raise


REGISTRY = ConstructorRegistry()
"""How `pushplan`'s flags read: numbers in tuples with commas, and the short flags of `plan`."""


@REGISTRY.primitive_rule
def _comma_separated(info: PrimitiveTypeInfo) -> PrimitiveConstructorSpec | None:
    """A tuple of numbers (or None) is one comma-separated argument, as every option here: `--scene.size 0.1,0.1,0.2`.

    A tuple of any length also takes its numbers space-separated (`experiment --pushes 4 8 12`).
    """
    kind, optional = info.type, False
    members = typing.get_args(kind)
    if type(None) in members and len(members) == 2:
        kind, optional = next(m for m in members if m is not type(None)), True
    items = typing.get_args(kind)
    if typing.get_origin(kind) is not tuple or not items or items[0] not in (int, float):
        return None
    number, length = items[0], None if items[-1] is Ellipsis else len(items)
    if any(item not in (number, Ellipsis) for item in items):
        return None
    word = number.__name__.upper()

    def parse(tokens: list[str]) -> tuple | None:
        text = ",".join(tokens)
        if optional and text.lower() == "none":
            return None
        try:
            values = tuple(number(v) for v in text.split(",") if v.strip())
        except ValueError:
            values = ()
        if not values or (length is not None and len(values) != length):
            raise ValueError(
                f"must be {length or 'some'} comma-separated {'integers' if number is int else 'numbers'}, got {text!r}"
            )
        return values

    return PrimitiveConstructorSpec(
        nargs=1 if length is not None else "+",
        metavar=",".join([word] * length) if length is not None else f"{word},...",
        instance_from_str=parse,
        is_instance=lambda value: (optional and value is None) or isinstance(value, tuple),
        str_from_instance=lambda value: ["None" if value is None else ",".join(f"{v:g}" for v in value)],
    )


_optional_busy: list[bool] = []


@REGISTRY.primitive_rule
def _optional_metavar(info: PrimitiveTypeInfo) -> PrimitiveConstructorSpec | None:
    """An optional setting (`T | None`) read as tyro reads it (`None` typed gives None), shown in --help as its
    value alone (`--problem PATH`, `--scene.joints STR [STR ...]`): the default says when it may be left out."""
    members = typing.get_args(info.type)
    if _optional_busy or typing.get_origin(info.type) not in (typing.Union, types.UnionType):
        return None
    if type(None) not in members or len(members) != 2:
        return None
    _optional_busy.append(True)
    try:
        spec = ConstructorRegistry.get_primitive_spec(info)  # tyro's own (or ours above; this rule steps aside)
    finally:
        _optional_busy.pop()
    if not isinstance(spec, PrimitiveConstructorSpec):
        return None
    metavar = re.sub(r"^\{None\}\|", "", spec.metavar).replace("{None,", "{")
    metavar = re.sub(r"^\{\[(.*)\]\}$", r"\1", metavar)  # {[STR [STR ...]]}: one name or more
    return dataclasses.replace(spec, metavar=metavar)


_SHORT_FORMS = {
    ("planner", key.split(".")[1]) if key.startswith("planner") else ("scene", key.split(".")[1]): flag
    for flag, key in SHORT_FLAGS.items()
}
_CONFIGS = {PlannerConfig: "planner", SceneConfig: "scene"}
_struct_busy: list[bool] = []


@REGISTRY.struct_rule
def _short_flags(info: StructTypeInfo) -> Any:
    """The problem's configs as tyro would make them, with `plan`'s short flags as aliases of their settings."""
    if info.type not in _CONFIGS or _struct_busy:
        return None
    _struct_busy.append(True)
    try:
        spec = ConstructorRegistry.get_struct_spec(info)  # tyro's own rule (this one steps aside)
    finally:
        _struct_busy.pop()
    table = _CONFIGS[info.type]

    def aliased(field: Any) -> Any:
        flag = _SHORT_FORMS.get((table, field.name))
        if flag is None:
            return field
        return dataclasses.replace(field, type=Annotated[field.type, tyro.conf.arg(aliases=(flag,))])

    return dataclasses.replace(spec, fields=tuple(aliased(f) for f in spec.fields))


@contextlib.contextmanager
def _one_line_errors(args: list[str]) -> Iterator[None]:
    """Turn tyro's own errors (unknown option, bad value ...) into one PushplanError line.

    tyro's hook for them is marked experimental (`tyro._errors`, pinned in pyproject.toml); without it,
    tyro prints its own message box and exits 2.
    """
    try:
        from tyro._errors import on_parse_error
    except ImportError:
        yield
        return
    with on_parse_error(lambda event: _parse_error(event, args)):
        yield


def _parse_error(event: Any, args: list[str]) -> None:
    """Raise the PushplanError that says what tyro's parse `event` is, in the words the user typed."""
    kind, prog = type(event).__name__, getattr(event, "prog", "pushplan")
    try:
        name = _typed_name(getattr(event, "argument", None), args)
        if kind == "UnrecognizedArgs":
            token = event.tokens[0]
            if prog == "pushplan" and not token.startswith("-"):
                guess = did_you_mean(token, COMMANDS) or f"; choose one of {', '.join(COMMANDS)}"
                text = f"unknown command {token!r}{guess}"
            elif token.startswith("-"):
                flag = token.split("=", 1)[0]
                text = f"unknown option {flag}{did_you_mean(flag, _flags_of(prog))}"
            else:
                text = f"unexpected argument {token!r}"
        elif kind == "InvalidChoice":
            text = f"{name} must be one of {', '.join(event.choices)}, got {event.value!r}"
        elif kind == "BadValue":
            text = f"{name} needs a value" if event.reason == "too_few_values" else f"{name} takes no value"
        elif kind == "MissingArgs":
            text = "missing " + ", ".join(_typed_name(a.arg, args) for a in event.missing_arguments)
        elif kind == "MissingSubcommand":
            text = f"choose a command: {', '.join(COMMANDS)}"
        elif kind == "InstantiationFailure":
            text = f"{name} {_value_problem(event.message)}"
        else:
            text = f"the command line is not understood ({kind})"
    except Exception:  # the event's internals are tyro's: never let reading them hide the error
        text = f"the command line is not understood ({kind})"
    raise PushplanError(f"{text} (see {prog} --help)")


def _flags_of(prog: str) -> list[str]:
    """Every flag of command `prog` (`pushplan plan`), for a "did you mean"; none where tyro cannot say."""
    name = prog.removeprefix("pushplan").strip()
    command = PlanCommand if name == "plan" else COMMANDS.get(name)
    if command is None:
        return []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # get_parser is marked deprecated; it is the one way to list the flags
            parser = tyro.extras.get_parser(command, registry=REGISTRY)
    except Exception:  # tyro's internals: a missing suggestion must not hide the error itself
        return []
    return [flag for flag in parser._option_string_actions if flag.startswith("--")]


def _typed_name(argument: Any, args: list[str]) -> str:
    """The flag (or positional name) of a tyro argument, spelled as the user typed it where they did."""
    if argument is None:
        return "an argument"
    name = argument.display_name()
    for alias in argument.field.argconf.aliases or ():
        if any(t == alias or t.startswith(alias + "=") for t in args):
            return alias
    return name if name.startswith("-") else name.upper()


def _value_problem(message: str) -> str:
    """tyro's (Python's) complaint about a value, said plainly."""
    first = message.strip().splitlines()[0]
    for python, plain in (
        ("invalid literal for int() with base 10: ", "an integer"),
        ("could not convert string to float: ", "a number"),
    ):
        if python in first:
            return f"must be {plain}, got {first.split(python, 1)[1]}"
    return first if first.startswith("must") else f"has a bad value: {first}"


COMMANDS: dict[str, Callable[..., int]] = {
    "plan": plan,
    "replay": replay_plan,
    "view": view,
    "simulate": simulate,
    "faces": faces,
    "execute": execute,
    "robot-sim": robot_sim,
    "calibrate": calibrate,
    "experiment": experiment,
    "bench": bench,
    "plots": plots,
    "plot2d": plot2d,
    "pusht": pusht,
    "pusht-sim": pusht_sim,
}
"""Every command: a function whose parameters tyro makes into flags; `plan` reads its own (`PlanCommand`)."""


def main(argv: list[str] | None = None, heard: list[int] | None = None) -> int:
    """Entry point of the `pushplan` console script (through `pushplan.__main__`).

    `heard`: the list a SIGINT handler that only notes Ctrl-C appends to, installed before this module loaded:
    `plan` stops at its first poll and writes the start; any other command exits 130 at once.
    """
    args = sys.argv[1:] if argv is None else list(argv)
    if heard is not None and not (args and args[0] == "plan"):
        signal.signal(signal.SIGINT, signal.default_int_handler)  # the other commands take Ctrl-C as they did
        if heard:
            print("pushplan: interrupted", file=sys.stderr)
            return 130
    try:
        with _one_line_errors(args):
            name, rest = (args[0], args[1:]) if args and args[0] in COMMANDS else (None, args)
            if name is None:  # the overview, `--help`, or an unknown command: tyro says which
                overview = {k: (PlanCommand if k == "plan" else f) for k, f in COMMANDS.items()}
                tyro.extras.subcommand_cli_from_dict(overview, args=args, prog="pushplan", registry=REGISTRY)
                return 2
            if name == "plan":
                return plan(rest, heard)
            return int(tyro.cli(COMMANDS[name], args=rest, prog=f"pushplan {name}", registry=REGISTRY))
    except PushplanError as err:
        print(f"pushplan: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pushplan: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `pushplan plan --help | head`: the reader has gone, nothing is lost
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 141


if __name__ == "__main__":
    sys.exit(main())
