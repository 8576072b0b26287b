"""What a candidate push costs among many movable objects, and the relocation among twenty.

    python benchmarks/many_objects.py [--counts 0 5 10 20] [--iterations 4] [--seeds 0] [--time-limit 120]
        [--workers 1]

Part 1: the scene of `benchmarks/clutter/clutter-14-cylinders-20.toml` with its first k cylinders
(k in `counts`), the tree (no greedy start, no improvement) for `iterations` iterations on one worker:
candidates simulated, MuJoCo steps per candidate, milliseconds per candidate and per step, and MuJoCo's
own step rate on the scene at rest (`mj_step` alone), with the contacts it holds.

Part 2 (with `--seeds N`, N > 0): the relocation itself planned for seeds 0 .. N-1 with the default
planner: success, time to the first solution and in all, pushes, steps, and whether the replay is exact.
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from pathlib import Path

import mujoco
import tyro

from pushplan import Problem, World, replay
from pushplan.planning.registry import plan_with

TWENTY = Path(__file__).parent / "clutter" / "clutter-14-cylinders-20.toml"


def at_rest_rate(problem: Problem, steps: int = 2000) -> tuple[float, int]:
    """MuJoCo's steps per second on the scene at rest, and its contacts there."""
    world = World(problem.scene, problem.symmetry)
    model, data = world.model, world.data
    for _ in range(200):
        mujoco.mj_step(model, data)
    clock = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return steps / (time.perf_counter() - clock), int(data.ncon)


def main(
    counts: list[int] = [0, 5, 10, 20],  # noqa: B006 (tyro reads the default)
    iterations: int = 4,
    seeds: int = 0,
    time_limit: float = 120.0,
    workers: int = 1,
) -> None:
    """Args:
    counts: Cylinders kept of the twenty, one scene each.
    iterations: Tree iterations timed per scene.
    seeds: Seeds of the relocation planned in part 2 (0: none).
    time_limit: Budget per seed [s].
    workers: Workers simulating candidates in part 2.
    """
    base = Problem.load(TWENTY)
    print("| cylinders | contacts at rest | mj_step alone [steps/s] | candidates | steps / candidate ", end="")
    print("| ms / candidate |")
    print("|---|---|---|---|---|---|")
    for k in counts:
        scene = dataclasses.replace(base.scene, obstacles=base.scene.obstacles[:k])
        cfg = dataclasses.replace(base.planner, max_iterations=iterations, improve=0.0, greedy_start=0)
        problem = dataclasses.replace(base, scene=scene, planner=cfg)
        rate, contacts = at_rest_rate(problem)
        clock = time.perf_counter()
        result = plan_with("two-level", problem, workers=1)
        wall = time.perf_counter() - clock
        n, s = result.stats.pushes_simulated, result.stats
        print(f"| {k} | {contacts} | {rate:.0f} | {n} | {s.sim_steps / n:.0f} | {wall / n * 1000:.1f} |", flush=True)
    rows = []
    for seed in range(seeds):
        problem = dataclasses.replace(base, seed=seed, planner=dataclasses.replace(base.planner, time_limit=time_limit))
        result = plan_with("two-level", problem, workers=workers)
        s = result.stats
        first = s.first_solution_s if s.first_solution_s is not None else s.wall_time_s
        rows.append((result.success, first, s.wall_time_s, len(result.pushes)))
        print(
            f"seed {seed:3d}: {'solved' if result.success else 'FAILED'} first {first:6.1f} s, in all "
            f"{s.wall_time_s:6.1f} s, {len(result.pushes)} pushes, first solution after {s.first_solution_sim_steps} "
            f"steps, {s.sim_steps} in all, replay {'exact' if replay(result).agrees else 'DIFFERS'}",
            flush=True,
        )
    if rows:
        solved = [r for r in rows if r[0]]
        print(f"solved {len(solved)}/{len(rows)}")
        print(f"first solution: median {statistics.median(r[1] for r in rows):.1f} s")
        print(f"in all: median {statistics.median(r[2] for r in rows):.1f} s")
        if solved:
            print(f"pushes: median {statistics.median(r[3] for r in solved)}")


if __name__ == "__main__":
    tyro.cli(main)
