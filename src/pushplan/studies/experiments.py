"""The paper's experiment (section III): trials for several N, in parallel, into a resumable results file.

Every trial is one line of `DIR/results.jsonl`, appended as soon as it finishes, and its
plan is kept in `DIR/plans/KEY.json`. A rerun skips the trials already in the file (a
half-written last line is dropped), so an interrupted experiment resumes where it was.
Each trial is deterministic from its own seed, whichever worker runs it.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from pushplan.config.files import write_json_atomic
from pushplan.config.planner import PlannerConfig
from pushplan.config.problem import Placement, Problem
from pushplan.config.scene import SceneConfig
from pushplan.errors import PushplanError
from pushplan.geometry.poses import rho, rotation_distance
from pushplan.planning.base import StopReason, default_workers
from pushplan.planning.registry import plan_with
from pushplan.robots.registry import RobotName, robot_for
from pushplan.sim.world import rest_configurations

RESULTS = "results.jsonl"
MIN_SEPARATION = 0.10
"""Random start and goal positions are at least this far apart [m]."""
EDGE_MARGIN = 0.05
"""Random positions keep this far inside the workspace [m]."""


@dataclass(frozen=True)
class ExperimentConfig:
    """An experiment: `trials` trials for every N in `pushes`."""

    pushes: tuple[int, ...] = (4, 8, 12)
    """The values of N (random pushes tried per local iteration)."""
    trials: int = 10
    """Trials per N."""
    time_limit: float = 120.0
    """Planning budget per trial [s]."""
    preset: Literal["paper", "random"] = "paper"
    """`paper`: the 28 cm + 90 degree flip for every trial; `random`: start and goal drawn per trial."""
    robot: RobotName = "finger"
    """The pusher."""
    seed: int = 0
    """Seed of the whole experiment; each trial's seed derives from it."""
    max_iterations: int | None = None
    """Also stop each trial after this many RRT iterations (a budget that does not depend on the machine)."""

    def validated(self) -> ExperimentConfig:
        if not self.pushes or any(not isinstance(n, int) or n < 1 for n in self.pushes):
            raise PushplanError(f"--pushes must be positive integers, got {list(self.pushes)}")
        if not isinstance(self.trials, int) or self.trials < 1:
            raise PushplanError(f"--trials must be a positive integer, got {self.trials}")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise PushplanError(f"--seed must be a non-negative integer, got {self.seed}")
        if self.max_iterations is not None and not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise PushplanError(f"--max-iterations must be a positive integer, got {self.max_iterations}")
        trial_problem(self, self.pushes[0], 0).validated()
        return self

    def settings(self) -> dict[str, Any]:
        """What must match for a rerun to resume the same experiment."""
        settings = {"preset": self.preset, "time_limit": self.time_limit, "robot": self.robot, "seed": self.seed}
        return settings if self.max_iterations is None else {**settings, "max_iterations": self.max_iterations}


def trial_key(n: int, trial: int) -> str:
    return f"N{n:02d}-t{trial:03d}"


def trial_problem(cfg: ExperimentConfig, n: int, trial: int) -> Problem:
    """The problem of trial `trial` for N = `n`: the same start and goal for every N."""
    planner = dataclasses.replace(PlannerConfig(), pushes=n, time_limit=cfg.time_limit)
    if cfg.max_iterations is not None:
        planner = dataclasses.replace(planner, max_iterations=cfg.max_iterations)
    scene = dataclasses.replace(SceneConfig(), robot=cfg.robot)
    problem = Problem(scene=scene, planner=planner, seed=(cfg.seed * 1000 + n) * 1000 + trial)
    if cfg.preset == "random":
        start, goal = random_placements(scene, np.random.default_rng([cfg.seed, trial]))
        problem = dataclasses.replace(problem, start=start, goal=goal)
    return problem


def random_placements(scene: SceneConfig, rng: np.random.Generator) -> tuple[Placement, Placement]:
    """A random start and goal at rest on the table, within the robot's reach, at least MIN_SEPARATION apart."""
    faces = list(rest_configurations(scene))
    robot = robot_for(scene)
    x0, x1, y0, y1 = scene.workspace
    low, high = np.array([x0, y0]) + EDGE_MARGIN, np.array([x1, y1]) - EDGE_MARGIN

    def draw() -> Placement:
        while True:  # where the robot reaches (the finger: anywhere, at the first draw)
            x, y = rng.uniform(low, high)
            place = Placement(float(x), float(y), float(rng.uniform(-180.0, 180.0)), faces[rng.integers(len(faces))])
            if robot.reaches(place.x, place.y):
                return place

    start = draw()
    while True:
        goal = draw()
        if np.hypot(goal.x - start.x, goal.y - start.y) >= MIN_SEPARATION:
            return start, goal


def run_trial(key: str, n: int, trial: int, problem: Problem, plans_dir: str) -> dict[str, Any]:
    """Plan one trial (one thread) and return its results line; its plan goes to `plans_dir`."""
    result = plan_with("two-level-paper", problem, workers=1)  # the paper's planner as published: no improvement
    if result.stats.stop_reason == StopReason.INTERRUPTED:
        raise KeyboardInterrupt  # an interrupted trial is no result: a rerun plans it again
    result.save(Path(plans_dir) / f"{key}.json")
    tree = result.tree
    poses = np.array(tree.poses)[result.path]
    goal = result.goal_pose
    trans = np.linalg.norm(poses[:, :3] - goal[:3], axis=1)
    rot = rotation_distance(poses[:, 3:], goal[3:], problem.symmetry)
    rhos = rho(poses, goal, problem.scene.diameter, problem.symmetry)
    path = [
        {
            "node": node,
            "rho": float(q),
            "rotation_error": float(r),
            "rotation_error_deg": float(np.degrees(r * np.pi)),
            "translation_error_m": float(t),
            "time_s": float(tree.times[node]),
        }
        for node, q, r, t in zip(result.path, rhos, rot, trans, strict=True)
    ]
    s = result.stats
    return {
        "key": key,
        "pushes": n,
        "trial": trial,
        "seed": problem.seed,
        "start": dataclasses.asdict(problem.start),
        "goal": dataclasses.asdict(problem.goal),
        "success": result.success,
        "goal_distance": result.goal_distance,
        "translation_error_m": result.translation_error_m,
        "rotation_error_deg": result.rotation_error_deg,
        "plan_pushes": len(result.pushes),
        "wall_time_s": s.wall_time_s,
        "iterations": s.iterations,
        "nodes": s.nodes,
        "sim_steps": s.sim_steps,
        "stop_reason": s.stop_reason,
        "path": path,
    }


def load_results(path: Path) -> dict[str, dict[str, Any]]:
    """The trials in a results file by key; a line that does not parse (a half-written last one) is dropped."""
    rows: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return rows
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict) and "key" in row:
            rows[row["key"]] = row
    return rows


def run_experiment(
    cfg: ExperimentConfig,
    out: Path,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    executor: Executor | None = None,
) -> dict[str, dict[str, Any]]:
    """Run every trial not yet in `out/results.jsonl`, `workers` at a time; all the trials' rows.

    `progress(done, total)` is told after every trial.
    """
    cfg = cfg.validated()
    plans = str(out.resolve() / "plans")  # absolute: a worker on another machine gets it as it is
    jobs = [
        Job(trial_key(n, t), run_trial, (trial_key(n, t), n, t, trial_problem(cfg, n, t), plans))
        for n in cfg.pushes
        for t in range(cfg.trials)
    ]
    return run_trials(out, cfg.settings(), jobs, workers, progress, executor)


@dataclass(frozen=True)
class Job:
    """One trial to run: `function(*args)` returns its results row, whose "key" is `key`."""

    key: str
    function: Callable[..., dict[str, Any]]
    args: tuple


@dataclass(frozen=True)
class Executor:
    """Where trials run: `local` worker processes, or the tasks of a Ray cluster at `address`."""

    kind: Literal["local", "ray"] = "local"
    address: str | None = None
    """A Ray cluster's address (`ray start --head` prints it); None: start a local Ray instance."""

    def validated(self) -> Executor:
        if self.kind not in ("local", "ray"):
            raise PushplanError(f"--executor must be local or ray, got {self.kind!r}")
        if self.address is not None and self.kind != "ray":
            raise PushplanError("--address needs --executor ray")
        return self


def failed(row: dict[str, Any]) -> bool:
    """Is this a results row of a trial that raised on every attempt (rather than a result)?"""
    return bool(row.get("failed"))


TRIAL_ATTEMPTS = 3
"""A trial that raises is run this many times in all before it is recorded as failed."""


def run_trials(
    out: Path,
    settings: dict[str, Any],
    jobs: list[Job],
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    executor: Executor | None = None,
) -> dict[str, dict[str, Any]]:
    """Run the jobs with no result yet in `out/results.jsonl`; every row, by key.

    Trials run in `workers` local processes, or as Ray tasks (`executor`). Each row is
    appended (and synced) as soon as its trial finishes, and plans go to `out/plans/`.
    A trial that raises is tried TRIAL_ATTEMPTS times, then recorded as failed with its
    error (`failed(row)`); a rerun tries failed trials again. `out/experiment.json`
    holds `settings`: a rerun with other settings is refused, so a results file never
    mixes two experiments.
    """
    executor = (executor or Executor()).validated()
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise PushplanError(f"workers must be a positive integer, got {workers}")
    ray, started = _connect_ray(executor.address, workers) if executor.kind == "ray" else (None, False)
    try:
        return _run_trials(out, settings, jobs, workers, progress, ray, started)
    finally:
        if started:
            ray.shutdown()


def _run_trials(
    out: Path,
    settings: dict[str, Any],
    jobs: list[Job],
    workers: int,
    progress: Callable[[int, int], None] | None,
    ray: Any,
    own_ray: bool,
) -> dict[str, dict[str, Any]]:
    out.mkdir(parents=True, exist_ok=True)
    (out / "plans").mkdir(exist_ok=True)
    settings = json.loads(json.dumps(settings))  # as it will read back
    settings_file = out / "experiment.json"
    if settings_file.exists():
        try:
            previous = json.loads(settings_file.read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise PushplanError(f"cannot read {settings_file}: {err}") from None
        if previous != settings:
            raise PushplanError(f"{out} holds a run with other settings ({previous}); choose another --out")
    else:
        write_json_atomic(settings_file, settings)

    results_path = out / RESULTS
    rows = load_results(results_path)
    # Rewrite the file with only whole lines, so that appending never extends a broken one.
    _rewrite_lines(results_path, rows.values())
    todo = [job for job in jobs if job.key not in rows or failed(rows[job.key])]
    total, done = len(todo), 0
    if progress is not None:
        progress(0, total)
    with results_path.open("a") as results:

        def record(row: dict[str, Any]) -> None:
            nonlocal done
            rows[row["key"]] = row
            results.write(json.dumps(row) + "\n")
            results.flush()
            os.fsync(results.fileno())
            done += 1
            if progress is not None:
                progress(done, total)

        if ray is not None:
            _run_on_ray(ray, todo, record, own_ray)
        elif workers == 1 or len(todo) <= 1:
            for job in todo:
                record(_run_locally(job))
        else:
            _run_in_processes(todo, record, min(workers, len(todo)))
    return {key: rows[key] for key in sorted(rows)}


def _failure(job: Job, err: BaseException, attempts: int) -> dict[str, Any]:
    return {"key": job.key, "failed": True, "error": f"{type(err).__name__}: {err}", "attempts": attempts}


def _run_locally(job: Job) -> dict[str, Any]:
    error: Exception | None = None
    for _ in range(TRIAL_ATTEMPTS):
        try:
            return job.function(*job.args)
        except Exception as err:
            error = err
    return _failure(job, error, TRIAL_ATTEMPTS)


def _run_in_processes(todo: list[Job], record: Callable[[dict[str, Any]], None], workers: int) -> None:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending = {pool.submit(job.function, *job.args): (job, 1) for job in todo}
        try:
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                died = False
                for future in finished:
                    job, attempt = pending.pop(future)
                    err = future.exception()
                    if err is None:
                        record(future.result())
                    elif isinstance(err, BrokenProcessPool):
                        died = True
                    elif not isinstance(err, Exception):
                        raise err
                    elif attempt < TRIAL_ATTEMPTS:
                        pending[pool.submit(job.function, *job.args)] = (job, attempt + 1)
                    else:
                        record(_failure(job, err, attempt))
                if died:
                    raise PushplanError(
                        "a worker process died (killed, out of memory, or crashed); "
                        "the finished trials are saved: run the same command again to resume"
                    )
        except BaseException:
            for future in pending:
                future.cancel()
            raise


def _connect_ray(address: str | None, workers: int) -> tuple[Any, bool]:
    """Ray, connected to the cluster at `address` or to a new local instance with `workers` CPUs; and
    whether this call started the connection (and so should shut it down)."""
    try:
        import ray
    except ImportError:
        raise PushplanError("--executor ray needs Ray: pip install 'pushplan[ray]'") from None
    if ray.is_initialized():
        return ray, False
    options = {"address": address} if address else {"address": "local", "num_cpus": workers}
    try:
        ray.init(include_dashboard=False, log_to_driver=False, logging_level="ERROR", **options)
    except (ConnectionError, ValueError, RuntimeError) as err:
        where = f"the Ray cluster at {address}" if address else "a local Ray instance"
        raise PushplanError(f"cannot connect to {where}: {err}") from None
    return ray, True


def _run_on_ray(ray: Any, todo: list[Job], record: Callable[[dict[str, Any]], None], own_ray: bool) -> None:
    """Every job as a Ray task (one CPU each); Ray retries a task that raises or loses its node.

    Interrupted, the tasks left stop with the Ray session when this run started it (its
    shutdown ends the job); in a session of the caller's they are cancelled. Not forced:
    force-cancelling a task that is just finishing crashes Ray 2.61's driver ("Tried to
    complete task that was not pending").
    """
    task = ray.remote(num_cpus=1, max_retries=TRIAL_ATTEMPTS - 1, retry_exceptions=True)(_call)
    pending = {task.remote(job.function, job.args): job for job in todo}
    try:
        while pending:
            finished, _ = ray.wait(list(pending), num_returns=1)
            for ref in finished:
                job = pending.pop(ref)
                try:
                    row = ray.get(ref)
                except ray.exceptions.RayTaskError as err:
                    row = _failure(job, err.cause if isinstance(err.cause, Exception) else err, TRIAL_ATTEMPTS)
                except ray.exceptions.RayError as err:  # the worker or its node died on every attempt
                    row = _failure(job, err, TRIAL_ATTEMPTS)
                record(row)
    finally:
        if not own_ray:
            for ref in pending:
                ray.cancel(ref)


def _call(function: Callable[..., dict[str, Any]], args: tuple) -> dict[str, Any]:
    return function(*args)


def _rewrite_lines(path: Path, rows: Any) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text("".join(json.dumps(row) + "\n" for row in rows))
    tmp.replace(path)
