"""Bad input swept over every key of a problem file and of plan.json, across the commands that read them.

Each case writes one broken file (a non-finite number, a value of the wrong type), runs the command in this
process (`main()`, no subprocess) and asserts what a user must see: exit 2, one `pushplan: error:` line on stderr,
no traceback, nothing written. Each command is given a second mistake that it checks only after reading the file
(a sentinel, e.g. `--workers -1`): were the broken file let through, the error would be the sentinel's, and the
case fails, so no case can start a long run.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import io
import json
import math
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from pushplan.cli import main
from pushplan.config.files import dict_digest
from pushplan.config.planner import PlannerConfig
from pushplan.config.scene import SceneConfig
from pushplan.sim.obstacles import Obstacle

BAD = {
    "nan": math.nan,
    "inf": math.inf,
    "-inf": -math.inf,
    "text": "x",
    "true": True,
    "empty list": [],
    "table": {"a": 1},
    "list with nan": [math.nan],
}
"""Values no setting takes: non-finite numbers and values of the wrong type."""

PROBLEM = {
    "scene": {"object": "box"},
    "start": {"x": 0.0, "y": -0.05},
    "goal": {"x": 0.0, "y": 0.05},
    "planner": {},
    "seed": 0,
    "obstacle": [{"kind": "box", "x": 0.15, "y": 0.15}],
}
"""A good problem file's tables; each case breaks one key of it."""

PROBLEM_KEYS = [
    *(("scene", f.name) for f in dataclasses.fields(SceneConfig) if f.name != "obstacles"),
    *(("planner", f.name) for f in dataclasses.fields(PlannerConfig)),
    *((table, key) for table in ("start", "goal") for key in ("x", "y", "yaw_deg", "face", "symmetry")),
    *(("obstacle", f.name) for f in dataclasses.fields(Obstacle)),
    ("seed", None),
]
"""Every key of a problem file: `(table, key)`; the seed's key is None (it is a top-level value)."""

NO_EVALUATIONS = ("--max-evaluations", "0")
PROBLEM_COMMANDS = {
    "plan": lambda f, d: ["plan", "--problem", f, "--out", d + "/out", "--workers", "-1"],
    "faces": lambda f, d: ["faces", "--problem", f, "--pictures", d + "/faces"],
    "simulate": lambda f, d: ["simulate", "--push=0,0,0.03:0,0,0.03", "--problem", f],
    "robot-sim": lambda f, d: ["robot-sim", f, "--port", "70000"],
    "calibrate": lambda f, d: ["calibrate", d + "/r.jsonl", "--problem", f, "--out", d + "/c.toml", *NO_EVALUATIONS],
    "bench": lambda f, d: ["bench", "--out", d + "/bench", "--suite", d, "--planners", "greedy", "--time-limit", "1"],
}
"""The commands that read a problem file, each with its sentinel; bench checks its own flags first, so it goes
without one: a problem let through would fail the case after a second of planning."""

PLAN_KEYS = [
    *((k,) for k in ("schema", "success", "cost", "goal_distance", "translation_error_m", "rotation_error_deg")),
    *((k,) for k in ("final_pose", "start_pose", "goal_pose", "pushes", "seed", "problem", "problem_digest")),
    *((k,) for k in ("robot", "path", "tree", "stats")),
    *(("pushes", 0, k) for k in ("start", "end", "speed", "periods", "duration_s", "pose", "resting_face", "node")),
    ("pushes", 0, "pose", 3),
    ("pushes", 0, "start", 2),
    ("final_pose", 0),
    ("path", 0),
    *(("tree", k) for k in ("poses", "parents", "iterations", "time_s")),
    ("tree", "poses", 0),
    *(("cost", k) for k in ("pushes", "finger_path_m", "arm_motion_s")),
    *(("stats", k) for k in ("wall_time_s", "sim_steps", "nodes", "stop_reason", "workers", "first_solution_s")),
    *(("problem", "planner", k) for k in ("goal_tolerance_deg", "push_speed", "dt", "settle_time", "pushes")),
    *(("problem", "scene", k) for k in ("object", "friction", "workspace", "timestep", "robot")),
    *(("problem", t, k) for t in ("start", "goal") for k in ("x", "y", "yaw_deg", "face")),
    ("problem", "seed"),
]
"""Keys of plan.json (a path into it); a key of its problem is broken with its digest made anew, so that the
problem's own check has to find it."""

PLAN_COMMANDS = {
    "replay": lambda f, d: ["replay", f, "--video", d + "/v.txt"],
    "execute": lambda f, d: ["execute", f, "--workers", "-1"],
    "plot2d": lambda f, d: ["plot2d", f, "--out", d + "/p.gif"],
    "calibrate": lambda f, d: ["calibrate", d + "/r.jsonl", "--problem", f, "--out", d + "/c.toml", *NO_EVALUATIONS],
    "robot-sim": lambda f, d: ["robot-sim", f, "--port", "70000"],
}
SENTINELS = (
    "(see pushplan",
    "--workers must",
    "--push start and end",
    "--port must",
    "--max-evaluations",
    "--video must",
    "--out must",
)
VALID = {("success", "true"), ("pushes", "empty list"), ("path", "empty list"), ("cost", "table"), ("stats", "table")}
"""Combinations that are good plan.json (a plan of no pushes, extra keys in its stats): not cases."""
STRINGS = {"stop_reason"}
"""plan.json keys whose value is any text: "text" is no case for them."""


def refused(args: list[str], folder: Path) -> None:
    """Run `pushplan ARGS` in this process: assert exit 2, one error line, no traceback, no new file in `folder`."""
    before = sorted(folder.rglob("*"))
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(args)
    lines = [line for line in err.getvalue().splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("pushplan: error: "), (args, code, err.getvalue())
    assert "Traceback" not in err.getvalue() and not any(s in lines[0] for s in SENTINELS), lines[0]
    assert sorted(folder.rglob("*")) == before, "a refused command wrote a file"


def broken_problem(table: str, key: str | None, bad: object) -> str:
    data = copy.deepcopy(PROBLEM)
    if key is None:
        data[table] = bad
    elif table == "obstacle":
        data["obstacle"][0][key] = bad
    else:
        data[table][key] = bad
    return tomli_w.dumps(data)


def broken_plan(good: dict, path: tuple, bad: object) -> str:
    data = copy.deepcopy(good)
    node = data
    for step in path[:-1]:
        node = node[step]
    node[path[-1]] = bad
    if path[0] == "problem":
        with contextlib.suppress(ValueError):  # a digest of NaN cannot be made (nor is needed: JSON has no NaN)
            data["problem_digest"] = dict_digest(data["problem"])
    return json.dumps(data)  # NaN and Infinity as Python writes them


@pytest.fixture(scope="module")
def good_plan(easy_plan, tmp_path_factory):
    folder = tmp_path_factory.mktemp("good")
    easy_plan.save(folder / "plan.json")
    return json.loads((folder / "plan.json").read_text())


def problem_case(tmp: Path, index: int, table: str, key: str | None, bad_name: str, command: str) -> None:
    folder = tmp / f"p{index}"
    folder.mkdir()
    (folder / "p.toml").write_text(broken_problem(table, key, BAD[bad_name]))
    refused(PROBLEM_COMMANDS[command](str(folder / "p.toml"), str(folder)), folder)


def plan_case(tmp: Path, index: int, good: dict, path: tuple, bad_name: str, command: str) -> None:
    folder = tmp / f"j{index}"
    folder.mkdir()
    (folder / "plan.json").write_text(broken_plan(good, path, BAD[bad_name]))
    refused(PLAN_COMMANDS[command](str(folder / "plan.json"), str(folder)), folder)


def test_every_problem_file_key_broken_is_refused_in_one_line(tmp_path):
    """Every key once, its bad value and command taken in turn: 80 cases."""
    names, commands = list(BAD), list(PROBLEM_COMMANDS)
    for i, (table, key) in enumerate(PROBLEM_KEYS):
        problem_case(tmp_path, i, table, key, names[i % len(names)], commands[i % len(commands)])
    assert len(PROBLEM_KEYS) >= 60


def test_every_plan_json_key_broken_is_refused_in_one_line(good_plan, tmp_path):
    """Every key once, with the first bad value that is bad for it, the commands taken in turn."""
    names, commands, count = list(BAD), list(PLAN_COMMANDS), 0
    for i, path in enumerate(PLAN_KEYS):
        name = next(
            n
            for n in names[i % len(names) :] + names
            if (path[-1], n) not in VALID and not (n == "text" and path[-1] in STRINGS)
        )
        plan_case(tmp_path, i, good_plan, path, name, commands[i % len(commands)])
        count += 1
    assert count >= 60


_counter = iter(range(1 << 30))


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    key=st.sampled_from(PROBLEM_KEYS),
    bad=st.sampled_from(sorted(BAD)),
    command=st.sampled_from(sorted(PROBLEM_COMMANDS)),
)
def test_problem_files_broken_anywhere_are_refused_by_every_command(tmp_path, key, bad, command):
    problem_case(tmp_path, next(_counter), *key, bad, command)


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    path=st.sampled_from(PLAN_KEYS), bad=st.sampled_from(sorted(BAD)), command=st.sampled_from(sorted(PLAN_COMMANDS))
)
def test_plan_files_broken_anywhere_are_refused_by_every_command(good_plan, tmp_path, path, bad, command):
    assume((path[-1], bad) not in VALID and not (bad == "text" and path[-1] in STRINGS))
    plan_case(tmp_path, next(_counter), good_plan, path, bad, command)
