"""Plan the default problem (the paper's flip) for several seeds and print the figures.

    python benchmarks/default_problem.py [--robot finger|katana|panda] [--seeds 10] [--time-limit 300] [--pushes 8]

Prints, per seed, success, wall time, pushes, nodes, simulated steps per second and the
plan's motion time (how long a robot takes to run it: for an arm the approach, push and
retreat trajectories of every push, for the finger its pushes); then success rate,
median and max wall time, median pushes, median motion time and median steps/s, and the
share of the planner's worker time spent in physics, and with the arm in IK and in OMPL.
"""

from __future__ import annotations

import dataclasses
import statistics

import tyro

from pushplan import PlannerConfig, Problem, SceneConfig, plan, replay
from pushplan.robots.registry import RobotName


def motion_time(plan_dict: dict) -> float:
    """How long the plan's motions take [s]: an arm's joint trajectories, or the finger's pushes."""
    total = 0.0
    for push in plan_dict["pushes"]:
        joints = push.get("joints")
        if joints is None:
            total += push["duration_s"]
        else:
            total += sum(joints[part][-1][0] for part in ("approach", "push", "retreat"))
    return total


def main(
    robot: RobotName = "finger",
    seeds: int = 10,
    time_limit: float = 300.0,
    pushes: int = PlannerConfig.pushes,
    first_seed: int = 0,
    workers: int | None = None,
) -> None:
    """Args:
    robot: The pusher.
    seeds: How many seeds to plan.
    time_limit: Budget per seed [s].
    pushes: N, pushes tried per local iteration.
    first_seed: The first seed.
    workers: Workers simulating candidates (default: all cores).
    """
    rows = []
    shares = {"physics": [], "ik": [], "ompl": []}
    for seed in range(first_seed, first_seed + seeds):
        cfg = dataclasses.replace(PlannerConfig(), time_limit=time_limit, pushes=pushes)
        result = plan(Problem(scene=SceneConfig(robot=robot), planner=cfg, seed=seed), workers=workers)
        s = result.stats
        agrees = replay(result).agrees
        moving = motion_time(result.to_dict())
        rows.append((result.success, s["wall_time_s"], len(result.pushes), s["nodes"], s["sim_steps_per_s"], moving))
        thread_time = s["wall_time_s"] * s["workers"]
        for part, values in shares.items():
            values.append(s[f"{part}_s"] / thread_time)
        replayed = "exact" if agrees else "DIFFERS"
        print(
            f"seed {seed:3d}: {'solved' if result.success else 'FAILED'} in {s['wall_time_s']:6.1f} s, "
            f"{len(result.pushes):3d} pushes, {s['nodes']:4d} nodes, {s['sim_steps_per_s']:7.0f} steps/s, "
            f"motion {moving:5.1f} s, "
            f"{result.translation_error_m * 100:.1f} cm / {result.rotation_error_deg:.1f} deg, replay {replayed}; "
            f"physics {shares['physics'][-1]:.0%}, IK {shares['ik'][-1]:.0%}, OMPL {shares['ompl'][-1]:.0%}",
            flush=True,
        )
    solved = [r for r in rows if r[0]]
    times = [r[1] for r in rows]
    print(f"success: {len(solved)}/{len(rows)}")
    print(f"wall time: median {statistics.median(times):.1f} s, max {max(times):.1f} s")
    print(f"pushes in plan: median {statistics.median(r[2] for r in rows):.0f}")
    print(f"motion time of the plan: median {statistics.median(r[5] for r in rows):.1f} s")
    print(f"simulated steps/s: median {statistics.median(r[4] for r in rows):.0f}")
    parts = ", ".join(f"{part} {statistics.median(v):.0%}" for part, v in shares.items())
    print(f"share of the planner's worker time (wall x workers), median: {parts}, the rest Python planner code")


if __name__ == "__main__":
    tyro.cli(main)
