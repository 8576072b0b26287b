"""`pushplan bench`: planners x suite problems x repeats, side by side, with a table, a plot and OMPL logs.

Every run is one line of `OUT/results.jsonl` (resumable, as the experiment's), its plan
in `OUT/plans/`. The summary is `OUT/table.md`, `OUT/solved_vs_time.png`, and one OMPL
benchmark log per problem in `OUT/ompl/`, which OMPL's `ompl_benchmark_statistics`
turns into a Planner Arena database.
"""

from __future__ import annotations

import dataclasses
import datetime
import fnmatch
import hashlib
import importlib.metadata
import json
import platform
import socket
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pushplan.config.problem import Problem
from pushplan.errors import PushplanError, did_you_mean
from pushplan.planning.base import StopReason
from pushplan.planning.registry import PLANNERS, plan_with
from pushplan.render.markdown import markdown_table
from pushplan.result.replay import replay
from pushplan.studies.experiments import Executor, Job, failed, run_trials

DEFAULT_SUITE = Path("benchmarks/suite")
REPEAT_SEED_STRIDE = 1000
"""Repeat r of a problem plans with the problem's seed + r times this."""
OMPL_STATUS = (
    "Unknown status",
    "Invalid start",
    "Invalid goal",
    "Unrecognized goal type",
    "Timeout",
    "Approximate solution",
    "Exact solution",
    "Crash",
    "Abort",
    "Infeasible",
)
"""OMPL's PlannerStatus names, in the order of its enum."""


@dataclass(frozen=True)
class BenchConfig:
    """A benchmark: every planner on every problem of the suite, `repeats` times."""

    planners: tuple[str, ...] = tuple(PLANNERS)
    suite: Path = DEFAULT_SUITE
    repeats: int = 3
    time_limit: float = 300.0
    """Budget of every run [s]."""
    only: tuple[str, ...] = ()
    """The suite's problems to run, by name (file stem) or shell pattern (`box-*`); empty: all of them."""

    def validated(self) -> BenchConfig:
        unknown = [p for p in self.planners if p not in PLANNERS]
        if not self.planners or unknown:
            guess = did_you_mean(unknown[0], PLANNERS) if unknown else ""
            raise PushplanError(
                f"unknown planner(s) {', '.join(unknown) or '(none given)'}{guess}; choose from {', '.join(PLANNERS)}"
            )
        if not isinstance(self.repeats, int) or self.repeats < 1:
            raise PushplanError(f"--repeats must be a positive integer, got {self.repeats}")
        if not (self.time_limit > 0 and self.time_limit <= 1e6):
            raise PushplanError(f"--time-limit must be a positive number of seconds, got {self.time_limit}")
        return dataclasses.replace(self, planners=tuple(dict.fromkeys(self.planners)))  # each planner once

    def problems(self) -> dict[str, Problem]:
        """The suite's problems by file stem, validated, with the bench's time limit."""
        if not self.suite.is_dir():
            raise PushplanError(
                f"suite folder not found: {self.suite} (run from the pushplan checkout or pass --suite)"
            )
        files = sorted(self.suite.glob("*.toml"))
        if not files:
            raise PushplanError(f"no problem files (*.toml) in {self.suite}")
        names = [f.stem for f in files]
        for name in self.only:
            if not fnmatch.filter(names, name):
                guess = did_you_mean(name, names) or f"; its problems: {', '.join(names)}"
                raise PushplanError(f"--problems: {self.suite} has no problem {name!r}{guess}")
        problems = {}
        for f in files:
            if self.only and not any(fnmatch.fnmatchcase(f.stem, name) for name in self.only):
                continue
            problem = Problem.load(f)
            planner = dataclasses.replace(problem.planner, time_limit=self.time_limit)
            problems[f.stem] = dataclasses.replace(problem, planner=planner).validated()
            other = [p for p in self.planners if not PLANNERS[p].draws_n]
            if problem.planner.robust and other:
                raise PushplanError(f"{f}: robust push scoring (planner.robust) does not apply to {', '.join(other)}")
        return problems


def run_key(planner: str, problem: str, repeat: int) -> str:
    return f"{planner}--{problem}--r{repeat}"


def run_bench(
    cfg: BenchConfig,
    out: Path,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """Run every (planner, problem, repeat) not yet in `out/results.jsonl`; write the summary; every row."""
    cfg = cfg.validated()
    problems = cfg.problems()
    suite = dataclasses.replace(cfg, only=()).problems()  # the whole suite's: a run of some problems resumes with all
    digest = hashlib.sha256(json.dumps({k: p.to_dict() for k, p in suite.items()}, sort_keys=True).encode())
    settings = {"time_limit": cfg.time_limit, "suite_sha256": digest.hexdigest()}
    jobs = []
    for planner in cfg.planners:
        for name, problem in problems.items():
            for r in range(cfg.repeats):
                seeded = dataclasses.replace(problem, seed=problem.seed + REPEAT_SEED_STRIDE * r)
                key = run_key(planner, name, r)
                jobs.append(Job(key, run_one, (key, planner, name, r, seeded, str(out.resolve() / "plans"))))
    keys = {job.key for job in jobs}
    rows = [row for key, row in run_trials(out, settings, jobs, workers, progress, executor).items() if key in keys]
    write_summary(rows, out, cfg)
    return rows


def run_one(key: str, planner: str, problem_name: str, repeat: int, problem: Problem, plans_dir: str) -> dict[str, Any]:
    """One run: plan on one thread, check the plan by replaying it on a fresh World; its results row."""
    result = plan_with(planner, problem, workers=1)
    s = result.stats
    if s.stop_reason == StopReason.INTERRUPTED:
        raise KeyboardInterrupt  # no result: a rerun plans it again
    result.save(Path(plans_dir) / f"{key}.json")
    return {
        "key": key,
        "planner": planner,
        "problem": problem_name,
        "repeat": repeat,
        "seed": problem.seed,
        "success": result.success,
        "wall_time_s": s.wall_time_s,
        "first_solution_s": s.first_solution_s,
        "improve_s": s.improve_s or 0.0,
        "first_solution_sim_steps": s.first_solution_sim_steps,
        "sim_steps": s.sim_steps,
        "nodes": s.nodes,
        "pushes_simulated": s.pushes_simulated,
        "plan_pushes": len(result.pushes),
        "translation_error_m": result.translation_error_m,
        "rotation_error_deg": result.rotation_error_deg,
        "stop_reason": s.stop_reason,
        "replay_agrees": replay(result).agrees,
    }


def solution_time(row: dict[str, Any]) -> float:
    """Time to the first solution [s] (a row without one: the run's wall time)."""
    first = row.get("first_solution_s")
    return row["wall_time_s"] if first is None else first


def solved(row: dict[str, Any], time_limit: float) -> bool:
    """Did this run reach the goal within the budget? (A planner checks its clock between iterations.)

    Judged by its first solution: an improvement that overran the budget by its last candidate does not undo it.
    """
    return not failed(row) and row["success"] and solution_time(row) <= time_limit


def planner_of(row: dict[str, Any]) -> str:
    return row["key"].split("--")[0]


def summary(rows: list[dict[str, Any]], cfg: BenchConfig) -> list[dict[str, Any]]:
    """One line per planner: success rate and medians (times and pushes over the solved runs).

    A run that raised on every attempt counts as a run, unsolved, and has no other figures.
    """
    lines = []
    for planner in cfg.planners:
        runs = [r for r in rows if planner_of(r) == planner]
        mine = [r for r in runs if not failed(r)]
        if not runs:
            continue
        won = [r for r in mine if solved(r, cfg.time_limit)]
        times = [solution_time(r) for r in won]
        lines.append(
            {
                "planner": planner,
                "runs": len(runs),
                "failed": len(runs) - len(mine),
                "solved": len(won),
                "success_rate": len(won) / len(runs),
                "median_time_s": _stat(np.median, times),
                "p90_time_s": _stat(lambda t: np.percentile(t, 90), times),
                "median_sim_steps": _stat(np.median, [r["sim_steps"] for r in mine]),
                "median_pushes": _stat(np.median, [r["plan_pushes"] for r in won]),
                "median_translation_error_cm": _stat(np.median, [100 * r["translation_error_m"] for r in mine]),
                "median_rotation_error_deg": _stat(np.median, [r["rotation_error_deg"] for r in mine]),
                "replays_exact": all(r["replay_agrees"] for r in mine),
            }
        )
    return lines


def head_to_head(rows: list[dict[str, Any]], ours: str, other: str, time_limit: float) -> dict[str, Any] | None:
    """Median time of `ours` and `other` over the (problem, repeat) runs both solved, and their ratio."""
    times = {(r["planner"], r["problem"], r["repeat"]): solution_time(r) for r in rows if solved(r, time_limit)}
    both = [(t, times[(other, p, k)]) for (name, p, k), t in times.items() if name == ours and (other, p, k) in times]
    if not both:
        return None
    a, b = float(np.median([x for x, _ in both])), float(np.median([y for _, y in both]))
    return {"planner": other, "runs_both_solved": len(both), "ours_s": a, "theirs_s": b, "ratio": b / a}


def summary_markdown(lines: list[dict[str, Any]]) -> str:
    """`summary`'s lines as a Markdown table, each line ended."""
    head = (
        "planner",
        "solved",
        "median time [s]",
        "p90 time [s]",
        "median sim steps",
        "median pushes",
        "median error [cm / deg]",
        "replays exact",
    )
    rows = (
        (
            x["planner"],
            f"{x['solved']}/{x['runs']} ({x['success_rate']:.0%})",
            _fmt(x["median_time_s"]),
            _fmt(x["p90_time_s"]),
            _fmt(x["median_sim_steps"], 0),
            _fmt(x["median_pushes"], 0),
            f"{_fmt(x['median_translation_error_cm'])} / {_fmt(x['median_rotation_error_deg'])}",
            "yes" if x["replays_exact"] else "NO",
        )
        for x in lines
    )
    return markdown_table(head, rows) + "\n"


def write_summary(rows: list[dict[str, Any]], out: Path, cfg: BenchConfig) -> Path:
    """OUT/table.md (the table, head-to-head timings, per-problem successes), the plot and the OMPL logs."""
    broken = [r for r in rows if failed(r)]
    text = [
        f"# Benchmark: {len(rows)} runs, {cfg.time_limit:g} s budget each\n\n",
        summary_markdown(summary(rows, cfg)),
        "\nSolved: reached the goal within the budget. Times and pushes are over the solved runs;",
        " sim steps and errors over all runs.\n",
    ]
    if broken:
        text.append(f"\n{len(broken)} runs raised on every attempt (unsolved here; a rerun tries them again):\n")
        text += [f"- {r['key']}: {r['error']}\n" for r in broken]
    rows = [r for r in rows if not failed(r)]
    if "two-level" in cfg.planners:
        text.append("\n## two-level against each planner, on the runs both solved\n\n")
        for other in cfg.planners:
            h = head_to_head(rows, "two-level", other, cfg.time_limit) if other != "two-level" else None
            if h is not None:
                text.append(
                    f"- {other}: {h['runs_both_solved']} runs, median {h['ours_s']:.1f} s (two-level) vs "
                    f"{h['theirs_s']:.1f} s: {h['ratio']:.2f}x\n"
                )
    text.append("\n## Solved runs per problem\n\n| problem | " + " | ".join(cfg.planners) + " |\n")
    text.append("|---" * (len(cfg.planners) + 1) + "|\n")
    for problem in sorted({r["problem"] for r in rows}):
        counts = []
        for planner in cfg.planners:
            mine = [r for r in rows if r["problem"] == problem and r["planner"] == planner]
            counts.append(f"{sum(solved(r, cfg.time_limit) for r in mine)}/{len(mine)}")
        text.append(f"| {problem} | " + " | ".join(counts) + " |\n")
    table = out / "table.md"
    table.write_text("".join(text))
    if rows:
        plot_solved_vs_time(rows, cfg, out / "solved_vs_time.png")
    write_ompl_logs(rows, cfg, out / "ompl")
    return table


def plot_solved_vs_time(rows: list[dict[str, Any]], cfg: BenchConfig, path: Path) -> None:
    """Fraction of runs solved within t, against t, one line per planner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    for planner in cfg.planners:
        mine = [r for r in rows if r["planner"] == planner]
        if not mine:
            continue
        times = np.sort([solution_time(r) for r in mine if solved(r, cfg.time_limit)])
        t = np.concatenate([[0.0], times, [cfg.time_limit]])
        fraction = np.concatenate([[0], np.arange(1, len(times) + 1), [len(times)]]) / len(mine)
        ax.step(t, fraction, where="post", label=planner)
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xlim(0, cfg.time_limit)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("fraction of runs solved")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=150)
    plt.close(fig)


def write_ompl_logs(rows: list[dict[str, Any]], cfg: BenchConfig, folder: Path) -> list[Path]:
    """One OMPL benchmark log per problem (the format of `ompl::tools::Benchmark`); the files written."""
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("*.log"):
        old.unlink()  # of problems no longer in the results

    def status(row: dict[str, Any]) -> int:
        if solved(row, cfg.time_limit):
            return OMPL_STATUS.index("Exact solution")
        return OMPL_STATUS.index("Approximate solution" if row["plan_pushes"] > 0 else "Timeout")

    # "solved" is an exact solution (the goal tolerance met) within the budget; the best
    # plan of an unsolved run is an "approximate solution" if it has any push.
    properties = [
        ("time", "REAL", lambda r: r["wall_time_s"]),
        ("solved", "BOOLEAN", lambda r: int(solved(r, cfg.time_limit))),
        ("status", "ENUM", status),
        ("approximate solution", "BOOLEAN", lambda r: int(not solved(r, cfg.time_limit) and r["plan_pushes"] > 0)),
        ("solution length", "REAL", lambda r: r["plan_pushes"]),
        ("graph states", "INTEGER", lambda r: r["nodes"]),
        ("simulated steps", "INTEGER", lambda r: r["sim_steps"]),
        ("pushes simulated", "INTEGER", lambda r: r["pushes_simulated"]),
        ("translation error", "REAL", lambda r: r["translation_error_m"]),
        ("rotation error", "REAL", lambda r: r["rotation_error_deg"]),
    ]
    host, now, written = socket.gethostname(), datetime.datetime.now().strftime("%Y-%m-%d %H:%M:%S"), []
    version = importlib.metadata.version("pushplan")
    for problem in sorted({r["problem"] for r in rows}):
        mine = [r for r in rows if r["problem"] == problem]
        planners = [p for p in cfg.planners if any(r["planner"] == p for r in mine)]
        lines = [
            f"pushplan version {version}",
            f"Experiment {problem}",
            "0 experiment properties",
            f"Running on {host}",
            f"Starting at {now}",
            "<<<|",
            f"push planning problem {problem} of {cfg.suite}",
            "|>>>",
            "<<<|",
            platform.processor() or platform.machine(),
            "|>>>",
            f"{min(r['seed'] for r in mine)} is the random seed",
            f"{cfg.time_limit:g} seconds per run",
            "0 MB per run",
            f"{max(sum(r['planner'] == p for r in mine) for p in planners)} runs per planner",
            f"{sum(r['wall_time_s'] for r in mine):.3f} seconds spent to collect the data",
            "1 enum types",
            "status|" + "|".join(OMPL_STATUS),
            f"{len(planners)} planners",
        ]
        for planner in planners:
            runs = sorted((r for r in mine if r["planner"] == planner), key=lambda r: r["repeat"])
            lines += [planner, "0 common properties", f"{len(properties)} properties for each run"]
            lines += [f"{name} {kind}" for name, kind, _ in properties]
            lines.append(f"{len(runs)} runs")
            lines += ["".join(f"{value(r)}; " for _, _, value in properties) for r in runs]
            lines.append(".")
        path = folder / f"{problem}.log"
        path.write_text("\n".join(lines) + "\n")
        written.append(path)
    return written


def _stat(fn: Callable, values: list) -> float | None:
    return float(fn(values)) if values else None


def _fmt(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"
