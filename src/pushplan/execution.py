"""Executing a plan on worlds that differ from the planner's model, open or closed loop.

A plan is computed on the nominal model; a real object's friction, mass and centre of
mass, and where it really starts, are never exactly the modelled ones. `execute_plan`
runs the plan on K "real" worlds perturbed at random within given ranges. Open loop,
the pushes run as planned. Closed loop, each push is anchored to the object where it is
observed (`pushes.anchored`), and the settled pose is observed after every push; when it
has drifted from the plan's prediction, execution skips ahead to a later plan node the
object has landed near, or carries on if the rest of the plan, simulated on the nominal
model from the observed pose, still reaches the goal, or repairs: one edge of the local
push planner, on the model, brings the object back near the prediction it missed, and
the plan goes on from there. Otherwise the planner is asked again, from the observed
pose, with a short budget, on its nominal model, and execution carries on with the new
plan.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from pushplan import pushes as push_ops
from pushplan.errors import PushplanError
from pushplan.local_planner import LocalPushPlanner
from pushplan.perturbation import Perturbation, displaced, real_world
from pushplan.plan import Plan, PlannedPush
from pushplan.poses import Pose, rotation_error_deg, translation_error
from pushplan.problem import PlannerConfig
from pushplan.rrt import TwoLevelRRT, within_tolerance
from pushplan.world import World

REPAIR_WIDTH = 2
"""A repair searches this many times wider than a plan's edge (near the target most random pushes overshoot)."""


@dataclass(frozen=True)
class ExecutionConfig:
    """How plans are executed on perturbed worlds."""

    trials: int = 20
    """How many perturbed worlds."""
    seed: int = 0
    """Seed of the perturbations (and of replanning)."""
    closed_loop: bool = False
    """Observe after every push and replan when the object drifted from the plan."""
    drift_m: float = 0.01
    """Closed loop: replan when the observed pose is further than this from the prediction [m] ..."""
    drift_deg: float = 5.0
    """... or turned further than this [deg]."""
    replan_time: float = 20.0
    """Budget of one replanning [s]."""
    max_replans: int = 10
    """Most replannings in one execution."""
    max_repairs: int = 20
    """Most repairs (a few pushes back to a missed prediction, before any replanning) in one execution."""
    workers: int = 1
    """Workers simulating candidate pushes when replanning (`LocalPushPlanner`)."""


def execute_plan(plan: Plan, perturbation: Perturbation, cfg: ExecutionConfig) -> dict[str, Any]:
    """Execute `plan` on `cfg.trials` perturbed worlds; the report (as written to execution.json)."""
    perturbation = perturbation.validated()
    if cfg.trials < 1:
        raise PushplanError(f"--trials must be a positive integer, got {cfg.trials}")
    results = [_execute_once(plan, perturbation, cfg, trial) for trial in range(cfg.trials)]
    errors_m = [r["translation_error_m"] for r in results]
    errors_deg = [r["rotation_error_deg"] for r in results]
    return {
        "plan_success": plan.success,
        "perturbation": dataclasses.asdict(perturbation),
        "closed_loop": cfg.closed_loop,
        "seed": cfg.seed,
        "trials": cfg.trials,
        "success_rate": sum(r["success"] for r in results) / len(results),
        "replans": sum(r["replans"] for r in results),
        "replan_time_s": sum(r["replan_time_s"] for r in results),
        "repairs": sum(r["repairs"] for r in results),
        "repair_time_s": sum(r["repair_time_s"] for r in results),
        "translation_error_m": _summary(errors_m),
        "rotation_error_deg": _summary(errors_deg),
        "per_trial": results,
    }


def _summary(values: list[float]) -> dict[str, float]:
    ordered = sorted(values)
    return {
        "median": statistics.median(ordered),
        "p90": ordered[min(len(ordered) - 1, math.ceil(0.9 * len(ordered)) - 1)],
        "max": ordered[-1],
    }


def observe_on(model: World, world: World) -> None:
    """Put the object on `model` where `world` has it (at rest), the robot where its servos hold it."""
    model.place_object(world.object_pose())
    model.driver.hold(world.driver.configuration())


def still_reaches(
    model: World, world: World, pushes: list[PlannedPush], befores: list[Pose], goal: Pose, cfg: PlannerConfig
) -> bool:
    """Whether `pushes`, run on the nominal `model` from where `world` has the object, end at `goal` (its tolerance).

    Each push is `anchored` as the closed loop would run it: from its planned start pose
    in `befores` to where the model has the object then.
    """
    observe_on(model, world)
    for planned, before in zip(pushes, befores, strict=True):
        push_ops.run_planned(
            model, closed_push(model, planned, before, cfg.dt), planned.periods, cfg.dt, cfg.settle_time
        )
    return within_tolerance(model.object_pose(), goal, cfg, model.symmetry)


def closed_push(world: World, planned: PlannedPush, before: Pose, dt: float) -> push_ops.Push:
    """The push a closed loop runs for `planned` (planned from `before`): `anchored` to the object, on the same face."""
    observed, face = world.object_pose(), world.resting_face()
    if np.array_equal(observed, before) or face is None or face != world.resting_face(before):
        return planned.push
    return push_ops.anchored(world, planned.push, before, observed, dt)


def befores_of(start: Pose, pushes: list[PlannedPush]) -> list[Pose]:
    """The pose each push is planned from: `start`, then each push's predicted outcome."""
    return [start, *(p.pose for p in pushes)][: len(pushes)]


def near(pose: Pose, predicted: Pose, cfg: ExecutionConfig) -> bool:
    """Within the closed loop's drift tolerance of `predicted`: no more than `drift_m` and `drift_deg` away."""
    return bool(
        translation_error(pose, predicted) <= cfg.drift_m and rotation_error_deg(pose, predicted) <= cfg.drift_deg
    )


def repair(
    model: World,
    world: World,
    missed: PlannedPush,
    cfg: PlannerConfig,
    rng: np.random.Generator,
    tolerance: ExecutionConfig,
) -> list[PlannedPush]:
    """Pushes planned on the nominal `model`, from where the object is in `world`, back to the `missed` prediction.

    One edge of the local push planner (scoring on the model alone) towards the missed
    pose, stopping once it is `near` it by `tolerance` (not at the planner's epsilon,
    which is coarser), with REPAIR_WIDTH times the pushes per iteration and the failures
    allowed; [] if it does not get there.
    """
    observe_on(model, world)
    wide = dataclasses.replace(
        cfg, robust=0, epsilon=0.0, pushes=REPAIR_WIDTH * cfg.pushes, max_failures=REPAIR_WIDTH * cfg.max_failures
    )
    local = LocalPushPlanner(model, wide, rng)
    try:
        chain = local.extend(
            model.snapshot(), model.object_pose(), missed.pose, done=lambda p: near(p, missed.pose, tolerance)
        )
    finally:
        local.close()
    if not chain or not near(chain[-1].pose, missed.pose, tolerance):
        return []
    return [PlannedPush(o.push, o.periods, o.pose, model.resting_face(o.pose), missed.node) for o in chain]


def _execute_once(plan: Plan, perturbation: Perturbation, cfg: ExecutionConfig, trial: int) -> dict[str, Any]:
    problem = plan.problem
    pcfg = problem.planner
    rng = np.random.default_rng([cfg.seed, trial])
    factors = perturbation.draw(rng)
    world = real_world(problem.scene, factors)
    world.settle_at(displaced(world.placement_pose(problem.start), factors), pcfg.settle_time)

    def reached(pose: Pose) -> bool:
        return within_tolerance(pose, plan.goal_pose, pcfg, problem.symmetry)

    model = World(problem.scene, problem.symmetry)
    repair_rng = np.random.default_rng([cfg.seed, trial, 1])
    pushes, i, replans, replan_time, executed, skipped = list(plan.pushes), 0, 0, 0.0, 0, 0
    befores = befores_of(plan.start_pose, pushes)
    repairs, repair_time = 0, 0.0
    while True:
        if i < len(pushes):
            push = closed_push(world, pushes[i], befores[i], pcfg.dt) if cfg.closed_loop else pushes[i].push
            if push_ops.run_planned(world, push, pushes[i].periods, pcfg.dt, pcfg.settle_time):
                executed += 1
            else:
                skipped += 1
            i += 1
            if not cfg.closed_loop:
                continue
            observed = world.object_pose()
            if reached(observed):
                break
            if near(observed, pushes[i - 1].pose, cfg):
                continue
            # Reuse the plan where it still fits: a later node the object has landed near,
            later = [j for j in range(i, len(pushes)) if near(observed, pushes[j].pose, cfg)]
            if later:
                i = later[-1] + 1
                continue
            # ... or the rest of it still reaches the goal from here, on the model,
            if still_reaches(model, world, pushes[i:], befores[i:], plan.goal_pose, pcfg):
                continue
            # ... or a few pushes bring the object back to where the plan expected it.
            if repairs < cfg.max_repairs:
                clock = time.perf_counter()
                fix = repair(model, world, pushes[i - 1], pcfg, repair_rng, cfg)
                repair_time += time.perf_counter() - clock
                repairs += 1
                if fix:
                    pushes[i:i], befores[i:i] = fix, befores_of(observed, fix)
                    continue
        elif not cfg.closed_loop or reached(world.object_pose()):
            break
        if replans >= cfg.max_replans:
            if i >= len(pushes):
                break
            continue
        clock = time.perf_counter()
        # A replan's budget is short, and robust scoring would search (K + 1)x less in it:
        # replans score on the model alone (on the pilot: 93% instead of 80% success).
        budget = dataclasses.replace(pcfg, time_limit=cfg.replan_time, robust=0)
        replan_problem = dataclasses.replace(problem, planner=budget, seed=problem.seed + 7919 * (trial + 1) + replans)
        fresh = TwoLevelRRT(
            replan_problem,
            workers=cfg.workers,
            start_pose=world.object_pose(),
            start_configuration=world.driver.configuration(),
        ).plan()
        if fresh.stats["stop_reason"] == "interrupted":
            raise KeyboardInterrupt
        replan_time += time.perf_counter() - clock
        replans += 1
        pushes, befores, i = list(fresh.pushes), befores_of(fresh.start_pose, fresh.pushes), 0
    final = world.object_pose()
    return {
        "trial": trial,
        "success": reached(final),
        "translation_error_m": float(translation_error(final, plan.goal_pose)),
        "rotation_error_deg": float(rotation_error_deg(final, plan.goal_pose, problem.symmetry)),
        "final_pose": final.tolist(),
        "pushes_executed": executed,
        "pushes_skipped": skipped,
        "replans": replans,
        "replan_time_s": replan_time,
        "repairs": repairs,
        "repair_time_s": repair_time,
        "factors": factors,
    }
