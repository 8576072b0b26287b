"""The PyBullet table (issue 34): the same scene in a second engine, serving the protocol as robot-sim over MuJoCo."""

from __future__ import annotations

import dataclasses
import json
import math
import socket
import sys
from pathlib import Path

import numpy as np
import pytest

from pushplan import Placement, Problem, Push, SceneConfig
from pushplan.cli import main
from pushplan.config.scene import validate_scene
from pushplan.errors import InvalidSetting
from pushplan.execution.calibrate import RecordedPush, calibrate
from pushplan.execution.robot_io import SimulatedRobot
from pushplan.geometry.poses import rotation_error_deg
from pushplan.sim.obstacles import Obstacle
from pushplan.sim.perturb import Perturbation, drawn_world

pytestmark = pytest.mark.sim

pybullet = pytest.importorskip(
    "pybullet", reason="the PyBullet table's optional extra: pip install 'pushplan[pybullet]'"
)

from pushplan.execution.tables.pybullet import drawn_table  # noqa: E402
from test_live import robot_sim  # noqa: E402

OBJECTS = Path(__file__).resolve().parents[1] / "examples" / "objects"
FLAT_BOX = Problem(
    scene=SceneConfig(object="box", size=(0.2, 0.1, 0.05)),
    start=Placement(-0.1, 0.0, 0.0, None),
    goal=Placement(0.1, 0.0, 0.0, None),
)
SMALL_FIT = 20
"""Simulations of a two-push record a test's calibration may run."""
SAME_SLIDE_M = 0.01
"""A 30 cm push through the flat box's centre moves it as far in both engines within this [m] (measured: 2.3 mm)."""


def yaw_deg(pose: np.ndarray) -> float:
    w, x, y, z = pose[3:]
    return math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def pushed_in_both(offset: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The flat box's start, and its pose in MuJoCo and in PyBullet after a 30 cm push along +x, `offset` [m] in y."""
    world, _ = drawn_world(FLAT_BOX, Perturbation(), 0, 0)
    table, _ = drawn_table(FLAT_BOX, Perturbation(), 0, 0)
    start = world.object_pose()
    line = np.array([start[0] - 0.1 - 0.017, offset, 0.025])
    push = Push(line, line + [0.30, 0.0, 0.0], 0.1)
    for robot in (SimulatedRobot(world, 3.0), table):
        robot.perform(push, periods=push.periods(0.05), dt=0.05)
    return start, world.object_pose(), table.object_pose()


def test_a_push_through_the_centre_slides_the_box_as_far_in_pybullet_as_in_mujoco():
    start, mujoco_pose, bullet_pose = pushed_in_both(0.0)
    assert mujoco_pose[0] - start[0] > 0.25  # it was pushed most of the way
    assert np.linalg.norm(bullet_pose[:3] - mujoco_pose[:3]) < SAME_SLIDE_M
    assert rotation_error_deg(bullet_pose, start) < 1.0  # straight, as a textbook says


@pytest.mark.parametrize("offset", [0.03, -0.03])
def test_an_off_centre_push_turns_the_box_the_way_the_contacts_moment_says_in_both_engines(offset):
    # Pushed along +x at +y of the centre, the moment (r x F)_z = -y F turns it clockwise (negative yaw).
    _, mujoco_pose, bullet_pose = pushed_in_both(offset)
    for pose in (mujoco_pose, bullet_pose):
        assert math.copysign(1.0, yaw_deg(pose)) == -math.copysign(1.0, offset)
        assert abs(yaw_deg(pose)) > 20.0
    assert abs(yaw_deg(bullet_pose)) > abs(yaw_deg(mujoco_pose))  # Bullet's box turns further (docs/pybullet.md)


@pytest.mark.parametrize(
    "scene, face",
    [
        (SceneConfig(), "a"),  # the polyflap: two flanges, its centre of mass off both
        (SceneConfig(object="polyflap"), "b"),
        (SceneConfig(object="cylinder"), None),
        (SceneConfig(object="box", size=(0.08, 0.08, 0.12), com_offset=(0.01, 0.0, -0.02)), "-z"),
        (SceneConfig(object="box", support=0.5), "-z"),  # a calibrated model's plates are not the object's
        (
            SceneConfig(
                obstacles=(
                    Obstacle("wall", x=0.0, y=0.2),
                    Obstacle("cylinder", x=0.15, y=0.0, movable=True, mass=0.05),
                )
            ),
            "a",
        ),
    ],
)
def test_every_object_rests_in_pybullet_where_it_rests_in_mujoco(scene, face):
    problem = Problem(scene=scene, start=Placement(0.0, -0.1, 30.0, face), goal=Placement(0.0, 0.1, 0.0, face))
    world, _ = drawn_world(problem, Perturbation(), 0, 0)
    table, _ = drawn_table(problem, Perturbation(), 0, 0)
    seen = table.observe()
    assert np.linalg.norm(seen.pose[:3] - world.object_pose()[:3]) < 0.002
    assert rotation_error_deg(seen.pose, world.object_pose()) < 1.0
    assert pybullet.getNumBodies(physicsClientId=table.client) == 3 + len(scene.obstacles)  # table, object, finger
    shapes = pybullet.getCollisionShapeData(table.object, -1, physicsClientId=table.client)
    assert len(shapes) == len(world.shape.geoms)
    if world.movable:
        assert np.allclose(seen.obstacles, world.obstacle_poses(), atol=2e-3)
    else:
        assert seen.obstacles is None


def test_a_mesh_object_is_built_from_its_convex_parts_and_rests_as_in_mujoco(tmp_path, monkeypatch):
    pytest.importorskip("coacd")
    from pushplan.sim import mesh as mesh_module

    monkeypatch.setenv(mesh_module.CACHE_ENV, str(tmp_path))
    scene = SceneConfig(object="mesh", mesh=str(OBJECTS / "cube.obj"), mass=0.5)
    problem = Problem(scene=scene, start=Placement(0.0, 0.0, 0.0, 0), goal=Placement(0.1, 0.0, 0.0, 0))
    world, _ = drawn_world(problem, Perturbation(), 0, 0)
    table, _ = drawn_table(problem, Perturbation(), 0, 0)
    assert np.linalg.norm(table.object_pose()[:3] - world.object_pose()[:3]) < 0.002


def converse(address: str, messages: list[dict]) -> list[dict]:
    host, port = address.rsplit(":", 1)
    with socket.create_connection((host, int(port)), timeout=30) as sock, sock.makefile("r") as reader:
        answers = []
        for message in messages:
            sock.sendall((json.dumps(message) + "\n").encode())
            answers.append(json.loads(reader.readline()))
        return answers


def shape_of(value):
    """What a message's value is, without its numbers: the keys, the lists' lengths, the types."""
    if isinstance(value, dict):
        return {k: shape_of(v) for k, v in value.items()}
    if isinstance(value, list):
        return [shape_of(v) for v in value]
    return type(value).__name__


def test_robot_sim_over_pybullet_answers_every_message_as_over_mujoco(tmp_path):
    problem = Problem(
        scene=SceneConfig(obstacles=(Obstacle("box", x=0.15, y=0.0, movable=True),)),
        start=Placement(0.0, -0.06, 0.0, "a"),
        goal=Placement(0.0, 0.0, 0.0, "a"),
    )
    problem.save(tmp_path / "problem.toml")
    push = {"start": [0.0, -0.2, 0.02], "end": [0.0, 0.05, 0.02], "speed": 0.1, "periods": 40, "dt": 0.05}
    messages = [
        {"op": "observe"},  # before hello
        {"op": "hello", "version": 2},
        {"op": "hello", "version": 1, "trial": 3},
        {"op": "observe"},
        {"op": "perform", "push": push, "duration_s": 2.0},
        {"op": "observe"},
        {"op": "perform", "push": {**push, "joints": {"q": [[0.0]]}}, "duration_s": 2.0},  # a finger has no joints
        {"op": "perform", "push": {**push, "periods": 0}, "duration_s": 0.0},
        {"op": "jump"},
        {"op": "bye"},
    ]
    answers = {}
    for engine in ("mujoco", "pybullet"):
        served = ("--perturb", "friction=0.2,pose=0.01", "--seed", "5", "--engine", engine)
        with robot_sim(tmp_path / "problem.toml", *served) as (address, _):
            answers[engine] = converse(address, messages)
    mujoco_answers, bullet_answers = answers["mujoco"], answers["pybullet"]
    assert [shape_of(a) for a in bullet_answers] == [shape_of(a) for a in mujoco_answers]
    # Everything but the physics' numbers is the same: the errors, the hello (its factors: the same draw), but for
    # the world's name, which says the engine (calibration never mixes records of the two).
    hello = 2
    assert bullet_answers[hello].pop("world") == "pybullet, " + mujoco_answers[hello].pop("world")
    numbers = (3, 5)
    assert [a for k, a in enumerate(bullet_answers) if k not in numbers] == [
        a for k, a in enumerate(mujoco_answers) if k not in numbers
    ]
    before, after = (bullet_answers[k] for k in numbers)
    assert after["pose"][1] - before["pose"][1] > 0.05  # the push moved the polyflap along +y
    assert after["time"] > before["time"]
    assert len(after["obstacle_poses"]) == 1


def test_robot_sim_without_pybullet_says_how_to_install_it_in_one_line(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "pybullet", None)  # `import pybullet` now fails as if it were not installed
    monkeypatch.delitem(sys.modules, "pushplan.execution.tables.pybullet", raising=False)
    Problem().save(tmp_path / "problem.toml")
    assert main(["robot-sim", str(tmp_path / "problem.toml"), "--engine", "pybullet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'pushplan[pybullet]'" in err and "Traceback" not in err


def test_robot_sim_names_the_engines_for_an_unknown_one(capsys, tmp_path):
    Problem().save(tmp_path / "problem.toml")
    assert main(["robot-sim", str(tmp_path / "problem.toml"), "--engine", "bullet"]) == 2
    assert "--engine must be one of mujoco, pybullet, got 'bullet'" in capsys.readouterr().err


def test_a_box_bearing_nearer_its_centre_turns_further_and_rests_as_high():
    turns = []
    for support in (None, 1.0, 0.5):
        problem = dataclasses.replace(FLAT_BOX, scene=dataclasses.replace(FLAT_BOX.scene, support=support))
        world, _ = drawn_world(problem, Perturbation(), 0, 0)
        start = world.object_pose()
        line = np.array([start[0] - 0.1 - 0.017, 0.03, 0.025])
        push = Push(line, line + [0.30, 0.0, 0.0], 0.1)
        SimulatedRobot(world, 3.0).perform(push, periods=push.periods(0.05), dt=0.05)
        turns.append(abs(yaw_deg(world.object_pose())))
        assert start[2] == pytest.approx(0.025, abs=3e-4)  # on its face, plates or not
    assert turns[1] == pytest.approx(turns[0], abs=1.0)  # on the corners: the box as MuJoCo makes it
    assert turns[2] > turns[1] + 10.0


def test_calibration_on_pybullet_records_fits_a_support_that_turns_the_box_as_pybullet_does():
    # Pushed off its centre on either side, the box turns further in PyBullet both ways: no shift of the centre
    # of mass explains that, and no friction or mass does (docs/pybullet.md); bearing nearer the centre does.
    table, _ = drawn_table(FLAT_BOX, Perturbation(), 0, 0)
    start = table.object_pose()
    rows = []
    for offset in (0.03, -0.03):
        before = table.observe()
        line = np.array([start[0] - 0.1 - 0.017, start[1] + offset, 0.025])
        push = Push(line, line + [0.15, 0.0, 0.0], 0.1)
        table.perform(push, periods=push.periods(0.05), dt=0.05)
        rows.append(RecordedPush(len(rows) + 1, before, push, push.periods(0.05), 0.05, table.observe()))
        table.settle_at(start)
    fit = calibrate(FLAT_BOX, rows, max_evaluations=SMALL_FIT)
    assert fit.support is not None and fit.support < 0.9
    assert fit.after.rms_deg < fit.before.rms_deg / 2


@pytest.mark.parametrize("support", [0.05, 1.5, "half"])
def test_a_support_out_of_its_range_is_refused_naming_it(support):
    with pytest.raises(InvalidSetting, match=r"scene\.support.* from 0\.1 to 1"):
        validate_scene(SceneConfig(object="box", support=support))
