"""`pushplan bench`: planners compared on a suite of problems."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import tyro

from pushplan.cli.common import counting, pool_size, report_failures, writable
from pushplan.planning.registry import PLANNERS
from pushplan.studies.bench import DEFAULT_SUITE, BenchConfig
from pushplan.studies.experiments import Executor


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
    from pushplan.studies.bench import run_bench, summary, summary_markdown

    pool = pool_size(workers)
    names = tuple(p.strip() for p in planners.split(",") if p.strip())
    cfg = BenchConfig(names, suite, repeats, time_limit, tuple(problems)).validated()
    cfg.problems()  # a bad suite is refused before anything is written
    runner = Executor(executor, address).validated()
    writable(out)
    rows = counting("runs", lambda tick: run_bench(cfg, out, pool, tick, runner))
    broken = report_failures(rows)
    print(summary_markdown(summary(rows, cfg)), end="")
    print(f"wrote {out / 'table.md'}, {out / 'solved_vs_time.png'} and {out / 'ompl'}/")
    return 1 if broken else 0
