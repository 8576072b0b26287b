"""Planning time of the default problem against N (pushes per iteration) and the worker count.

    python benchmarks/scaling.py [--pushes 4 8 12 24 48] [--workers 1 2] [--seeds 5]

Prints one row per (N, workers): solved seeds, median time to solution, median pushes in
the plan; then the speed-up of each worker count over one worker, per N. The plan for a
seed does not depend on the worker count (checked here too), only the time does.
"""

from __future__ import annotations

import dataclasses
import statistics

import tyro

from pushplan import PlannerConfig, Problem, plan


def main(
    pushes: tuple[int, ...] = (4, 8, 12, 24, 48),
    workers: tuple[int, ...] = (1, 2),
    seeds: int = 5,
    time_limit: float = 300.0,
) -> None:
    """Args:
    pushes: The values of N to try.
    workers: The worker counts to try.
    seeds: Seeds per setting (the median is reported).
    time_limit: Budget per run [s].
    """
    medians: dict[tuple[int, int], float] = {}
    print(f"{'N':>3} {'workers':>7} {'solved':>7} {'median s':>9} {'pushes':>7}")
    for n in pushes:
        plans = {}
        for w in workers:
            rows = []
            for seed in range(seeds):
                cfg = dataclasses.replace(PlannerConfig(), pushes=n, time_limit=time_limit)
                result = plan(Problem(planner=cfg, seed=seed), workers=w)
                rows.append(result)
                plans.setdefault(seed, []).append(result.to_dict()["pushes"])
            medians[n, w] = statistics.median(r.stats.wall_time_s for r in rows)
            print(
                f"{n:>3} {w:>7} {sum(r.success for r in rows):>4}/{seeds:<2} {medians[n, w]:>9.1f} "
                f"{statistics.median(len(r.pushes) for r in rows):>7.0f}",
                flush=True,
            )
        same = all(all(p == runs[0] for p in runs) for runs in plans.values())
        print(f"    N = {n}: same plans for every worker count: {same}")
    for n in pushes:
        ups = ", ".join(f"{w} workers {medians[n, workers[0]] / medians[n, w]:.2f}x" for w in workers[1:])
        print(f"speed-up at N = {n}: {ups}")


if __name__ == "__main__":
    tyro.cli(main)
