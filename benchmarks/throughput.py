"""Where planning time goes: MuJoCo's raw step rate on the scene against the planner's.

    python benchmarks/throughput.py [--seeds 3] [--robot finger|katana]

(a) raw step rate: the default problem's planned pushes re-run from their start states by
    `mujoco.rollout` (a C loop: no Python per step), one thread, and MuJoCo's own rate
    inside the planner (steps / time in `mj_step`);
(b) the planner's simulated steps per second of wall time, with 1 and 2 workers (each
    seed planned `--repeats` times per worker count, turn about; its median-time plans);
(c) their ratio, and the shares of wall time in physics (inside `mj_step`), in IK and
    OMPL (none for the finger), and in the planner's own Python code (from the plan's stats).
Figures are medians over the seeds.
"""

from __future__ import annotations

import json
import statistics
import time
from typing import Literal

import mujoco
import numpy as np
import tyro
from mujoco import rollout

from pushplan import Plan, Problem, SceneConfig, World, plan
from pushplan.actions import pushes as push_ops


def raw_step_rate(result: Plan) -> float:
    """Steps/s of `mujoco.rollout` (one thread) over the push phase of every push in the plan.

    Each push is rolled out from the state the planner started it from (for the arm:
    after its approach), with the controls the robot's driver commanded in each control
    period (read back from the World after each; the finger's constant velocity, an arm's
    joint velocities), for the steps it actually ran: the planner's own contact-rich work,
    stepped by a C loop with no Python in it.
    """
    cfg = result.problem.planner
    world = World(result.problem.scene)
    world.place_at_rest(result.problem.start, cfg.settle_time)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    per_period = world.steps_for(cfg.dt)
    jobs = []
    for planned in result.pushes:
        push_ops.begin(world, planned.push)
        state = np.empty(mujoco.mj_stateSize(world.model, spec))
        mujoco.mj_getState(world.model, world.data, state, spec)
        controls = []
        for period in range(planned.periods):
            push_ops.advance(world, planned.push, period, cfg.dt)
            controls.append(world.data.ctrl.copy())  # held through the period
        jobs.append((state[None], np.repeat(controls, per_period, axis=0)[None]))
        push_ops.finish(world, planned.push, planned.periods, cfg.settle_time)
    data = mujoco.MjData(world.model)
    rollout.rollout(world.model, data, *jobs[0])  # warm up
    steps, seconds = 0, 0.0
    for state, control in jobs:
        begin = time.perf_counter()
        rollout.rollout(world.model, data, state, control)
        seconds += time.perf_counter() - begin
        steps += control.shape[1]
    return steps / seconds


def median_run(plans: list[Plan]) -> Plan:
    """The plan of median wall time (the lower middle one for an even count)."""
    return sorted(plans, key=lambda p: p.stats.wall_time_s)[(len(plans) - 1) // 2]


def main(seeds: int = 3, first_seed: int = 0, robot: Literal["finger", "katana"] = "finger", repeats: int = 3) -> None:
    """Args:
    seeds: How many seeds of the default problem.
    first_seed: The first seed.
    robot: The pusher.
    repeats: Plans per seed and worker count, 1 and 2 workers taking turns; each seed's
        figures are from its median-time plans (the machine's speed drifts).
    """
    rows = []
    for seed in range(first_seed, first_seed + seeds):
        problem = Problem(scene=SceneConfig(robot=robot), seed=seed)
        runs = [[plan(problem, workers=workers) for workers in (1, 2)] for _ in range(repeats)]
        one, two = (median_run([run[k] for run in runs]) for k in (0, 1))
        wall, physics = one.stats.wall_time_s, one.stats.physics_s
        raw = raw_step_rate(one)
        row = {
            "raw": raw,
            "planner1": one.stats.sim_steps_per_s,
            "planner2": two.stats.sim_steps_per_s,
            "physics": physics / wall,
            "ik": one.stats.ik_s / wall,
            "ompl": one.stats.ompl_s / wall,
            "inside": one.stats.sim_steps / physics,
            "wall1": wall,
            "wall2": two.stats.wall_time_s,
            "same": len({json.dumps([p.to_dict(1.0) for p in r.pushes]) for run in runs for r in run}) == 1,
        }
        rows.append(row)
        print(
            f"seed {seed}: raw {raw:8.0f} steps/s | planner {row['planner1']:8.0f} steps/s (1 worker), "
            f"{row['planner2']:8.0f} (2 workers) | wall {wall:5.1f} s -> {row['wall2']:5.1f} s | "
            f"physics {row['physics']:.0%} of wall time | same plan: {row['same']}",
            flush=True,
        )

    def med(key: str) -> float:
        return statistics.median(r[key] for r in rows)

    print(f"robot: {robot}, seeds: {seeds}")
    print(
        f"(a) raw MuJoCo step rate (mujoco.rollout, 1 thread): {med('raw'):.0f} steps/s; "
        f"inside the planner's mj_step calls: {med('inside'):.0f} steps/s"
    )
    print(f"(b) planner steps/s: 1 worker {med('planner1'):.0f}, 2 workers {med('planner2'):.0f}")
    print(
        f"(c) planner / raw: {med('planner1') / med('raw'):.0%} with 1 worker; 2 workers / 1 worker: "
        f"{statistics.median(r['planner2'] / r['planner1'] for r in rows):.2f}x"
    )
    print(
        f"wall time shares (1 worker): physics {med('physics'):.0%}, IK {med('ik'):.0%}, OMPL {med('ompl'):.0%}, "
        f"planner Python {1 - med('physics') - med('ik') - med('ompl'):.0%}"
    )
    print(f"time to solution: median {med('wall1'):.1f} s (1 worker), {med('wall2'):.1f} s (2 workers)")


if __name__ == "__main__":
    tyro.cli(main)
