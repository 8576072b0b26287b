"""The `pushplan` command: plan, replay and simulate (tyro over plain functions)."""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Annotated, Literal, TypeVar

import numpy as np
import tyro
from rich import progress as rich_progress
from rich.console import Console

from pushplan import pushes as push_ops
from pushplan.baselines import PLANNERS, PlannerName, plan_with
from pushplan.bench import DEFAULT_SUITE, BenchConfig
from pushplan.errors import PushplanError
from pushplan.execution import ExecutionConfig
from pushplan.experiments import Executor, ExperimentConfig, failed
from pushplan.plan import Plan, replay, write_json_atomic
from pushplan.poses import rotation_error_deg, translation_error
from pushplan.problem import Placement, PlannerConfig, Problem, SceneConfig, parse_placement
from pushplan.rrt import Progress, TwoLevelRRT, default_workers
from pushplan.viz.render import CameraConfig
from pushplan.world import World

console = Console(stderr=True)
T = TypeVar("T")
DEFAULT_CAMERA = CameraConfig()


def plan(
    problem: Path | None = None,
    robot: Literal["finger", "katana"] | None = None,
    pushes: int | None = None,
    seed: int | None = None,
    time_limit: float | None = None,
    max_nodes: int | None = None,
    start: Annotated[str | None, tyro.conf.arg(metavar="X,Y,YAW_DEG[,FACE]")] = None,
    goal: Annotated[str | None, tyro.conf.arg(metavar="X,Y,YAW_DEG[,FACE]")] = None,
    out: Path = Path("pushplan-out"),
    workers: int = 0,
    robust: int | None = None,
    planner: PlannerName = "two-level",
) -> int:
    """Plan pushes from start to goal and write OUT/plan.json.

    With no options: the paper's flip problem (polyflap on flange a, goal 28 cm away on flange b),
    pushed by the Katana arm.
    Exit 0 when the goal is reached, 1 when the budget ran out (the best plan is still written).

    Args:
        problem: TOML problem file (see examples/); options below override it.
        robot: The pusher: the Katana arm (the default without a problem file), or the free-flying finger.
        pushes: N, random pushes tried per local-planner iteration.
        seed: Seed of every random draw.
        time_limit: Wall-clock budget [s].
        max_nodes: Most nodes in the RRT.
        start: Start placement: centre of mass at X, Y [m], turned YAW_DEG, resting on FACE.
        goal: Goal placement, as for start.
        out: Output folder for plan.json.
        workers: Workers simulating candidate pushes (this process and worker processes); 0: all cores.
            The plan does not depend on it.
        robust: K: score every candidate push also on K perturbed copies of the model (planner.robust_* ranges).
        planner: Which planner: the paper's two-level RRT, or a baseline (see `pushplan bench`).
    """
    prob = Problem.load(problem) if problem is not None else Problem()
    if robot is None and problem is None:
        robot = "katana"
    scene_changes = {"robot": robot} if robot is not None else {}
    planner_changes = {
        k: v
        for k, v in (("pushes", pushes), ("time_limit", time_limit), ("max_nodes", max_nodes), ("robust", robust))
        if v is not None
    }
    prob = dataclasses.replace(
        prob,
        scene=dataclasses.replace(prob.scene, **scene_changes),
        planner=dataclasses.replace(prob.planner, **planner_changes),
        start=parse_placement(start, "start") if start is not None else prob.start,
        goal=parse_placement(goal, "goal") if goal is not None else prob.goal,
        seed=seed if seed is not None else prob.seed,
    ).validated()
    if workers < 0:
        raise PushplanError(f"--workers must be 0 (all cores) or more, got {workers}")
    target = _writable(out) / "plan.json"
    if planner != "two-level":
        with console.status(f"planning with {planner} ..."):
            result = plan_with(planner, prob, workers=workers or None)
        return _report_plan(result, target)

    with console.status("planning ...") as status:

        def show(p: Progress) -> None:
            status.update(
                f"planning: {p.nodes} nodes, best {p.best_translation_m * 100:.1f} cm / "
                f"{p.best_rotation_deg:.1f} deg from the goal (rho {p.best_rho:.3f}), {p.elapsed_s:.0f} s"
            )

        result = TwoLevelRRT(prob, progress=show, workers=workers or None).plan()
    return _report_plan(result, target)


def _report_plan(result: Plan, target: Path) -> int:
    result.save(target)
    s = result.stats
    word = "reached the goal" if result.success else f"did not reach the goal ({s['stop_reason']})"
    print(
        f"{word}: {result.translation_error_m * 100:.2f} cm and {result.rotation_error_deg:.2f} deg from it "
        f"(rho {result.goal_distance:.4f}); {len(result.pushes)} pushes, {s['nodes']} nodes, "
        f"{s['iterations']} iterations, {s['wall_time_s']:.1f} s; wrote {target}"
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
) -> int:
    """Re-execute a plan open loop on a fresh simulator and compare with its final pose.

    Exit 0 when the replay ends within 1e-6 m and 1e-4 deg of the plan's final_pose, 1 otherwise.

    Args:
        plan: A plan.json written by `pushplan plan`.
        video: Also write the replay as a video (e.g. out.mp4), with the goal as a green phantom.
        frames: Also write PNG key frames here: the start, the end of every push, the final pose.
        fps: Video frame rate (real time).
        width: Frame width [pixels].
        height: Frame height [pixels].
        camera: Where the fixed camera looks from.
    """
    loaded = Plan.load(plan)
    if video is not None or frames is not None:
        from pushplan.viz.render import render_plan

        if video is not None and video.suffix.lower() not in (".mp4", ".mkv", ".avi", ".mov", ".gif"):
            raise PushplanError(f"--video must end in .mp4, .mkv, .avi, .mov or .gif, got {video}")
        with rich_progress.Progress(console=console, transient=True) as bar:
            task = bar.add_task("rendering", total=len(loaded.pushes))
            written = render_plan(
                loaded, video, frames, width, height, fps, camera, lambda done, _: bar.update(task, completed=done)
            )
        console.print(f"wrote {len(written)} files" + (f" (video {video})" if video is not None else ""))
    result = replay(loaded)
    print(
        json.dumps(
            {
                "final_pose": result.final_pose.tolist(),
                "planned_final_pose": loaded.final_pose.tolist(),
                "translation_diff_m": result.translation_diff_m,
                "rotation_diff_deg": result.rotation_diff_deg,
                **({"obstacle_diff_m": result.obstacle_diff_m} if len(result.obstacle_poses) else {}),
                "agrees": result.agrees,
            }
        )
    )
    return 0 if result.agrees else 1


def simulate(
    push: Annotated[str, tyro.conf.arg(metavar="X0,Y0,Z0:X1,Y1,Z1")],
    object: Literal["polyflap", "box", "cylinder"] = "polyflap",
    size: Annotated[str | None, tyro.conf.arg(metavar="SX,SY,SZ")] = None,
    friction: float = SceneConfig.friction,
    face: str | None = None,
    speed: float = PlannerConfig.push_speed,
    problem: Path | None = None,
) -> int:
    """Simulate one straight finger push on an object at rest at the origin, and print the outcome as JSON.

    With --problem, the object is the problem's, at rest at its start among its obstacles
    (--object, --size, --friction and --face do not apply).

    Args:
        push: The finger centre's line, from X0,Y0,Z0 to X1,Y1,Z1 (world frame, metres; table top at z = 0).
        object: The object, at rest with its centre above x = y = 0, yaw 0.
        size: Full extents [m] (polyflap: flange length, width, thickness; cylinder: diameter, diameter, height).
        friction: Object-table friction coefficient.
        face: The face it rests on (default: the object's first).
        speed: Finger speed [m/s].
        problem: A TOML problem file: its scene (obstacles too) and start placement, pushed by the finger.
    """
    if problem is not None:
        loaded = Problem.load(problem)
        scene = dataclasses.replace(loaded.scene, robot="finger")
        prob = dataclasses.replace(loaded, scene=scene, planner=dataclasses.replace(loaded.planner, push_speed=speed))
    else:
        scene = SceneConfig(
            object=object, size=tuple(_numbers(size, 3, "--size").tolist()) if size else None, friction=friction
        )
        at = Placement(0.0, 0.0, 0.0, face)
        prob = dataclasses.replace(Problem(), scene=scene, start=at, goal=at)
        prob = dataclasses.replace(prob, planner=dataclasses.replace(PlannerConfig(), push_speed=speed))
    prob.validated()
    cfg = prob.planner
    ends = push.split(":")
    if len(ends) != 2:
        raise PushplanError(f"--push must be X0,Y0,Z0:X1,Y1,Z1, got {push!r}")
    line = push_ops.Push(_numbers(ends[0], 3, "--push start"), _numbers(ends[1], 3, "--push end"), speed)
    if line.length < 1e-6:
        raise PushplanError("--push start and end are the same point")
    if min(line.start[2], line.end[2]) < push_ops.TABLE_CLEARANCE:
        raise PushplanError(f"--push must keep the finger centre at least {push_ops.TABLE_CLEARANCE} m above the table")
    world = World(scene)
    before = world.place_at_rest(prob.start, cfg.settle_time)
    if not push_ops.begin(world, line):
        raise PushplanError("--push starts with the finger inside the object or an obstacle")
    rested = push_ops.execute(world, line, line.periods(cfg.dt), cfg.dt, cfg.settle_time)
    after = world.object_pose()
    print(
        json.dumps(
            {
                "pose": after.tolist(),
                "translation_m": float(translation_error(after, before)),
                "rotation_deg": float(rotation_error_deg(after, before)),
                "resting_face": world.resting_face(),
                "at_rest": rested,
                **({"obstacle_poses": world.obstacle_poses().tolist()} if world.movable else {}),
            }
        )
    )
    return 0


def experiment(
    out: Path,
    pushes: tuple[int, ...] = ExperimentConfig.pushes,
    trials: int = ExperimentConfig.trials,
    time_limit: float = ExperimentConfig.time_limit,
    workers: int = 0,
    preset: Literal["paper", "random"] = ExperimentConfig.preset,
    robot: Literal["finger", "katana"] = ExperimentConfig.robot,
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
    from pushplan.experiments import run_experiment
    from pushplan.viz.plots import make_plots, success_table, table_markdown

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
    """
    from pushplan.bench import run_bench, summary, table_markdown

    if workers < 0:
        raise PushplanError(f"--workers must be 0 (all cores) or more, got {workers}")
    names = tuple(p.strip() for p in planners.split(",") if p.strip())
    cfg = BenchConfig(names, suite, repeats, time_limit).validated()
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
    from pushplan.viz.plots import make_plots

    print(f"wrote {make_plots(folder)}")
    return 0


def execute(
    plan: Annotated[Path, tyro.conf.Positional],
    perturb: Annotated[str, tyro.conf.arg(metavar="friction=F,mass=M,com=C,pose=P")] = "",
    trials: int = ExecutionConfig.trials,
    seed: int = ExecutionConfig.seed,
    closed_loop: bool = False,
    replan_time: float = ExecutionConfig.replan_time,
    workers: int = 0,
) -> int:
    """Execute a plan on perturbed "real" worlds and report how often it still reaches the goal.

    Writes execution.json beside the plan. Exit 0 when every trial reached the goal, 1 otherwise.

    Args:
        plan: A plan.json written by `pushplan plan`.
        perturb: Ranges: friction and mass scaled by factors within 1 +- F and 1 +- M, centre of mass
            moved up to C [m], start moved up to P [m] and turned up to P [rad]. Empty: the model itself.
        trials: How many perturbed worlds.
        seed: Seed of the perturbations.
        closed_loop: Observe the object before and after every push; push it where it is, replan when it drifted.
        replan_time: Budget of one replanning [s].
        workers: Workers simulating candidate pushes when replanning; 0: all cores.
    """
    from pushplan.execution import execute_plan
    from pushplan.perturbation import Perturbation

    loaded = Plan.load(plan)
    perturbation = Perturbation.parse(perturb)
    if workers < 0:
        raise PushplanError(f"--workers must be 0 (all cores) or more, got {workers}")
    if not (isinstance(seed, int) and seed >= 0):
        raise PushplanError(f"--seed must be a non-negative integer, got {seed}")
    if not (replan_time > 0 and replan_time < 1e6):
        raise PushplanError(f"--replan-time must be a positive number of seconds, got {replan_time}")
    cfg = ExecutionConfig(trials, seed, closed_loop, replan_time=replan_time, workers=workers or default_workers())
    target = _writable(plan.parent) / "execution.json"
    with console.status(f"executing on {trials} perturbed worlds ..."):
        report = execute_plan(loaded, perturbation, cfg)
    write_json_atomic(target, report)
    t, r = report["translation_error_m"], report["rotation_error_deg"]
    print(
        f"{'closed' if closed_loop else 'open'} loop: {report['success_rate']:.0%} of {trials} reached the goal; "
        f"error median {t['median'] * 100:.1f} cm / {r['median']:.1f} deg, 90th percentile {t['p90'] * 100:.1f} cm / "
        f"{r['p90']:.1f} deg, max {t['max'] * 100:.1f} cm / {r['max']:.1f} deg; {report['repairs']} repairs "
        f"({report['repair_time_s']:.1f} s), {report['replans']} replans ({report['replan_time_s']:.1f} s); "
        f"wrote {target}"
    )
    return 0 if report["success_rate"] == 1.0 else 1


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


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `pushplan` console script."""
    commands = {
        "plan": plan,
        "replay": replay_plan,
        "simulate": simulate,
        "execute": execute,
        "experiment": experiment,
        "bench": bench,
        "plots": plots,
    }
    try:
        return int(tyro.extras.subcommand_cli_from_dict(commands, args=argv, prog="pushplan"))
    except PushplanError as err:
        print(f"pushplan: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pushplan: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
