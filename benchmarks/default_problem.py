"""Plan the default problem (the paper's flip) for several seeds and print the figures.

    python benchmarks/default_problem.py [--robot finger|katana|panda] [--seeds 10] [--time-limit 300] [--pushes 8]
        [--planner two-level|two-level-paper|...] [--improve-effort 1] [--improve 60]

Prints, per seed, success, time to the first solution and in all, pushes (and before
improvement), the finger's path, the plan's motion time (how long a robot takes to run
it: for an arm the approach, push and retreat trajectories of every push, for the
finger its pushes), nodes and simulated steps per second; then success rate, median and
max times, median pushes, finger path, motion time and steps/s, and the share of the
planner's worker time spent in physics, and with the arm in IK and in OMPL.
`--planner two-level-paper` is the paper's planner (no improvement).
"""

from __future__ import annotations

import dataclasses
import statistics

import tyro

from pushplan import Plan, PlannerConfig, Problem, SceneConfig, replay
from pushplan.planning.registry import plan_with
from pushplan.robots.registry import RobotName


def motion_time(plan: Plan) -> float:
    """How long the plan's motions take [s]: an arm's joint trajectories, or the finger's pushes."""
    arm = plan.cost()["arm_motion_s"]
    return sum(p.periods * plan.problem.planner.dt for p in plan.pushes) if arm is None else arm


def main(
    robot: RobotName = "finger",
    seeds: int = 10,
    time_limit: float = 300.0,
    pushes: int = PlannerConfig.pushes,
    first_seed: int = 0,
    workers: int | None = None,
    planner: str = "two-level",
    improve_effort: float = PlannerConfig.improve_effort,
    improve: float = PlannerConfig.improve,
) -> None:
    """Args:
    robot: The pusher.
    seeds: How many seeds to plan.
    time_limit: Budget per seed [s].
    pushes: N, pushes tried per local iteration.
    first_seed: The first seed.
    workers: Workers simulating candidates (default: all cores).
    planner: Which planner (`two-level-paper`: the paper's, no improvement).
    improve_effort: When shortening stops paying (`PlannerConfig.improve_effort`; 0: no such limit).
    improve: Most wall time shortening [s] (large: only its counts stop it, the plans the same on any machine).
    """
    rows = []
    shares = {"physics": [], "ik": [], "ompl": []}
    for seed in range(first_seed, first_seed + seeds):
        budget = {"time_limit": time_limit, "improve": improve, "improve_effort": improve_effort}
        cfg = dataclasses.replace(PlannerConfig(), pushes=pushes, **budget)
        problem = Problem(scene=SceneConfig(robot=robot), planner=cfg, seed=seed)
        result = plan_with(planner, problem, workers=workers)
        s, path = result.stats, result.cost()["finger_path_m"]
        agrees = replay(result).agrees
        first = s.first_solution_s if s.first_solution_s is not None else s.wall_time_s
        moving = motion_time(result)
        rows.append((result.success, s.wall_time_s, len(result.pushes), first, path, moving, s.sim_steps_per_s))
        thread_time = s.wall_time_s * s.workers
        for part, values in shares.items():
            values.append((getattr(s, f"{part}_s") or 0.0) / thread_time)  # none recorded: greedy, OMPL
        replayed = "exact" if agrees else "DIFFERS"
        print(
            f"seed {seed:3d}: {'solved' if result.success else 'FAILED'} first in {first:6.1f} s, "
            f"in all {s.wall_time_s:6.1f} s, {len(result.pushes):3d} pushes, {s.first_solution_sim_steps} steps to the "
            f"first solution, {s.sim_steps} in all, "
            f"({s.pushes_before_improve or len(result.pushes)} before improvement), finger {path:.2f} m, "
            f"motion {moving:5.1f} s, {s.nodes:4d} nodes, {s.sim_steps_per_s:7.0f} steps/s, "
            f"{result.translation_error_m * 100:.1f} cm / {result.rotation_error_deg:.1f} deg, replay {replayed}; "
            f"physics {shares['physics'][-1]:.0%}, IK {shares['ik'][-1]:.0%}, OMPL {shares['ompl'][-1]:.0%}",
            flush=True,
        )
    solved = [r for r in rows if r[0]]
    times = [r[1] for r in rows]
    firsts = [r[3] for r in rows]
    print(f"success: {len(solved)}/{len(rows)}")
    print(f"time to the first solution: median {statistics.median(firsts):.1f} s, max {max(firsts):.1f} s")
    print(f"wall time in all: median {statistics.median(times):.1f} s, max {max(times):.1f} s")
    print(f"time in all / time to the first solution: median {statistics.median(r[1] / r[3] for r in rows):.2f}")
    print(f"pushes in plan: median {statistics.median(r[2] for r in rows):g}")
    print(f"finger path: median {statistics.median(r[4] for r in rows):.2f} m")
    print(f"motion time of the plan: median {statistics.median(r[5] for r in rows):.1f} s")
    print(f"simulated steps/s: median {statistics.median(r[6] for r in rows):.0f}")
    parts = ", ".join(f"{part} {statistics.median(v):.0%}" for part, v in shares.items())
    print(f"share of the planner's worker time (wall x workers), median: {parts}, the rest Python planner code")


if __name__ == "__main__":
    tyro.cli(main)
