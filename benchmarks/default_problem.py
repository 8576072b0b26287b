"""Plan the default problem (the paper's flip) for several seeds and print the figures.

    python benchmarks/default_problem.py [--seeds 10] [--time-limit 300] [--pushes 8]

Prints, per seed, success, wall time, pushes, nodes and simulated steps per second;
then success rate, median and max wall time, median pushes and median steps/s.
"""

from __future__ import annotations

import dataclasses
import statistics

import tyro

from pushplan import PlannerConfig, Problem, plan, replay


def main(seeds: int = 10, time_limit: float = 300.0, pushes: int = PlannerConfig.pushes, first_seed: int = 0) -> None:
    """Args:
    seeds: How many seeds to plan.
    time_limit: Budget per seed [s].
    pushes: N, pushes tried per local iteration.
    first_seed: The first seed.
    """
    rows = []
    for seed in range(first_seed, first_seed + seeds):
        cfg = dataclasses.replace(PlannerConfig(), time_limit=time_limit, pushes=pushes)
        result = plan(Problem(planner=cfg, seed=seed))
        s = result.stats
        agrees = replay(result).agrees
        rows.append((result.success, s["wall_time_s"], len(result.pushes), s["nodes"], s["sim_steps_per_s"]))
        replayed = "exact" if agrees else "DIFFERS"
        print(
            f"seed {seed:3d}: {'solved' if result.success else 'FAILED'} in {s['wall_time_s']:6.1f} s, "
            f"{len(result.pushes):3d} pushes, {s['nodes']:4d} nodes, {s['sim_steps_per_s']:7.0f} steps/s, "
            f"{result.translation_error_m * 100:.1f} cm / {result.rotation_error_deg:.1f} deg, replay {replayed}",
            flush=True,
        )
    solved = [r for r in rows if r[0]]
    times = [r[1] for r in rows]
    print(f"success: {len(solved)}/{len(rows)}")
    print(f"wall time: median {statistics.median(times):.1f} s, max {max(times):.1f} s")
    print(f"pushes in plan: median {statistics.median(r[2] for r in rows):.0f}")
    print(f"simulated steps/s: median {statistics.median(r[4] for r in rows):.0f}")


if __name__ == "__main__":
    tyro.cli(main)
