"""Plan problem files for several seeds and print success, median wall time and median pushes.

    python benchmarks/objects.py examples/cylinder_lying.toml [more.toml ...] [--seeds 10] [--time-limit 120]
        [--symmetry none] [--workers 1]

Per seed: solved or not, wall time, pushes, the final error and whether the replay is exact; then,
per file, the success count, the median wall time (all seeds) and the median pushes (solved seeds).
"""

from __future__ import annotations

import dataclasses
import statistics
import time

import tyro

from pushplan import Problem, plan, replay
from pushplan.sim import mesh


def main(
    problems: list[str], /, seeds: int = 5, time_limit: float = 60.0, symmetry: str | None = None, workers: int = 1
) -> None:
    """Args:
    problems: Problem files.
    seeds: Seeds 0 .. seeds-1 of each.
    time_limit: Budget per seed [s].
    symmetry: The goal's symmetry instead of the file's (none: the rotation about every axis counts).
    workers: Workers simulating candidates.
    """
    for path in problems:
        base = Problem.load(path)
        goal = base.goal if symmetry is None else dataclasses.replace(base.goal, symmetry=symmetry)
        rows = []
        for seed in range(seeds):
            problem = dataclasses.replace(
                base, goal=goal, seed=seed, planner=dataclasses.replace(base.planner, time_limit=time_limit)
            )
            clock = time.perf_counter()
            result = plan(problem, workers=workers)
            wall = time.perf_counter() - clock
            exact = replay(result).agrees
            rows.append((result.success, wall, len(result.pushes)))
            print(
                f"{path} seed {seed}: {'solved' if result.success else 'FAILED'} in {wall:6.1f} s, "
                f"{len(result.pushes)} pushes, {result.translation_error_m * 100:.1f} cm / "
                f"{result.rotation_error_deg:.1f} deg, replay {'exact' if exact else 'DIFFERS'}"
                + (
                    f", decomposed in {mesh.last_decomposition_s:.1f} s"
                    if seed == 0 and mesh.last_decomposition_s
                    else ""
                ),
                flush=True,
            )
        solved = [r for r in rows if r[0]]
        pushes = statistics.median(r[2] for r in solved) if solved else float("nan")
        print(
            f"{path} (symmetry {goal.symmetry or 'the object default'}): solved {len(solved)}/{len(rows)}, "
            f"median wall {statistics.median(r[1] for r in rows):.1f} s, median pushes (solved) {pushes}",
            flush=True,
        )


if __name__ == "__main__":
    tyro.cli(main)
