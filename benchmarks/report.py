"""Rerun the headline benchmarks with today's code and write docs/results.md.

    python benchmarks/report.py --scale quick|full [--out runs/report] [--only suite clutter ...]

Each section of the page is one `Section` of `SECTIONS`: what it shows, the command it runs at each scale (the
existing entry points: `pushplan bench`, `pushplan experiment`, the scripts of benchmarks/), and how that
command's output becomes markdown. The page gives every table with its command, the date, the commit, the MuJoCo
version and the machine. `quick` picks small repeats and budgets (about a quarter of an hour on a 2-core
machine); `full` the settings of the published figures (hours). With `--only`, the sections named are run and
the page keeps the others as they were. A new benchmark is one more `Section` in the list.
"""

from __future__ import annotations

import datetime
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import tyro

ROOT = Path(__file__).resolve().parents[1]
Scale = Literal["quick", "full", "smoke"]
"""`smoke` (not for the page: a check that every section runs end to end, in a minute or two) ..."""


@dataclass(frozen=True)
class Run:
    """One command of a section: its words as a reader types them (`pushplan ...`, `python benchmarks/...`)."""

    words: tuple[str, ...]
    label: str = ""
    """What this command is within its section (a robot, a suite); '' for a section's only command."""

    def argv(self) -> list[str]:
        """The command as run here: with this interpreter, so that it plans with the code beside this script."""
        head, *rest = self.words
        if head == "pushplan":
            return [sys.executable, "-m", "pushplan.cli", *rest]
        return [sys.executable, *rest] if head == "python" else list(self.words)


@dataclass(frozen=True)
class Section:
    """One table of the results page."""

    name: str
    """Its name for `--only`."""
    title: str
    about: str
    """What the table shows and how to read it (markdown)."""
    runs: Callable[[Scale, Path], list[Run]]
    """The commands for a scale, writing under the folder given."""
    result: Callable[[list[tuple[Run, str]], Path], str]
    """Markdown from each command with what it printed, and the folder."""


def _scaled(scale: Scale, quick: dict, full: dict, smoke: dict) -> dict:
    return {"quick": quick, "full": full, "smoke": smoke}[scale]


def _subset(folder: Path, suite: str, names: list[str]) -> str:
    """A suite of a few of `suite`'s problems (the smoke scale's), copied into `folder`; its path."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        shutil.copy(ROOT / suite / f"{name}.toml", folder)
    return str(folder)


def _bench_runs(suite: str, smoke_problem: str, **full: str) -> Callable[[Scale, Path], list[Run]]:
    def runs(scale: Scale, out: Path) -> list[Run]:
        opts = _scaled(
            scale,
            quick={"planners": "two-level", "repeats": "1", "time-limit": "20"},
            full={"repeats": "3", **full},
            smoke={"planners": "two-level", "repeats": "1", "time-limit": "5"},
        )
        where = _subset(out / "smoke-suite", suite, [smoke_problem]) if scale == "smoke" else suite
        flags = [w for k, v in opts.items() for w in (f"--{k}", v)]
        return [Run(("pushplan", "bench", "--out", str(out), "--suite", where, *flags, "--workers", "2"))]

    return runs


def _bench_table(done: list[tuple[Run, str]], out: Path) -> str:
    table = (out / "table.md").read_text().splitlines()
    body = [("###" + line[1:]) if line.startswith("## ") else line for line in table if not line.startswith("# ")]
    return "\n".join(body).strip()


def _flip_runs(scale: Scale, out: Path) -> list[Run]:
    opts = _scaled(
        scale,
        quick={"seeds": "2", "time-limit": "30"},
        full={"seeds": "10", "time-limit": "300"},
        smoke={"seeds": "1", "time-limit": "5"},
    )
    robots = ["finger"] if scale == "smoke" else ["finger", "katana", "panda"]
    flags = [w for k, v in opts.items() for w in (f"--{k}", v)]
    return [
        Run(("python", "benchmarks/default_problem.py", "--robot", r, *flags, "--workers", "2"), label=r)
        for r in robots
    ]


FLIP_COLUMNS = {
    "solved": r"success: (\S+)",
    "first solution, median [s]": r"time to the first solution: median (\S+) s",
    "in all, median [s]": r"wall time in all: median (\S+) s",
    "pushes, median": r"pushes in plan: median (\S+)",
    "finger path, median [m]": r"finger path: median (\S+) m",
    "motion time, median [s]": r"motion time of the plan: median (\S+) s",
}
"""The columns of the default flips' table, read from `default_problem.py`'s summary lines."""


def _flip_table(done: list[tuple[Run, str]], out: Path) -> str:
    rows = ["| robot | " + " | ".join(FLIP_COLUMNS) + " |", "|---" * (len(FLIP_COLUMNS) + 1) + "|"]
    for run, printed in done:
        cells = [(m.group(1) if (m := re.search(p, printed)) else "?") for p in FLIP_COLUMNS.values()]
        rows.append(f"| {run.label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _experiment_runs(scale: Scale, out: Path) -> list[Run]:
    opts = _scaled(
        scale,
        quick={"trials": "2", "time-limit": "60"},
        full={"trials": "10", "time-limit": "120"},
        smoke={"pushes": "4", "trials": "1", "time-limit": "10"},
    )
    flags = [w for k, v in opts.items() for w in (f"--{k}", v)]
    return [Run(("pushplan", "experiment", "--out", str(out), *flags, "--workers", "2"))]


def _printed_table(done: list[tuple[Run, str]], out: Path) -> str:
    """The markdown table the command printed (its lines that start with `|`)."""
    return "\n".join(line for _, printed in done for line in printed.splitlines() if line.startswith("|"))


def _robustness_runs(scale: Scale, out: Path) -> list[Run]:
    opts = _scaled(
        scale,
        quick={"drift-only": None, "problems": "4", "draws": "10", "time-limit": "20"},
        full={"problems": "10", "executions": "20", "time-limit": "120"},
        smoke={"drift-only": None, "problems": "1", "draws": "2", "time-limit": "5"},
    )
    flags = [w for k, v in opts.items() for w in ((f"--{k}",) if v is None else (f"--{k}", v))]
    return [Run(("python", "benchmarks/robustness.py", *flags, "--workers", "2"))]


def _summary_lines(done: list[tuple[Run, str]], out: Path) -> str:
    """What the command printed after its per-problem rows (its summary), as text."""
    text = done[-1][1].strip().splitlines()
    start = next((i for i, line in enumerate(text) if line.startswith(("plan ", "mode "))), max(len(text) - 12, 0))
    return "```text\n" + "\n".join(text[start:]) + "\n```"


def _pusht_runs(scale: Scale, out: Path) -> list[Run]:
    episodes = _scaled(scale, quick="10", full="50", smoke="1")
    return [Run(("python", "benchmarks/pusht.py", "--episodes", episodes, "--first-seed", "0", "--out", str(out)))]


SECTIONS: list[Section] = [
    Section(
        "suite",
        "The benchmark suite",
        "The planners on `benchmarks/suite/` (22 problems on the open table: slides, turns, tips and flips of the "
        "box and the polyflap), with the finger. Times are to the first solution, pushes those of the final "
        "(improved) plan.",
        _bench_runs("benchmarks/suite", "box-01-slide-5cm"),
        _bench_table,
    ),
    Section(
        "clutter",
        "The clutter suite",
        "The planners among walls, fixtures and movable obstacles (`benchmarks/clutter/`, 13 problems: "
        "[Obstacles](obstacles.md#the-clutter-suite)).",
        _bench_runs("benchmarks/clutter", "clutter-09-cylinders-5", **{"time-limit": "120"}),
        _bench_table,
    ),
    Section(
        "flips",
        "The default flip with each robot",
        "The paper's example (the polyflap moved 28 cm and flipped onto its other flange) with the default "
        "planner, one row per robot, over seeds 0, 1, ...: the motion time is the arm's approach, push and "
        "retreat trajectories summed (the finger: its pushes).",
        _flip_runs,
        _flip_table,
    ),
    Section(
        "experiment",
        "The paper's experiment",
        "Section III of the paper: the flip with the paper's planner (`two-level-paper`), for N = 4, 8 and 12 "
        "pushes per iteration.",
        _experiment_runs,
        _printed_table,
    ),
    Section(
        "robustness",
        "Plans on a wrong model",
        "Plans executed on perturbed worlds (friction +-30%, mass +-20%, centre of mass within 1 cm, start "
        "within 5 mm and 5 mrad). Quick: how often a push of a plain and of a robust (K = 4) plan drifts more "
        "than 1 cm or 5 degrees from its prediction; full: success of open loop, closed loop and robust + "
        "closed loop execution.",
        _robustness_runs,
        _summary_lines,
    ),
    Section(
        "pusht",
        "Push-T, judged by gym-pusht",
        "gym-pusht's env as the table ([Push-T](pusht.md)): episodes `env.reset(seed=k)` from k = 0, each planned "
        "on the planar model and executed closed loop for at most 300 env steps; success is the env's own "
        "`is_success` (coverage above 0.95). Diffusion Policy, for comparison: 63.8% over 500 episodes (LeRobot).",
        _pusht_runs,
        _printed_table,
    ),
]
"""The page's sections, in its order."""


def _git(*args: str) -> str:
    done = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=False)
    return done.stdout.strip() if done.returncode == 0 else "unknown"


def provenance() -> str:
    """The commit, the MuJoCo version and the machine, as one line."""
    import mujoco

    # The page this run writes is not a change to the code it ran.
    changed = _git("status", "--porcelain", "--untracked-files=no", "--", ".", ":!docs/results.md")
    dirty = " (with uncommitted changes)" if changed else ""
    cpu = next(
        (
            line.split(":", 1)[1].strip()
            for line in _read("/proc/cpuinfo").splitlines()
            if line.startswith("model name")
        ),
        platform.processor() or platform.machine(),
    )
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    return (
        f"commit `{_git('rev-parse', '--short', 'HEAD')}`{dirty}, MuJoCo {mujoco.__version__}, "
        f"Python {platform.python_version()}, {os.cpu_count()} cores ({cpu}), load average {load} at the start"
    )


def _read(path: str) -> str:
    try:
        return Path(path).read_text()
    except OSError:
        return ""


def run_section(section: Section, scale: Scale, out: Path) -> str:
    """Run the section's commands, echoing what they print, and return its part of the page."""
    folder = out / section.name
    shutil.rmtree(folder, ignore_errors=True)  # results files resume: a stale one would be read as today's
    folder.mkdir(parents=True)
    named = Path(os.path.relpath(folder, ROOT)) if folder.is_relative_to(ROOT) else folder  # as a reader types it
    runs, done = section.runs(scale, named), []
    when = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    where, started = provenance(), time.monotonic()
    for run in runs:
        print(f"$ {shlex.join(run.words)}", flush=True)
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT / "src"), os.environ.get("PYTHONPATH")])),
        }
        proc = subprocess.Popen(run.argv(), cwd=ROOT, stdout=subprocess.PIPE, text=True, env=env)
        lines = []
        for line in proc.stdout:
            print(line, end="", flush=True)
            lines.append(line)
        if proc.wait() not in (0, 1):  # 1: some run missed its goal or failed, which the table shows
            raise SystemExit(f"report: {shlex.join(run.words)} exited with {proc.returncode}")
        done.append((run, "".join(lines)))
    seconds = time.monotonic() - started
    commands = "\n".join(shlex.join(r.words) for r in runs)
    return "\n".join(
        [
            f"<!-- section: {section.name} -->",
            f"## {section.title}",
            "",
            section.about,
            "",
            f"```bash\n{commands}\n```",
            "",
            f"Made by `python benchmarks/report.py --scale {scale}` on {when} in {seconds / 60:.1f} min; {where}.",
            "",
            *(
                ["!!! warning", "    The smoke scale checks that this section runs: its figures mean nothing.", ""]
                if scale == "smoke"
                else []
            ),
            section.result(done, folder),
            f"<!-- end: {section.name} -->",
        ]
    )


def kept_sections(page: Path) -> dict[str, str]:
    """The sections of an existing page, by name."""
    text = page.read_text() if page.exists() else ""
    found = re.finditer(r"<!-- section: (\S+) -->.*?<!-- end: \1 -->", text, flags=re.S)
    return {m.group(1): m.group(0) for m in found}


def main(
    scale: Scale,
    out: Path = Path("runs/report"),
    page: Path = ROOT / "docs" / "results.md",
    only: tuple[str, ...] = (),
) -> None:
    """Args:
    scale: quick: small repeats and budgets (about a quarter of an hour on 2 cores); full: the published settings.
    out: Folder for the runs' own outputs (results files, plans, figures).
    page: The results page written.
    only: Run just these sections (by name); the page keeps the others as they were.
    """
    names = [s.name for s in SECTIONS]
    unknown = sorted(set(only) - set(names))
    if unknown:
        raise SystemExit(f"report: unknown section {unknown[0]!r}; sections: {', '.join(names)}")
    sections = kept_sections(page)
    for section in SECTIONS:
        if not only or section.name in only:
            sections[section.name] = run_section(section, scale, out.resolve() / scale)
            write_page(page, [sections[n] for n in names if n in sections])  # what is done is kept, come what may


HEAD = (
    "# Results\n\n"
    "Written by `python benchmarks/report.py --scale quick` (or `full`), which reruns the headline benchmarks with the "
    "code it is run from. Every section says the command that made its table, at which scale, when, and on which "
    "commit, MuJoCo version and machine. Timings depend on the machine and what else ran on it: compare medians and "
    "ratios within a table, and success, pushes and simulated steps across tables. [Benchmarks](benchmarks.md) says "
    "what each command measures and how to run it at other settings."
)


def write_page(page: Path, sections: list[str]) -> None:
    page.write_text("\n\n".join([HEAD, *sections]) + "\n")
    print(f"wrote {page}", flush=True)


if __name__ == "__main__":
    tyro.cli(main)
