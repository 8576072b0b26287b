"""The command line as a user meets it: exit codes, one-line errors, files written or not."""

import json
import subprocess
import sys

import pytest

from conftest import easy_problem, hear_ctrl_c


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pushplan.cli", *args], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def easy_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("problem") / "easy.toml"
    easy_problem().save(path)
    return path


def test_plan_then_replay(easy_file, tmp_path):
    out = tmp_path / "out"
    planned = run("plan", "--problem", str(easy_file), "--out", str(out))
    assert planned.returncode == 0, planned.stderr
    assert "reached the goal" in planned.stdout
    data = json.loads((out / "plan.json").read_text())
    assert data["success"] and data["problem"]["start"]["y"] == -0.06
    replayed = run("replay", str(out / "plan.json"))
    assert replayed.returncode == 0, replayed.stderr
    assert json.loads(replayed.stdout)["agrees"]


def test_budget_ran_out_exits_1_and_still_writes_the_plan(easy_file, tmp_path):
    result = run("plan", "--problem", str(easy_file), "--max-nodes", "2", "--out", str(tmp_path))
    assert result.returncode == 1
    assert json.loads((tmp_path / "plan.json").read_text())["success"] is False


def test_ctrl_c_writes_the_best_plan_so_far(tmp_path):
    import signal
    import time

    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "pushplan.cli",
            "plan",
            "--robot",
            "finger",
            "--goal",
            "0.2,0.25,170,ab",
            "--out",
            str(tmp_path),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=hear_ctrl_c,
    )
    time.sleep(6.0)  # long enough to be planning, far too short to solve this goal
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode in (0, 1), err
    assert "Traceback" not in err
    data = json.loads((tmp_path / "plan.json").read_text())
    if proc.returncode == 1:
        assert data["stats"]["stop_reason"] == "interrupted" and not data["success"]
    else:
        assert data["success"]
    assert run("replay", str(tmp_path / "plan.json")).returncode == 0


def test_a_replay_that_disagrees_exits_1(easy_file, tmp_path):
    assert run("plan", "--problem", str(easy_file), "--out", str(tmp_path)).returncode == 0
    data = json.loads((tmp_path / "plan.json").read_text())
    data["pushes"][0]["periods"] += 3
    (tmp_path / "plan.json").write_text(json.dumps(data))
    assert run("replay", str(tmp_path / "plan.json")).returncode == 1


def test_example_problem_file_loads():
    from pathlib import Path

    from pushplan import Problem

    problem = Problem.load(Path(__file__).parents[1] / "examples" / "default_problem.toml")
    assert problem == Problem()


BAD_PROBLEMS = {
    "not toml": "this is = = not toml",
    "unknown key": "[scene]\ncolour = 'red'\n",
    "unknown object": "[scene]\nobject = 'sphere'\n",
    "nan friction": "[scene]\nfriction = nan\n",
    "negative pushes": "[planner]\npushes = -4\n",
    "negative speed": "[planner]\npush_speed = -0.1\n",
    "off the table": "[start]\nx = 3.0\ny = 0.0\n",
    "unknown face": "[goal]\nx = 0.0\ny = 0.1\nface = 'c'\n",
    "bad size": "[scene]\nobject = 'box'\nsize = [0.1, -0.1, 0.1]\n",
    "string number": "[start]\nx = 'left'\ny = 0.0\n",
    "string in size": "[scene]\nsize = [0.1, 'a', 0.1]\n",
    "scalar size": "[scene]\nsize = 0.1\n",
    "string mass": "[scene]\nmass = 'x'\n",
    "scalar workspace": "[scene]\nworkspace = 1.0\n",
    "tiny push distance": "[planner]\npush_distance = 0.01\n",
    "robust mode": "[planner]\nrobust_mode = 'lucky'\n",
}


@pytest.mark.parametrize("name", sorted(BAD_PROBLEMS))
def test_bad_problem_file_is_one_line_exit_2_and_no_plan(name, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BAD_PROBLEMS[name])
    result = run("plan", "--problem", str(path), "--out", str(tmp_path / "out"))
    assert result.returncode == 2, result.stderr
    assert_one_line_error(result)
    assert not (tmp_path / "out" / "plan.json").exists()


@pytest.mark.parametrize(
    "args",
    [
        ["plan", "--start", "0.9,0,0"],
        ["plan", "--goal", "0,0.1"],
        ["plan", "--goal", "0,0.1,0,z"],
        ["plan", "--start", "nan,0,0"],
        ["plan", "--pushes", "0"],
        ["plan", "--time-limit", "-5"],
        ["plan", "--seed", "-1"],
        ["plan", "--problem", "missing.toml"],
        ["replay", "missing.json"],
        ["simulate", "--push", "0,0,0.05"],
        ["simulate", "--push=-0.2,0,0.0:0.1,0,0.0"],
        ["simulate", "--push=0,0,0.03:0.1,0,0.03", "--object", "box"],
        ["simulate", "--push=-0.2,0,0.03:0.1,0,0.03", "--size", "0.1,0.1"],
        ["simulate", "--push=-0.2,0,0.03:0.1,0,0.03", "--friction", "-1"],
        ["experiment", "--out", "exp", "--trials", "0"],
        ["experiment", "--out", "exp", "--pushes", "0"],
        ["experiment", "--out", "exp", "--time-limit", "nan"],
        ["plots", "."],
        ["execute", "missing.json"],
    ],
)
def test_bad_arguments_are_one_line_exit_2(args, tmp_path):
    result = run(*args, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert_one_line_error(result)
    assert not list(tmp_path.rglob("plan.json"))


def test_replay_renders_frames_and_a_video(easy_file, tmp_path):
    assert run("plan", "--problem", str(easy_file), "--out", str(tmp_path)).returncode == 0
    result = run(
        "replay",
        str(tmp_path / "plan.json"),
        "--frames",
        str(tmp_path / "frames"),
        "--video",
        str(tmp_path / "plan.mp4"),
        "--width",
        "160",
        "--height",
        "120",
    )
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "plan.mp4").stat().st_size > 0 and len(list((tmp_path / "frames").glob("*.png"))) >= 3
    bad = run("replay", str(tmp_path / "plan.json"), "--video", str(tmp_path / "plan.txt"))
    assert bad.returncode == 2
    assert_one_line_error(bad)


def test_execute_writes_execution_json_beside_the_plan(easy_file, tmp_path):
    assert run("plan", "--problem", str(easy_file), "--out", str(tmp_path)).returncode == 0
    result = run("execute", str(tmp_path / "plan.json"), "--trials", "3")
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "execution.json").read_text())
    assert report["trials"] == 3 and report["success_rate"] == 1.0 and report["replans"] == 0
    assert len(report["per_trial"]) == 3
    for bad in ("friction=-0.1", "mass=5", "pose=0.5", "com=x"):
        refused = run("execute", str(tmp_path / "plan.json"), "--perturb", bad)
        assert refused.returncode == 2
        assert_one_line_error(refused)
    assert run("execute", str(tmp_path / "plan.json"), "--trials", "0").returncode == 2


def test_unwritable_output_folder_is_refused_before_planning(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    result = run("plan", "--out", str(blocker / "sub"))
    assert result.returncode == 2
    assert_one_line_error(result)


def test_broken_plan_file_is_refused(easy_file, tmp_path):
    assert run("plan", "--problem", str(easy_file), "--out", str(tmp_path)).returncode == 0
    good = json.loads((tmp_path / "plan.json").read_text())
    short_start = json.loads(json.dumps(good))
    short_start["pushes"][0]["start"] = [0.0, 0.1]
    no_periods = json.loads(json.dumps(good))
    no_periods["pushes"][0]["periods"] = 0
    for text in ("{", "[]", json.dumps({"schema": "other"}), json.dumps(short_start), json.dumps(no_periods)):
        (tmp_path / "plan.json").write_text(text)
        result = run("replay", str(tmp_path / "plan.json"))
        assert result.returncode == 2
        assert_one_line_error(result)


def test_malformed_flags_are_usage_errors_without_traceback():
    for args in (["plan", "--pushes", "many"], ["replay"], ["dance"]):
        result = run(*args)
        assert result.returncode == 2 and "Traceback" not in result.stderr


def assert_one_line_error(result):
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("pushplan: error: "), result.stderr
