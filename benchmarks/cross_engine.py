"""Plans made in MuJoCo, executed on the PyBullet table: open and closed loop, before and after calibration.

    python benchmarks/cross_engine.py --suite DIR --draws K --out DIR [--only NAME ...] [--robot katana]
        [--perturb friction=0.3,mass=0.2,com=0.01,pose=0.005] [--loops open closed] [--no-calibrate]
        [--time-limit 60] [--replan-time 10] [--max-evaluations 100] [--workers 1]

Every problem of the suite (a folder of problem files, or one file; `--only` some of them by
name) is planned in MuJoCo with the default planner, once per draw k (the problem's seed + k:
K different plans), and executed on trial k's PyBullet table (`pushplan.execution.tables.pybullet`,
what `robot-sim --engine pybullet` serves), open and closed loop: with no perturbation (the
engine is the perturbation), then with `--perturb` on top (as `robot-sim --perturb` draws
trial k's world). The records of the first execution (open loop, no perturbation) are
calibrated (`pushplan.execution.calibrate`, as `pushplan calibrate` does), the problem planned again on the
calibrated model (same seed) and executed on the same tables again. The tables are always
drawn from the problem as written: calibration changes the model, never the world.

Prediction error: each push of the nominal plan's closed-loop execution (no perturbation;
pushes the calibration never saw) is run on the model from its observed start, nominal
and calibrated, against what PyBullet did (cm / deg, per push).

Writes DIR/rows.jsonl (one row per execution: problem, draw, perturbed, loop, calibrated,
success, translation_error_m, rotation_error_deg, replans, repairs, pushes), DIR/calibration.jsonl
(one row per calibration: the fit's residuals on its records, the held-out prediction errors,
the fitted values), DIR/records/ (every execution's record) and DIR/table.md (the table
printed). Rows already in DIR/rows.jsonl for a (problem, draw) are kept and not run again.
"""

from __future__ import annotations

import dataclasses
import json
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import tyro

from pushplan import Plan, Problem, plan
from pushplan.errors import PushplanError
from pushplan.execution.calibrate import Fit, calibrate, fitted_scene, read_records
from pushplan.execution.loop import ExecutionConfig, execute_live
from pushplan.execution.tables.pybullet import drawn_table
from pushplan.sim.perturb import Perturbation

NOMINAL = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
"""Calibration's parameters at the model as it is (`calibrate.PARAMETERS`)."""


@dataclasses.dataclass(frozen=True)
class Settings:
    perturb: str
    loops: tuple[str, ...]
    calibrate: bool
    time_limit: float
    replan_time: float
    max_evaluations: int
    robot: str | None
    out: Path


def executions(
    problem: Problem, planned: Plan, draw: int, settings: Settings, calibrated: bool, records: Path
) -> list[dict]:
    """`planned` executed on draw `draw`'s PyBullet tables of `problem`: each loop, unperturbed then perturbed."""
    rows = []
    worlds = [("", Perturbation())] + (
        [("perturbed", Perturbation.parse(settings.perturb))] if settings.perturb else []
    )
    for name, perturbation in worlds:
        for loop in settings.loops:
            table, _ = drawn_table(problem, perturbation, problem.seed, draw)
            cfg = ExecutionConfig(
                trials=1, seed=problem.seed, closed_loop=loop == "closed", replan_time=settings.replan_time, workers=1
            )
            path = records / f"{'calibrated' if calibrated else 'nominal'}-{name or 'engine'}-{loop}.jsonl"
            with path.open("w", encoding="utf-8") as out:
                result = execute_live(
                    planned, table, cfg, trial=draw, record=lambda r, o=out: o.write(json.dumps(r) + "\n")
                )
            table.close()
            rows.append(
                {
                    "perturbed": bool(name),
                    "loop": loop,
                    "calibrated": calibrated,
                    "planned": planned.success,
                    "success": bool(result.success),
                    "translation_error_m": result.translation_error_m,
                    "rotation_error_deg": result.rotation_error_deg,
                    "replans": result.replans,
                    "repairs": result.repairs,
                    "pushes": result.pushes_executed,
                    "stopped": result.stopped,
                    "records": str(path),
                }
            )
    return rows


def prediction_errors(problem: Problem, records: Path) -> np.ndarray:
    """`(n, 2)` [cm, deg]: each recorded push run on `problem`'s model from its observed start, against its outcome."""
    pushes, _ = read_records(records, problem)
    errors = Fit(problem, pushes, support=False).errors(NOMINAL)  # the model exactly as the problem has it
    return errors * [100.0, 1.0]


def one(path: Path, draw: int, settings: Settings) -> tuple[list[dict], dict | None]:
    """Problem `path`, draw `draw`: its rows, and its calibration's row (None without calibration)."""
    loaded = Problem.load(path)
    scene = loaded.scene if settings.robot is None else dataclasses.replace(loaded.scene, robot=settings.robot)
    planner = dataclasses.replace(loaded.planner, time_limit=settings.time_limit)
    problem = dataclasses.replace(loaded, scene=scene, planner=planner, seed=loaded.seed + draw)
    name = path.stem if settings.robot is None else f"{path.stem}-{settings.robot}"
    records = settings.out / "records" / f"{name}-{draw}"
    records.mkdir(parents=True, exist_ok=True)
    clock = time.perf_counter()
    nominal = plan(problem, workers=1)
    rows = executions(problem, nominal, draw, settings, False, records)
    fitted_row = None
    if settings.calibrate and nominal.success and nominal.pushes:
        first = Path(rows[0]["records"])
        pushes, _ = read_records(first, problem)
        fit = calibrate(problem, pushes, max_evaluations=settings.max_evaluations)
        calibrated_problem = dataclasses.replace(problem, scene=fitted_scene(problem.scene, fit))
        calibrated = plan(calibrated_problem, workers=1)
        # The world stays the problem's: only the model (the plan's problem) is calibrated.
        rows += executions(problem, calibrated, draw, settings, True, records)
        held = next((r for r in rows if r["loop"] == "closed" and not r["perturbed"] and not r["calibrated"]), None)
        held_out: dict = {}
        for label, model in (("nominal", problem), ("calibrated", calibrated_problem)):
            if held is not None:
                try:
                    held_out[label] = prediction_errors(model, Path(held["records"])).tolist()
                except PushplanError as err:  # no recorded push moved the object: nothing held out
                    held_out[label] = str(err)
        fitted_row = {
            "problem": name,
            "draw": draw,
            "records_pushes": fit.pushes,
            "evaluations": fit.evaluations,
            "fit_before": dataclasses.asdict(fit.before),
            "fit_after": dataclasses.asdict(fit.after),
            "factors": dataclasses.asdict(fit.factors),
            "com_shift_m": fit.com_shift_m,
            "support": fit.support,
            "held_out_errors": held_out,
        }
    wall = time.perf_counter() - clock
    return [{"problem": name, "draw": draw, **r, "wall_s": wall} for r in rows], fitted_row


def summary(rows: list[dict], calibration: list[dict]) -> str:
    """The table: per condition, success, median errors, replans per execution; then the prediction errors.

    Executions of plans that MuJoCo did not solve (within the time limit) are left out, and counted in a line.
    """
    unsolved = sorted({r["problem"] for r in rows if not r["planned"]})
    rows = [r for r in rows if r["planned"]]
    lines = []
    if unsolved:
        lines += [f"(left out: {', '.join(unsolved)}, not solved in MuJoCo within the time limit)", ""]
    lines += [
        "| world | loop | calibrated | runs | success | median error cm / deg | replans / execution |",
        "|---|---|---|---|---|---|---|",
    ]
    keys = sorted(
        {(r["perturbed"], r["loop"], r["calibrated"]) for r in rows}, key=lambda k: (k[0], k[1] != "open", k[2])
    )
    for perturbed, loop, calibrated in keys:
        mine = [r for r in rows if (r["perturbed"], r["loop"], r["calibrated"]) == (perturbed, loop, calibrated)]
        wins = sum(r["success"] for r in mine)
        cm = statistics.median(r["translation_error_m"] for r in mine) * 100
        deg = statistics.median(r["rotation_error_deg"] for r in mine)
        replans = statistics.mean(r["replans"] for r in mine)
        lines.append(
            f"| {'PyBullet + perturb' if perturbed else 'PyBullet'} | {loop} | {'yes' if calibrated else 'no'} | "
            f"{len(mine)} | {wins}/{len(mine)} ({wins / len(mine):.0%}) | {cm:.1f} / {deg:.1f} | {replans:.2f} |"
        )
    held = {"nominal": [], "calibrated": []}
    fit_before, fit_after = [], []
    for c in calibration:
        for label in held:
            if isinstance(c["held_out_errors"].get(label), list):
                held[label] += c["held_out_errors"][label]
        fit_before.append((c["fit_before"]["median_cm"], c["fit_before"]["median_deg"]))
        fit_after.append((c["fit_after"]["median_cm"], c["fit_after"]["median_deg"]))
    if calibration:
        lines += ["", "| per-push prediction error, MuJoCo vs PyBullet | pushes | median cm / deg | mean cm / deg |"]
        lines.append("|---|---|---|---|")
        for label, errors in held.items():
            if errors:
                e = np.array(errors)
                medians, means = np.median(e, axis=0), e.mean(axis=0)
                lines.append(
                    f"| held out (closed-loop pushes), {label} model | {len(e)} | "
                    f"{medians[0]:.2f} / {medians[1]:.2f} | {means[0]:.2f} / {means[1]:.2f} |"
                )
        for label, values in (("fitted records, nominal model", fit_before), ("fitted records, calibrated", fit_after)):
            v = np.array(values)
            lines.append(
                f"| {label} (median of the calibrations' medians) | {len(v)} calibrations | "
                f"{np.median(v[:, 0]):.2f} / {np.median(v[:, 1]):.2f} | {v[:, 0].mean():.2f} / {v[:, 1].mean():.2f} |"
            )
    return "\n".join(lines)


def main(
    suite: Path,
    out: Path,
    draws: int = 1,
    first: int = 0,
    only: list[str] | None = None,
    robot: str | None = None,
    perturb: str = "friction=0.3,mass=0.2,com=0.01,pose=0.005",
    loops: tuple[str, ...] = ("open", "closed"),
    calibrate: bool = True,
    time_limit: float = 60.0,
    replan_time: float = 10.0,
    max_evaluations: int = 100,
    workers: int = 1,
) -> None:
    """Args:
    suite: A folder of problem files (.toml), or one problem file.
    out: Where rows.jsonl, calibration.jsonl, records/ and table.md go.
    draws: Plans (seeds) and tables (trials) per problem.
    first: The first draw (to split a run: draws first to first + draws - 1).
    only: These problems of the suite (file names without .toml).
    robot: Plan and execute with this robot instead of the problem's (the table follows its tip's line).
    perturb: The ranges of the perturbed runs (as `execute --perturb`); empty: none.
    loops: Execute open loop, closed loop, or both.
    calibrate: Calibrate from the first execution's records, plan and execute again.
    time_limit: Planning budget [s].
    replan_time: Budget of one replanning in a closed loop [s].
    max_evaluations: The most simulations of the record per calibration.
    workers: (problem, draw) jobs at once, in processes.
    """
    paths = [suite] if suite.suffix == ".toml" else sorted(suite.glob("*.toml"))
    if only:
        paths = [p for p in paths if p.stem in only]
    out.mkdir(parents=True, exist_ok=True)
    settings = Settings(perturb, tuple(loops), calibrate, time_limit, replan_time, max_evaluations, robot, out)
    rows_file, calibration_file = out / "rows.jsonl", out / "calibration.jsonl"
    rows = [json.loads(line) for line in rows_file.open()] if rows_file.exists() else []
    calibration = [json.loads(line) for line in calibration_file.open()] if calibration_file.exists() else []
    done = {(r["problem"], r["draw"]) for r in rows}
    suffix = "" if robot is None else f"-{robot}"
    jobs = [(p, k) for p in paths for k in range(first, first + draws) if (p.stem + suffix, k) not in done]
    with ProcessPoolExecutor(workers) as pool, rows_file.open("a") as rf, calibration_file.open("a") as cf:
        futures = [pool.submit(one, p, k, settings) for p, k in jobs]
        for (path, draw), future in zip(jobs, futures, strict=True):
            try:
                new, fitted = future.result()
            except Exception as err:  # one problem's failure is reported, the others still run
                print(f"{path.stem} draw {draw} failed: {type(err).__name__}: {err}", flush=True)
                continue
            for r in new:
                rf.write(json.dumps(r) + "\n")
                print(
                    f"{r['problem']} draw {r['draw']} {'perturbed ' if r['perturbed'] else ''}{r['loop']}"
                    f"{' calibrated' if r['calibrated'] else ''}: {'ok' if r['success'] else 'MISSED'} "
                    f"{r['translation_error_m'] * 100:.1f} cm / {r['rotation_error_deg']:.1f} deg, "
                    f"{r['replans']} replans, {r['pushes']} pushes",
                    flush=True,
                )
            rf.flush()
            rows += new
            if fitted is not None:
                cf.write(json.dumps(fitted) + "\n")
                cf.flush()
                calibration.append(fitted)
    table = summary(rows, calibration)
    (out / "table.md").write_text(table + "\n", encoding="utf-8")
    print(table)


if __name__ == "__main__":
    tyro.cli(main)
