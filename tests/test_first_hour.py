"""What a new user trips over in the first hour (issue 31): plan files edited by hand, errors in the words typed,
MJCF angles, worlds mixed in calibration, mesh faces, the missing small commands."""

from __future__ import annotations

import json

import pytest

from pushplan.cli import main


def one_line_error(capsys) -> str:
    """The one `pushplan: error:` line a refused command printed on stderr (asserting that it is one, no traceback)."""
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("pushplan: error: ") and "Traceback" not in err, err
    return lines[0]


@pytest.fixture
def plan_file(easy_plan, tmp_path):
    easy_plan.save(tmp_path / "plan.json")
    return tmp_path / "plan.json"


def edited(path, change):
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))
    return path


def test_replay_compares_with_the_files_final_pose_success_and_goal_distance(plan_file, capsys):
    assert main(["replay", str(plan_file)]) == 0
    assert "agrees with the plan" in capsys.readouterr().out
    good = plan_file.read_text()
    for change, said in (
        (lambda d: d["final_pose"].__setitem__(1, d["final_pose"][1] + 0.05), "it ends 5.000 cm and 0.000 deg from the plan's final_pose"),
        (lambda d: d.__setitem__("success", not d["success"]), "the plan says success"),
        (lambda d: d.__setitem__("goal_distance", d["goal_distance"] + 0.01), "the plan says goal_distance"),
    ):
        plan_file.write_text(good)
        assert main(["replay", str(edited(plan_file, change))]) == 1
        assert said in capsys.readouterr().out
        assert main(["replay", str(plan_file), "--json"]) == 1
        assert json.loads(capsys.readouterr().out)["agrees"] is False


def test_a_bad_push_in_a_plan_is_named_by_its_number_and_key(plan_file, capsys):
    edited(plan_file, lambda d: d["pushes"][0].__setitem__("speed", -0.1))
    assert main(["replay", str(plan_file)]) == 2
    line = one_line_error(capsys)
    assert line.endswith("push 1 (pushes[0]): speed must be > 0, got -0.1"), line
    assert "Error" not in line and "{" not in line


def mjcf_problem(folder, xml, **keys):
    """A problem file for an arm from `xml`, written to `folder`; `keys` replace or (None) drop the scene's."""
    (folder / "arm.xml").write_text(xml)
    scene = {"robot": '"mjcf"', "robot_file": '"arm.xml"', "tip_site": '"tip"', "base": "[-0.35, 0.0, 0.0]"}
    scene = {k: v for k, v in {**scene, **keys}.items() if v is not None}
    path = folder / "arm.toml"
    path.write_text("[scene]\n" + "".join(f"{k} = {v}\n" for k, v in scene.items()))
    return path


def test_an_mjcf_file_that_reads_degrees_is_named_as_the_cause(tmp_path, capsys):
    from test_robots import SMALL_ARM

    degrees = SMALL_ARM.replace('<compiler angle="radian"/>', "")  # range="-3 3" now reads +-3 degrees
    path = mjcf_problem(tmp_path, degrees)
    assert main(["plan", "--problem", str(path), "--out", str(tmp_path / "out")]) == 2
    line = one_line_error(capsys)
    assert "reads its angles in degrees" in line and 'add <compiler angle="radian"/>' in line
    assert "-3 to 3 deg = -0.052 to 0.052 rad" in line and not (tmp_path / "out").exists()


def test_an_mjcf_robot_without_its_keys_names_them_all_at_once(tmp_path, capsys):
    from test_robots import SMALL_ARM

    path = mjcf_problem(tmp_path, SMALL_ARM, robot_file=None, tip_site=None, base=None)
    assert main(["plan", "--problem", str(path), "--out", str(tmp_path / "out")]) == 2
    line = one_line_error(capsys)
    assert all(f"scene.{key} (" in line for key in ("robot_file", "tip_site", "base")), line


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--scene.robot-file", "nothere.xml"], "--scene.robot-file not found: nothere.xml"),
        (["--scene.tip-site", "nowhere"], "--scene.tip-site 'nowhere': "),
        (["--scene.home", "0,0"], "--scene.home must be 4 joint angles"),
    ],
)
def test_an_mjcf_setting_given_as_a_flag_is_named_by_the_flag(tmp_path, capsys, args, named):
    from test_robots import SMALL_ARM

    path = mjcf_problem(tmp_path, SMALL_ARM)
    assert main(["plan", "--problem", str(path), "--out", str(tmp_path / "out"), *args]) == 2
    assert named in one_line_error(capsys)
