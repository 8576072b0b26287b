"""`pushplan experiment`: the paper's experiment, its plots and report."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pushplan.cli.common import counting, pool_size, report_failures, writable
from pushplan.robots.registry import RobotName
from pushplan.studies.experiments import Executor, ExperimentConfig, failed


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
    from pushplan.render.plots import make_plots, success_markdown, success_table
    from pushplan.studies.experiments import run_experiment

    pool = pool_size(workers)
    cfg = ExperimentConfig(tuple(pushes), trials, time_limit, preset, robot, seed, max_iterations).validated()
    runner = Executor(executor, address).validated()
    writable(out)
    rows = counting("trials", lambda tick: run_experiment(cfg, out, pool, tick, runner))
    broken = report_failures(rows.values())
    report = make_plots(out)
    print(success_markdown(success_table([r for r in rows.values() if not failed(r)])))
    print(f"wrote {out / 'results.jsonl'} and {report}")
    return 1 if broken else 0
