"""`pushplan execute`: a plan executed on perturbed worlds or through a robot, and how often it reached the goal."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import tyro

from pushplan.cli.common import console, pool_size, writable
from pushplan.errors import PushplanError
from pushplan.execution.loop import ExecutionConfig

if TYPE_CHECKING:
    from pushplan.execution.report import ExecutionReport


def execute(
    plan: Annotated[Path, tyro.conf.Positional],
    perturb: Annotated[str, tyro.conf.arg(metavar="friction=F,mass=M,com=C,pose=P")] = "",
    trials: Annotated[int | None, tyro.conf.arg(help_behavior_hint="(default: 20; 1 through a robot)")] = None,
    seed: int = ExecutionConfig.seed,
    closed_loop: bool = False,
    replan_time: float = ExecutionConfig.replan_time,
    workers: int = 0,
    out: Annotated[
        Path | None,
        tyro.conf.arg(help_behavior_hint="(default: execution-open.json or execution-closed.json beside the plan)"),
    ] = None,
    robot_address: Annotated[str | None, tyro.conf.arg(metavar="HOST:PORT")] = None,
    robot_timeout: float = ExecutionConfig.robot_timeout,
    record: Path | None = None,
) -> int:
    """Execute a plan on perturbed "real" worlds, or through a robot, and report how often it reaches the goal.

    Exit 0 when every trial reached the goal, 1 otherwise.

    Args:
        plan: A plan.json written by `pushplan plan`.
        perturb: Ranges: friction and mass scaled by factors within 1 +- F and 1 +- M, centre of mass
            moved up to C [m], start moved up to P [m] and turned up to P [rad]. Empty: the model itself.
        trials: How many perturbed worlds (through a robot: how many executions, one after the other).
        seed: Seed of the perturbations.
        closed_loop: Observe the object before and after every push; push it where it is, replan when it drifted.
        replan_time: Budget of one replanning [s].
        workers: Workers simulating candidate pushes when replanning; 0: all cores.
        out: The report (JSON) to write.
        robot_address: Execute through the robot that serves the protocol there (`pushplan robot-sim`, or
            yours; docs/real-table.md): one connection per trial, instead of simulated worlds.
        robot_timeout: The most the robot may take to answer, beyond a push's own duration [s].
        record: Write every push as a JSON line: pose before, push as performed, pose after, times.
    """
    from pushplan.execution.loop import execute_plan, execute_remote
    from pushplan.planning.base import default_workers
    from pushplan.result.plan import Plan
    from pushplan.sim.perturb import Perturbation

    loaded = Plan.load(plan)
    if loaded.problem.model.kind != "mujoco":  # its pushes need a pusher that travels round the object, not lifts
        raise PushplanError(
            f"{plan} is a plan on the {loaded.problem.model.kind} model: it executes on a planar table "
            "(`pushplan pusht`, in process or --robot-address), not on MuJoCo's worlds"
        )
    perturbation = Perturbation.parse(perturb)
    pool = pool_size(workers) or default_workers()
    if trials is None:
        trials = ExecutionConfig.trials if robot_address is None else 1
    cfg = ExecutionConfig(
        trials, seed, closed_loop, replan_time=replan_time, workers=pool, robot_timeout=robot_timeout
    ).validated()
    if robot_address is not None and perturb:
        raise PushplanError("--perturb is for simulated worlds, not a robot at --robot-address (robot-sim --perturb)")
    loop = "closed" if closed_loop else "open"
    target = out if out is not None else plan.parent / f"execution-{loop}.json"
    writable(target.parent)
    if record is not None:
        writable(record.parent)
    with contextlib.ExitStack() as stack:
        rows = stack.enter_context(record.open("w", encoding="utf-8")) if record is not None else None

        def write(row: dict) -> None:
            if rows is not None:
                rows.write(json.dumps(row) + "\n")
                rows.flush()

        if robot_address is None:
            with console.status(f"executing on {trials} perturbed worlds ..."):
                report = execute_plan(loaded, perturbation, cfg, record=write)
        else:
            with console.status(f"executing through the robot at {robot_address} ..."):
                report = execute_remote(loaded, robot_address, cfg, record=write)
    return _report(report, cfg, target)


def _report(report: ExecutionReport, cfg: ExecutionConfig, target: Path) -> int:
    """Write `report` to `target` and say what it found; the exit code (0: every trial reached the goal)."""
    from pushplan.config.files import write_json_atomic

    write_json_atomic(target, report.to_dict())
    for trial in report.per_trial:
        if trial.stopped is not None:
            print(f"trial {trial.trial} stopped after {trial.pushes_executed} pushes: {trial.stopped}")
    t, r = report.translation_error_m, report.rotation_error_deg
    loop = "closed" if cfg.closed_loop else "open"
    line = (
        f"{loop} loop: {report.success_rate:.0%} of {cfg.trials} reached the goal; "
        f"error median {t.median * 100:.1f} cm / {r.median:.1f} deg, 90th percentile {t.p90 * 100:.1f} cm / "
        f"{r.p90:.1f} deg, max {t.max * 100:.1f} cm / {r.max:.1f} deg"
    )
    if cfg.closed_loop:
        line += (
            f"; {report.repairs} repairs ({report.repair_time_s:.1f} s), "
            f"{report.replans} replans ({report.replan_time_s:.1f} s)"
        )
    print(f"{line}; wrote {target}")
    if not cfg.closed_loop and report.success_rate == 0.0:
        print("no trial reached the goal open loop: try --closed-loop, which observes the object and corrects")
    return 0 if report.success_rate == 1.0 else 1
