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
plan. The model starts each of these from the movable obstacles where they were observed
too, where the robot's side sees them (a simulated one does), else where the plan
predicted them.

The loop (`execute_live`) talks to a robot's side only through `live.RobotIO` (observe,
perform): `execute_plan` gives it simulated robots over perturbed worlds,
`execute_remote` robots over the protocol (`protocol.RemoteRobot`), a user their own.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from pushplan.actions import pushes as push_ops
from pushplan.config.planner import PlannerConfig
from pushplan.errors import PushplanError
from pushplan.execution.protocol import RemoteRobot
from pushplan.execution.robot_io import Guarded, Observation, Record, RobotFailure, RobotIO, SimulatedRobot
from pushplan.geometry.poses import GoalRegion, Pose, rotation_error_deg, translation_error
from pushplan.planning.base import StopReason
from pushplan.planning.local import LocalPushPlanner
from pushplan.planning.two_level import TwoLevelRRT
from pushplan.result.plan import Plan, PlannedPush, obstacle_prediction
from pushplan.robots.registry import robot_for
from pushplan.sim.perturb import Perturbation, drawn_world, world_name
from pushplan.sim.world import World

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
    robot_timeout: float = 10.0
    """The most a robot's side may take to observe, or to be back from a push beyond the push's duration [s]."""
    max_jump: float = 0.3
    """The most the object may move in one push; a pose observed further is a tracking error [m]."""


def execute_plan(
    plan: Plan, perturbation: Perturbation, cfg: ExecutionConfig, *, record: Record | None = None
) -> dict[str, Any]:
    """Execute `plan` on `cfg.trials` perturbed worlds; the report (as written to execution.json).

    `record`: where each execution's rows go (`Guarded`).
    """
    perturbation = perturbation.validated()
    if cfg.trials < 1:
        raise PushplanError(f"--trials must be a positive integer, got {cfg.trials}")
    results = []
    for trial in range(cfg.trials):
        world, factors = drawn_world(plan.problem, perturbation, cfg.seed, trial)
        robot = SimulatedRobot(world, plan.problem.planner.settle_time)
        named = in_world(record, world_name(perturbation, cfg.seed, trial), factors)
        results.append({**execute_live(plan, robot, cfg, trial=trial, record=named), "factors": factors})
    return report(plan, cfg, results, dataclasses.asdict(perturbation))


def execute_remote(plan: Plan, address: str, cfg: ExecutionConfig, *, record: Record | None = None) -> dict[str, Any]:
    """Execute `plan` `cfg.trials` times through the robot serving the protocol at `address`, a connection a trial."""
    if cfg.trials < 1:
        raise PushplanError(f"--trials must be a positive integer, got {cfg.trials}")
    results = []
    for trial in range(cfg.trials):
        try:
            robot = RemoteRobot(address, robot_for(plan.problem.scene), timeout=cfg.robot_timeout, trial=trial)
        except RobotFailure as failure:
            if trial == 0:
                raise
            results.append(execute_live(plan, _Unreachable(failure), cfg, trial=trial, record=record))
            continue
        try:
            named = in_world(record, robot.hello.get("world"), robot.hello.get("factors"))
            result = execute_live(plan, robot, cfg, trial=trial, record=named)
        finally:
            robot.close()
        results.append({**result, "factors": robot.hello.get("factors")})
    return report(plan, cfg, results, None)


def in_world(record: Record | None, world: str | None, factors: dict[str, Any] | None) -> Record | None:
    """`record`, every row of it naming the world it was recorded in: `world` (`perturbation.world_name`, or what a
    robot's hello says; None: a robot that names none, one table) and the `factors` drawn for it, where known.

    `calibrate` reads them: pushes from different worlds are not one table's, and it will not fit them as one.
    """
    if record is None:
        return None
    return lambda row: record({**row, "world": world, **({"factors": factors} if factors else {})})


class _Unreachable:
    """A robot that could not be reached: every call fails with why (the execution stops at once, recorded)."""

    def __init__(self, failure: RobotFailure) -> None:
        self.failure = failure

    def observe(self) -> Observation:
        raise self.failure

    def perform(self, push: push_ops.Push, *, periods: int, dt: float) -> None:
        raise self.failure


def report(plan: Plan, cfg: ExecutionConfig, results: list[dict[str, Any]], perturbation: Any) -> dict[str, Any]:
    """The report of executions `results` (`execute_live`'s) of `plan`, on worlds perturbed within `perturbation`."""
    errors_m = [r["translation_error_m"] for r in results]
    errors_deg = [r["rotation_error_deg"] for r in results]
    return {
        "plan_success": plan.success,
        "perturbation": perturbation,
        "closed_loop": cfg.closed_loop,
        "seed": cfg.seed,
        "trials": cfg.trials,
        "success_rate": sum(r["success"] for r in results) / len(results),
        "replans": sum(r["replans"] for r in results),
        "replan_time_s": sum(r["replan_time_s"] for r in results),
        "repairs": sum(r["repairs"] for r in results),
        "repair_time_s": sum(r["repair_time_s"] for r in results),
        "stopped": sum(r["stopped"] is not None for r in results),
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


def observe_on(model: World, seen: Observation) -> None:
    """Put the object on `model` where it was `seen` (at rest), the movable obstacles too (where the problem starts
    them if not seen), the robot where its servos hold it (if seen)."""
    model.place_object(seen.pose)
    model.place_obstacles(seen.obstacles)
    if seen.configuration is not None:
        model.driver.hold(seen.configuration)


def still_reaches(
    model: World, seen: Observation, pushes: list[PlannedPush], befores: list[Pose], goal: Pose, cfg: PlannerConfig
) -> bool:
    """Whether `pushes`, run on the nominal `model` from where the object was `seen`, end at `goal` (its tolerance).

    Each push is `anchored` as the closed loop would run it: from its planned start pose
    in `befores` to where the model has the object then.
    """
    observe_on(model, seen)
    for planned, before in zip(pushes, befores, strict=True):
        push_ops.run_planned(
            model, push_ops.closed_loop(model, planned.push, before, cfg.dt), planned.periods, cfg.dt, cfg.settle_time
        )
    return model.object_pose() in GoalRegion.of(goal, cfg, model.symmetry)


def befores_of(start: Pose, pushes: list[PlannedPush]) -> list[Pose]:
    """The pose each push is planned from: `start`, then each push's predicted outcome."""
    return [start, *(p.pose for p in pushes)][: len(pushes)]


def repair(
    model: World,
    seen: Observation,
    missed: PlannedPush,
    cfg: PlannerConfig,
    rng: np.random.Generator,
    tolerance: ExecutionConfig,
) -> list[PlannedPush]:
    """Pushes planned on the nominal `model`, from where the object was `seen`, back to the `missed` prediction.

    One edge of the local push planner (scoring on the model alone) towards the missed
    pose, stopping once it is within `tolerance`'s drift of it (not at the planner's epsilon,
    which is coarser), with REPAIR_WIDTH times the pushes per iteration and the failures
    allowed; [] if it does not get there. Its goal is that pose within the drift tolerance,
    its orientation too (the plan's later pushes were planned from it), whatever the
    plan's goal leaves free.
    """
    observe_on(model, seen)
    wide = dataclasses.replace(
        cfg,
        robust=0,
        epsilon=0.0,
        pushes=REPAIR_WIDTH * cfg.pushes,
        max_failures=REPAIR_WIDTH * cfg.max_failures,
        goal_tolerance_m=tolerance.drift_m,
        goal_tolerance_deg=tolerance.drift_deg,
    )
    there = GoalRegion(missed.pose, tolerance.drift_m, tolerance.drift_deg)
    with LocalPushPlanner(model, wide, rng) as local:
        chain = local.extend(model.snapshot(), model.object_pose(), missed.pose, done=there.__contains__)
    if not chain or chain[-1].pose not in there:
        return []
    return [
        PlannedPush(
            o.push, o.periods, o.pose, model.resting_face(o.pose), missed.node, obstacle_prediction(model, o.state)
        )
        for o in chain
    ]


def execute_live(
    plan: Plan,
    robot: RobotIO,
    cfg: ExecutionConfig = ExecutionConfig(closed_loop=True),
    *,
    trial: int = 0,
    record: Record | None = None,
) -> dict[str, Any]:
    """Execute `plan` through `robot` (a `RobotIO`: the user's robot and camera, or a simulated one); its result.

    Open loop, the pushes run as planned; closed loop (`cfg.closed_loop`), as the module
    says. Every push is realised on the nominal model where the object was observed (the
    finger backed off along its line if it would start inside). A failure of the robot's
    side (`RobotFailure`: see `Guarded`) stops execution where it is, its reason in the
    result's `stopped` and in the record's last row. `trial` seeds repairs and replans.
    """
    problem = plan.problem
    pcfg = problem.planner
    model = World(problem.scene, problem.symmetry)
    guard = Guarded(
        robot,
        kind=model.robot,
        timeout=cfg.robot_timeout,
        max_jump=cfg.max_jump,
        record=record,
        trial=trial,
        movable=len(model.movable),
    )

    def reached(pose: Pose) -> bool:
        return pose in GoalRegion.of(plan.goal_pose, pcfg, problem.symmetry)

    def near(pose: Pose, predicted: Pose) -> bool:
        return pose in GoalRegion(predicted, cfg.drift_m, cfg.drift_deg)

    repair_rng = np.random.default_rng([cfg.seed, trial, 1])
    pushes, i, replans, replan_time, skipped = list(plan.pushes), 0, 0, 0.0, 0
    befores = befores_of(plan.start_pose, pushes)
    repairs, repair_time, stopped = 0, 0.0, None
    seen = None
    try:
        seen = guard.observe()
        while True:
            if i < len(pushes):
                observe_on(model, seen)
                push = (
                    push_ops.closed_loop(model, pushes[i].push, befores[i], pcfg.dt)
                    if cfg.closed_loop
                    else pushes[i].push
                )
                started = model.driver.start_displaced(push, pcfg.dt)
                if started is None:
                    skipped += 1
                else:
                    seen = guard.perform(started[0], periods=pushes[i].periods + started[1], dt=pcfg.dt)
                    if seen.obstacles is None and pushes[i].obstacles is not None:
                        # A robot's side that does not see the movable obstacles: they are where the plan said.
                        seen = seen._replace(obstacles=pushes[i].obstacles)
                i += 1
                if not cfg.closed_loop:
                    continue
                observed = seen.pose
                if reached(observed):
                    break
                if near(observed, pushes[i - 1].pose):
                    continue
                # Reuse the plan where it still fits: a later node the object has landed near,
                later = [j for j in range(i, len(pushes)) if near(observed, pushes[j].pose)]
                if later:
                    i = later[-1] + 1
                    continue
                # ... or the rest of it still reaches the goal from here, on the model,
                if still_reaches(model, seen, pushes[i:], befores[i:], plan.goal_pose, pcfg):
                    continue
                # ... or a few pushes bring the object back to where the plan expected it.
                if repairs < cfg.max_repairs:
                    clock = time.perf_counter()
                    fix = repair(model, seen, pushes[i - 1], pcfg, repair_rng, cfg)
                    repair_time += time.perf_counter() - clock
                    repairs += 1
                    if fix:
                        pushes[i:i], befores[i:i] = fix, befores_of(observed, fix)
                        continue
            elif not cfg.closed_loop or reached(seen.pose):
                break
            if replans >= cfg.max_replans:
                if i >= len(pushes):
                    break
                continue
            clock = time.perf_counter()
            # A replan's budget is short, and robust scoring would search (K + 1)x less in it:
            # replans score on the model alone (on the pilot: 93% instead of 80% success).
            budget = dataclasses.replace(pcfg, time_limit=cfg.replan_time, robust=0)
            replan_problem = dataclasses.replace(
                problem, planner=budget, seed=problem.seed + 7919 * (trial + 1) + replans
            )
            fresh = TwoLevelRRT(
                replan_problem,
                workers=cfg.workers,
                start_pose=seen.pose,
                start_configuration=seen.configuration,
                start_obstacles=seen.obstacles,
            ).plan()
            if fresh.stats.stop_reason == StopReason.INTERRUPTED:
                raise KeyboardInterrupt
            replan_time += time.perf_counter() - clock
            replans += 1
            pushes, befores, i = list(fresh.pushes), befores_of(fresh.start_pose, fresh.pushes), 0
    except RobotFailure as failure:
        stopped = str(failure)
    last = guard.last if guard.last is not None else seen
    final = last.pose if last is not None else np.full(7, np.nan)
    result = {
        "trial": trial,
        "success": stopped is None and reached(final),
        "stopped": stopped,
        "translation_error_m": float(translation_error(final, plan.goal_pose)),
        "rotation_error_deg": float(rotation_error_deg(final, plan.goal_pose, problem.symmetry)),
        "final_pose": final.tolist(),
        "pushes_executed": guard.performed,
        "pushes_skipped": skipped,
        "replans": replans,
        "replan_time_s": replan_time,
        "repairs": repairs,
        "repair_time_s": repair_time,
    }
    (record or (lambda row: None))({"kind": "end", **{k: v for k, v in result.items() if not k.endswith("time_s")}})
    return result
