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
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from pushplan.actions import pushes as push_ops
from pushplan.config.planner import PlannerConfig
from pushplan.errors import PushplanError
from pushplan.execution.protocol import RemoteRobot
from pushplan.execution.report import ExecutionReport, TrialResult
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

    def validated(self) -> ExecutionConfig:
        """This config, or PushplanError naming the first setting out of its range (as `execute`'s option)."""
        if not (_whole(self.trials) and self.trials >= 1):
            raise PushplanError(f"--trials must be a positive integer, got {self.trials}")
        if not (_whole(self.seed) and self.seed >= 0):
            raise PushplanError(f"--seed must be a non-negative integer, got {self.seed}")
        if not (_whole(self.workers) and self.workers >= 1):
            raise PushplanError(f"--workers must be a positive integer, got {self.workers}")
        for name in ("replan_time", "robot_timeout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value < 1e6):
                raise PushplanError(f"--{name.replace('_', '-')} must be a positive number of seconds, got {value}")
        for name in ("drift_m", "drift_deg", "max_jump"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value < math.inf):
                raise PushplanError(f"{name} must be a positive number, got {value}")
        for name in ("max_replans", "max_repairs"):
            value = getattr(self, name)
            if not (_whole(value) and value >= 0):
                raise PushplanError(f"{name} must be a non-negative integer, got {value}")
        return self


def _whole(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def execute_plan(
    plan: Plan, perturbation: Perturbation, cfg: ExecutionConfig, *, record: Record | None = None
) -> ExecutionReport:
    """Execute `plan` on `cfg.trials` perturbed worlds; the report (execution.json).

    `record`: where each execution's rows go (`Guarded`).
    """
    perturbation, cfg = perturbation.validated(), cfg.validated()
    results = []
    for trial in range(cfg.trials):
        world, factors = drawn_world(plan.problem, perturbation, cfg.seed, trial)
        robot = SimulatedRobot(world, plan.problem.planner.settle_time)
        drawn = factors.to_dict()
        named = in_world(record, world_name(perturbation, cfg.seed, trial), drawn)
        results.append(execute_live(plan, robot, cfg, trial=trial, record=named).in_world(drawn))
    return ExecutionReport.of(
        results, plan_success=plan.success, perturbation=perturbation, closed_loop=cfg.closed_loop, seed=cfg.seed
    )


def execute_remote(plan: Plan, address: str, cfg: ExecutionConfig, *, record: Record | None = None) -> ExecutionReport:
    """Execute `plan` `cfg.trials` times through the robot serving the protocol at `address`, a connection a trial."""
    cfg = cfg.validated()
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
        results.append(result.in_world(robot.hello.get("factors")))
    return ExecutionReport.of(
        results, plan_success=plan.success, perturbation=None, closed_loop=cfg.closed_loop, seed=cfg.seed
    )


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
) -> TrialResult:
    """Execute `plan` through `robot` (a `RobotIO`: the user's robot and camera, or a simulated one); its result.

    Open loop, the pushes run as planned; closed loop (`cfg.closed_loop`), as the module
    says. Every push is realised on the nominal model where the object was observed (the
    finger backed off along its line if it would start inside). A failure of the robot's
    side (`RobotFailure`: see `Guarded`) stops execution where it is, its reason in the
    result's `stopped` and in the record's last row. `trial` seeds repairs and replans.
    """
    run = _Run(plan, robot, cfg, trial, record)
    stopped = None
    try:
        run.go()
    except RobotFailure as failure:
        stopped = str(failure)
    result = run.result(stopped)
    if record is not None:
        record(result.end_row())
    return result


class _Run:
    """One execution in progress: the model, the guarded robot, the pushes left and the counts so far."""

    def __init__(self, plan: Plan, robot: RobotIO, cfg: ExecutionConfig, trial: int, record: Record | None) -> None:
        self.plan, self.cfg, self.trial = plan, cfg, trial
        self.pcfg = plan.problem.planner
        self.model = World(plan.problem.scene, plan.problem.symmetry)
        self.guard = Guarded(
            robot,
            kind=self.model.robot,
            timeout=cfg.robot_timeout,
            max_jump=cfg.max_jump,
            record=record,
            trial=trial,
            movable=len(self.model.movable),
        )
        self.repair_rng = np.random.default_rng([cfg.seed, trial, 1])
        self.pushes, self.i = list(plan.pushes), 0
        self.befores = befores_of(plan.start_pose, self.pushes)
        self.replans, self.replan_time, self.repairs, self.repair_time, self.skipped = 0, 0.0, 0, 0.0, 0
        self.seen: Observation | None = None

    def reached(self, pose: Pose) -> bool:
        return pose in GoalRegion.of(self.plan.goal_pose, self.pcfg, self.plan.problem.symmetry)

    def go(self) -> None:
        """Push, observe, correct and replan until the goal, the plan's end or the replans' limit."""
        self.seen = self.guard.observe()
        while True:
            if self.i < len(self.pushes):
                self.push_next()
                if not self.cfg.closed_loop:
                    continue
                step = self.correct()
                if step == "goal":
                    break
                if step == "on":
                    continue
            elif not self.cfg.closed_loop or self.reached(self.seen.pose):
                break
            if self.replans >= self.cfg.max_replans:
                if self.i >= len(self.pushes):
                    break
                continue
            self.replan()

    def push_next(self) -> None:
        """Perform push `i` from where the object was seen (anchored there, closed loop); on to the next."""
        model, planned, dt = self.model, self.pushes[self.i], self.pcfg.dt
        observe_on(model, self.seen)
        push = planned.push
        if self.cfg.closed_loop:
            push = push_ops.closed_loop(model, push, self.befores[self.i], dt)
        started = model.driver.start_displaced(push, dt)
        if started is None:
            self.skipped += 1
        else:
            self.seen = self.guard.perform(started[0], periods=planned.periods + started[1], dt=dt)
            if self.seen.obstacles is None and planned.obstacles is not None:
                # A robot's side that does not see the movable obstacles: they are where the plan said.
                self.seen = self.seen._replace(obstacles=planned.obstacles)
        self.i += 1

    def correct(self) -> str:
        """After a push, closed loop: "goal" (reached), "on" (the plan, or a repair of it, goes on) or "replan"."""
        observed, pushes, i, cfg = self.seen.pose, self.pushes, self.i, self.cfg
        if self.reached(observed):
            return "goal"
        if observed in GoalRegion(pushes[i - 1].pose, cfg.drift_m, cfg.drift_deg):
            return "on"
        # Reuse the plan where it still fits: a later node the object has landed near,
        later = [j for j in range(i, len(pushes)) if observed in GoalRegion(pushes[j].pose, cfg.drift_m, cfg.drift_deg)]
        if later:
            self.i = later[-1] + 1
            return "on"
        # ... or the rest of it still reaches the goal from here, on the model,
        if still_reaches(self.model, self.seen, pushes[i:], self.befores[i:], self.plan.goal_pose, self.pcfg):
            return "on"
        # ... or a few pushes bring the object back to where the plan expected it.
        if self.repairs < cfg.max_repairs:
            clock = time.perf_counter()
            fix = repair(self.model, self.seen, pushes[i - 1], self.pcfg, self.repair_rng, cfg)
            self.repair_time += time.perf_counter() - clock
            self.repairs += 1
            if fix:
                pushes[i:i], self.befores[i:i] = fix, befores_of(observed, fix)
                return "on"
        return "replan"

    def replan(self) -> None:
        """Plan again on the model from where the object was seen, with the short replanning budget."""
        clock = time.perf_counter()
        problem, seen = self.plan.problem, self.seen
        # A replan's budget is short, and robust scoring would search (K + 1)x less in it: replans score on the
        # model alone, which succeeds more often within the same budget.
        budget = dataclasses.replace(self.pcfg, time_limit=self.cfg.replan_time, robust=0)
        seed = problem.seed + 7919 * (self.trial + 1) + self.replans
        fresh = TwoLevelRRT(
            dataclasses.replace(problem, planner=budget, seed=seed),
            workers=self.cfg.workers,
            start_pose=seen.pose,
            start_configuration=seen.configuration,
            start_obstacles=seen.obstacles,
        ).plan()
        if fresh.stats.stop_reason == StopReason.INTERRUPTED:
            raise KeyboardInterrupt
        self.replan_time += time.perf_counter() - clock
        self.replans += 1
        self.pushes, self.befores, self.i = list(fresh.pushes), befores_of(fresh.start_pose, fresh.pushes), 0

    def result(self, stopped: str | None) -> TrialResult:
        """Where the execution left the object (the last pose observed), and what it took."""
        last = self.guard.last if self.guard.last is not None else self.seen
        final = last.pose if last is not None else np.full(7, np.nan)
        goal, symmetry = self.plan.goal_pose, self.plan.problem.symmetry
        return TrialResult(
            trial=self.trial,
            success=stopped is None and self.reached(final),
            stopped=stopped,
            translation_error_m=float(translation_error(final, goal)),
            rotation_error_deg=float(rotation_error_deg(final, goal, symmetry)),
            final_pose=final.tolist(),
            pushes_executed=self.guard.performed,
            pushes_skipped=self.skipped,
            replans=self.replans,
            replan_time_s=self.replan_time,
            repairs=self.repairs,
            repair_time_s=self.repair_time,
        )
