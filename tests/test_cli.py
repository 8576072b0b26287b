"""The command line as a user meets it: exit codes, one-line errors, files written or not.

Most run `pushplan.cli.main` in this process (`inprocess.pushplan`); what needs a process of its own (Ctrl-C,
a closed pipe, what loads before the command) runs the console script's entry point in a child.
"""

import json
import os
import re
import subprocess
import sys

import pytest

from conftest import easy_problem, hear_ctrl_c
from inprocess import pushplan as run
from pushplan.cli import COMMANDS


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
    # For people: one rounded line, no float noise such as 4.7e-18.
    assert f"replayed {len(data['pushes'])} pushes" in replayed.stdout and "agrees with the plan" in replayed.stdout
    assert not re.search(r"\de-\d\d", replayed.stdout) and len(replayed.stdout.splitlines()) == 1
    assert json.loads(run("replay", str(out / "plan.json"), "--json").stdout)["agrees"]


def test_budget_ran_out_exits_1_and_still_writes_the_plan(easy_file, tmp_path):
    no_greedy = ("--planner.greedy-start", "0")  # greedy's first push alone might reach the goal
    result = run("plan", "--problem", str(easy_file), "--max-nodes", "2", *no_greedy, "--out", str(tmp_path))
    assert result.returncode == 1
    assert json.loads((tmp_path / "plan.json").read_text())["success"] is False
    assert "did not reach the goal" in result.stdout and "tolerance 2 cm and 10 deg" in result.stdout


def test_flags_override_only_what_they_name_in_the_problem_file(easy_file, tmp_path):
    result = run(
        "plan", "--problem", str(easy_file), "--max-nodes", "2", "--planner.goal-tolerance-m", "0.03",
        "--scene.friction=0.6", "--out", str(tmp_path),
    )  # fmt: skip
    assert result.returncode in (0, 1), result.stderr
    problem = json.loads((tmp_path / "plan.json").read_text())["problem"]
    assert problem["planner"]["max_nodes"] == 2 and problem["planner"]["goal_tolerance_m"] == 0.03
    assert problem["scene"]["friction"] == 0.6
    # What no flag named stays as the file has it.
    assert problem["planner"]["max_iterations"] == 80 and problem["start"]["y"] == -0.06
    assert problem["scene"]["robot"] == "finger"


def test_a_box_problem_with_no_faces_plans(tmp_path):
    """Faces left out rest the object on its first stable face, at the start and the goal alike."""
    path = tmp_path / "box.toml"
    path.write_text('[scene]\nobject = "box"\n')
    planned = run("plan", "--problem", str(path), "--out", str(tmp_path))
    assert planned.returncode == 0, planned.stderr
    data = json.loads((tmp_path / "plan.json").read_text())
    assert data["success"] and "face" not in data["problem"]["start"] and "face" not in data["problem"]["goal"]
    assert data["pushes"][-1]["resting_face"] == "-z"
    assert run("replay", str(tmp_path / "plan.json")).returncode == 0


def test_plan_help_shows_every_setting_with_its_real_default(tmp_path):
    from pushplan import PlannerConfig, SceneConfig
    from pushplan.config.files import shipped_problems

    shown = run("plan", "--help").stdout
    for config, table in ((PlannerConfig, "planner"), (SceneConfig, "scene")):
        for name in config.__dataclass_fields__:
            if name != "obstacles":  # [[obstacle]] tables: flags for each obstacle of a problem file
                assert f"--{table}.{name.replace('_', '-')}" in shown
    for flag, default in (("--pushes INT", "8"), ("--time-limit FLOAT", "300.0"), ("--max-nodes INT", "20000")):
        assert flag in shown and f"(default: {default})" in shown
    assert "(default: None)" not in shown.split("planner options")[1]  # no planner setting hides its default
    assert "(default: katana)" in shown  # the robot of `pushplan plan` without a problem file
    # With a problem file the defaults shown are the file's; a shipped problem is named from anywhere.
    (tmp_path / "few.toml").write_text("[planner]\npushes = 4\n")
    assert "(default: 4)" in run("plan", "--problem", str(tmp_path / "few.toml"), "--help").stdout
    assert "(default: box)" in run("plan", "--problem", "box", "--help", cwd=tmp_path).stdout
    # --problem names every problem that ships with pushplan.
    problem_help = re.sub(r"[│\s]+", " ", shown).split("--problem", 1)[1].split("--start", 1)[0]
    assert all(re.search(rf"\b{name}\b", problem_help) for name in shipped_problems()), problem_help


def _ctrl_c(tmp_path, args, delay=None, code=""):
    """`pushplan plan --robot finger ARGS` as the console script runs it, Ctrl-C after `delay` [s] (or sent by
    `code`, run in the child first); (stdout, stderr, exit code, plan.json)."""
    import signal
    import time

    script = f"import sys\n{code}\nfrom pushplan.__main__ import main\nsys.exit(main())"
    args = ["plan", "--robot", "finger", "--workers", "1", "--out", str(tmp_path), *args]
    proc = subprocess.Popen(
        [sys.executable, "-c", script, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=hear_ctrl_c,
    )
    if delay is not None:
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    return out, err, proc.returncode, json.loads((tmp_path / "plan.json").read_text())


@pytest.mark.parametrize("delay", [1.0, 5.0])
def test_ctrl_c_at_any_moment_writes_the_best_plan_so_far_and_says_interrupted(tmp_path, delay):
    # At 1 s the command is still loading or setting up (its plan: the start); at 5 s it is planning.
    out, err, code, data = _ctrl_c(tmp_path, ["--goal", "0.2,0.25,170,ab"], delay)
    assert code == 130 and "Traceback" not in err, err
    assert "interrupted" in out and data["stats"]["stop_reason"] == "interrupted" and not data["success"]
    assert run("replay", str(tmp_path / "plan.json")).returncode == 0


def test_ctrl_c_while_shortening_stops_it_at_once_with_the_plan_as_far_as_shortened(tmp_path):
    # Ctrl-C at the second change tried: the first is kept or not, whole; nothing more is tried.
    code = (
        "import os, signal\n"
        "from pushplan.planning import improve\n"
        "real, tries = improve._try_change, []\n"
        "def trying(*args):\n"
        "    tries.append(1)\n"
        "    if len(tries) == 2:\n"
        "        os.kill(os.getpid(), signal.SIGINT)\n"
        "    return real(*args)\n"
        "improve._try_change = trying\n"
    )
    out, err, code, data = _ctrl_c(tmp_path, ["--planner", "greedy"], code=code)
    assert code == 130 and "Traceback" not in err, err
    assert out.startswith("interrupted: reached the goal") and data["success"]
    assert data["stats"]["stop_reason"] == "interrupted" and data["stats"]["improve_tries"] == 2
    assert run("replay", str(tmp_path / "plan.json")).returncode == 0


LOADING_CTRL_C = """
import atexit, os, signal, sys

class CtrlCAtNumpy:  # Ctrl-C as the command's module starts loading numpy (MuJoCo and the rest after it)
    def find_spec(self, name, path=None, target=None):
        if name == "numpy":
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)

sys.meta_path.insert(0, CtrlCAtNumpy())
atexit.register(lambda: print("mujoco loaded" if "mujoco" in sys.modules else "mujoco not loaded"))
from pushplan.__main__ import main
sys.exit(main())
"""


def test_ctrl_c_while_a_command_loads_exits_at_once(tmp_path):
    child = subprocess.run(
        [sys.executable, "-c", LOADING_CTRL_C, "replay", str(tmp_path / "plan.json")],
        capture_output=True,
        text=True,
        preexec_fn=hear_ctrl_c,
        timeout=60,
    )
    assert child.returncode == 130 and child.stderr == "pushplan: interrupted\n", child.stderr
    assert child.stdout == "mujoco not loaded\n"  # it did not wait for the imports to end


def test_the_overview_loads_no_command():
    code = (
        "import os, sys\nfrom pushplan.cli import main\nsys.stdout = open(os.devnull, 'w')\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "print(*sorted(m for m in sys.modules if m.split('.')[0] in ('pushplan', 'mujoco', 'mink', 'scipy', 'numpy',"
        " 'tyro')), file=sys.__stdout__)"
    )
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert child.returncode == 0, child.stderr
    assert set(child.stdout.split()) <= {
        "pushplan",
        "pushplan.cli",
        "pushplan.cli.commands",
        "pushplan.errors",
    }  # no tyro
    # ... and it names every command with what it does.
    overview = run("--help").stdout
    assert all(f"  {name} " in overview for name in COMMANDS) and "Plan pushes from start to goal" in overview


def test_a_replay_that_disagrees_exits_1(easy_file, tmp_path):
    assert run("plan", "--problem", str(easy_file), "--out", str(tmp_path)).returncode == 0
    data = json.loads((tmp_path / "plan.json").read_text())
    data["pushes"][0]["periods"] += 3
    (tmp_path / "plan.json").write_text(json.dumps(data))
    assert run("replay", str(tmp_path / "plan.json")).returncode == 1


def test_shipped_problem_files_load():
    from pushplan import Problem, SceneConfig, World
    from pushplan.config.files import shipped_problems
    from pushplan.config.problem import parse_placement

    assert Problem.load("default") == Problem()  # the file lists the default problem
    assert Problem().start.face == "a" and Problem().goal.face == "b"  # the paper's flip
    box = Problem(scene=SceneConfig(object="box")).validated()
    assert box.start.face is None and box.goal.face is None  # the box's first stable face, both
    assert World(box.scene).resting_face(World(box.scene).placement_pose(box.goal)) == "-z"
    # A placement typed without a face: the polyflap on a, the cylinder standing on its bottom.
    for kind, face in (("polyflap", "a"), ("cylinder", "bottom")):
        scene = SceneConfig(object=kind)
        given = Problem(
            scene=scene, start=parse_placement("0,-0.1,0", "start"), goal=parse_placement("0,0.1,30", "goal")
        )
        world = World(given.validated().scene)
        assert [world.resting_face(world.placement_pose(p)) for p in (given.start, given.goal)] == [face, face]
    for name in shipped_problems():
        Problem.load(name).validated()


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
    "nan com offset": "[scene]\nobject = 'box'\ncom_offset = [nan, 0.0, 0.0]\n",
    "com offset outside the box": "[scene]\nobject = 'box'\ncom_offset = [0.0, 0.051, 0.0]\n",
    "two-number com offset": "[scene]\ncom_offset = [0.01, 0.0]\n",
    "zero improve patience": "[planner]\nimprove_patience = 0\n",
    "fractional greedy start": "[planner]\ngreedy_start = 2.5\n",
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
        ["plan", "--foo"],
        ["plan", "--pushes", "many"],
        ["plan", "--robot", "arm"],
        ["plan", "--scene.size", "0.1,0.1"],
        ["plan", "--seed"],
        ["dance"],
        [],
        ["replay"],
        ["replay", "--camera.lookat", "0,0"],
    ],
)
def test_bad_arguments_are_one_line_exit_2(args, tmp_path):
    result = run(*args, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert_one_line_error(result)
    assert not list(tmp_path.rglob("plan.json"))


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["plan", "--time-limit", "-5"], "--time-limit must be a number above 0"),
        (["plan", "--planner.time-limit", "-5"], "--planner.time-limit must be"),
        (["plan", "--start", "0,0,0,z"], "--start 'z' is not a face of the polyflap"),
        (
            ["plan", "--scene.com-offset", "0,0,0.2"],
            "--scene.com-offset must be 3 finite numbers dx, dy, dz [m] inside",
        ),
        (["plan", "--foo"], "unknown option --foo"),
        (["plan", "--pushes", "many"], "--pushes must be an integer, got 'many'"),
        (["plan", "--planner", "ompl-rrt", "--view"], "--view cannot watch the ompl-rrt planner"),
        (["simulate", "--push=-0.2,0,0.03:0.1,0,0.03", "--speed", "-0.1"], "--speed must be a number above 0"),
        (["simulate", "--push=-0.2,0,0.03:0.1,0,0.03", "--object", "box", "--face", "a"], "--face 'a' is not a face"),
    ],
)
def test_errors_name_what_the_user_typed(args, named, tmp_path):
    result = run(*args, cwd=tmp_path)
    assert result.returncode == 2
    assert_one_line_error(result)
    assert named in result.stderr and "10000000.0" not in result.stderr


def test_a_bad_setting_in_a_problem_file_names_the_file(tmp_path):
    path = tmp_path / "wrong.toml"
    path.write_text("[goal]\nx = 0.0\ny = 0.1\nface = 'c'\n")
    result = run("plan", "--problem", str(path))
    assert result.returncode == 2
    assert f"{path}: goal.face 'c' is not a face of the polyflap" in result.stderr


def test_a_bad_com_offset_in_a_problem_file_names_the_file_and_the_key(tmp_path):
    path = tmp_path / "heavy.toml"
    path.write_text("[scene]\nobject = 'box'\ncom_offset = [0.06, 0.0, 0.0]\n")
    result = run("plan", "--problem", str(path), "--out", str(tmp_path / "out"))
    assert result.returncode == 2 and not (tmp_path / "out").exists()
    assert_one_line_error(result)
    assert f"{path}: scene.com_offset must be 3 finite numbers" in result.stderr
    assert "bounding box x [-0.05, 0.05]" in result.stderr and "got [0.06, 0.0, 0.0]" in result.stderr


def test_a_com_offset_round_trips_through_toml_the_flag_and_plan_json(tmp_path):
    import dataclasses

    from pushplan import Placement, Plan, PlannerConfig, Problem, SceneConfig

    problem = Problem(
        scene=SceneConfig(object="box", com_offset=(0.01, -0.02, 0.005)),
        start=Placement(0.0, -0.05, 0.0),
        goal=Placement(0.0, 0.0, 0.0),
        planner=PlannerConfig(max_iterations=40, improve=0.0),
        seed=1,
    )
    path = tmp_path / "box.toml"
    problem.save(path)
    assert "com_offset = [" in path.read_text() and Problem.load(path) == problem
    assert "com_offset" not in Problem().to_dict()["scene"]  # left out: existing problems' files and digests stay
    result = run("plan", "--problem", str(path), "--scene.com-offset", "0.02,0,0", "--out", str(tmp_path / "out"))
    assert result.returncode in (0, 1), result.stderr
    planned = Plan.load(tmp_path / "out" / "plan.json")
    assert planned.problem == dataclasses.replace(
        problem, scene=dataclasses.replace(problem.scene, com_offset=(0.02, 0, 0))
    )
    replayed = run("replay", str(tmp_path / "out" / "plan.json"))  # a fresh World, the centre of mass moved again
    assert replayed.returncode == 0, replayed.stdout + replayed.stderr


def test_simulate_says_when_the_push_never_touches_the_object():
    missed = run("simulate", "--object", "box", "--push=-0.2,0.3,0.03:0.1,0.3,0.03")
    assert missed.returncode == 0 and "never touched the box" in missed.stdout
    hit = run("simulate", "--object", "box", "--push=-0.2,0,0.03:0.1,0,0.03")
    assert hit.returncode == 0 and "the box moved 16." in hit.stdout and not re.search(r"\de-\d", hit.stdout)


def test_simulate_pushes_a_problems_object_with_the_finger_whatever_robot_the_problem_names(capsys):
    from pushplan.cli import main

    outcomes = []
    for name in ("default", "mjcf_panda"):  # the same object and start: the finger's push, the arm's keys set aside
        assert main(["simulate", "--problem", name, "--push=-0.2,-0.14,0.03:0.1,-0.14,0.03", "--json"]) == 0
        outcomes.append(json.loads(capsys.readouterr().out))
    assert outcomes[0] == outcomes[1] and outcomes[0]["touched"]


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
    # The camera's point takes commas, as every other option.
    turned = run(
        "replay", str(tmp_path / "plan.json"), "--frames", str(tmp_path / "f2"), "--camera.lookat", "0.1,0,0.05",
        "--width", "160", "--height", "120",
    )  # fmt: skip
    assert turned.returncode == 0, turned.stderr


def test_replay_of_a_problem_file_says_what_it_is(easy_file):
    result = run("replay", str(easy_file))
    assert result.returncode == 2
    assert_one_line_error(result)
    assert "is a problem file, not a plan" in result.stderr


def test_execute_writes_its_report_beside_the_plan_one_file_per_loop(easy_file, tmp_path):
    assert run("plan", "--problem", str(easy_file), "--out", str(tmp_path)).returncode == 0
    result = run("execute", str(tmp_path / "plan.json"), "--trials", "3")
    assert result.returncode == 0, result.stderr
    assert "open loop: 100% of 3" in result.stdout and "replans" not in result.stdout  # nothing to replan open loop
    report = json.loads((tmp_path / "execution-open.json").read_text())
    assert report["trials"] == 3 and report["success_rate"] == 1.0 and report["replans"] == 0
    assert len(report["per_trial"]) == 3
    closed = run("execute", str(tmp_path / "plan.json"), "--trials", "1", "--closed-loop")
    assert closed.returncode == 0, closed.stderr
    assert "closed loop" in closed.stdout and "replans" in closed.stdout
    assert json.loads((tmp_path / "execution-closed.json").read_text())["closed_loop"]
    assert json.loads((tmp_path / "execution-open.json").read_text())["trials"] == 3  # both kept
    named = run("execute", str(tmp_path / "plan.json"), "--trials", "1", "--out", str(tmp_path / "mine.json"))
    assert named.returncode == 0 and json.loads((tmp_path / "mine.json").read_text())["trials"] == 1
    # Open loop, when no trial reaches the goal (seed 3 here), the closed loop is suggested; else not.
    rates = []
    for seed in ("3", "5"):
        far = run(
            "execute", str(tmp_path / "plan.json"), "--perturb", "pose=0.05,com=0.05", "--trials", "2", "--seed", seed
        )
        rates.append(json.loads((tmp_path / "execution-open.json").read_text())["success_rate"])
        assert ("try --closed-loop" in far.stdout) == (rates[-1] == 0.0)
    assert rates[0] == 0.0 < rates[1]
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


def test_a_plan_whose_problem_was_edited_is_refused(easy_file, tmp_path):
    assert run("plan", "--problem", str(easy_file), "--out", str(tmp_path)).returncode == 0
    good = json.loads((tmp_path / "plan.json").read_text())
    moved_goal = json.loads(json.dumps(good))
    moved_goal["problem"]["goal"]["y"] = 0.05
    other = json.loads(json.dumps(good))
    other["problem"] = {"seed": 3}
    for edited in (moved_goal, other):
        (tmp_path / "plan.json").write_text(json.dumps(edited))
        for command in ("replay", "execute"):
            result = run(command, str(tmp_path / "plan.json"))
            assert result.returncode == 2
            assert_one_line_error(result)
            assert "not the one it was planned for" in result.stderr
    # A plan without its digest is none of this schema's.
    del good["problem_digest"]
    (tmp_path / "plan.json").write_text(json.dumps(good))
    result = run("replay", str(tmp_path / "plan.json"))
    assert result.returncode == 2 and "it has no 'problem_digest'" in result.stderr
    assert_one_line_error(result)


def test_malformed_flags_are_usage_errors_without_traceback():
    for args in (["plan", "--pushes", "many"], ["replay"], ["dance"]):
        result = run(*args)
        assert result.returncode == 2 and "Traceback" not in result.stderr


def assert_one_line_error(result):
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("pushplan: error: "), result.stderr


def test_help_into_a_reader_that_has_gone_prints_no_traceback():
    read_end, write_end = os.pipe()
    os.close(read_end)  # as `| head -1` does once it has its line: every write now fails
    proc = subprocess.run(
        [sys.executable, "-m", "pushplan.cli", "plan", "--help"], stdout=write_end, stderr=subprocess.PIPE, text=True
    )
    os.close(write_end)
    assert proc.returncode == 141
    assert "Traceback" not in proc.stderr and "BrokenPipeError" not in proc.stderr
