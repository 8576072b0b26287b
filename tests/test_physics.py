"""Physics sanity: what a textbook predicts for a pushed box (Mason; tipping at h > w / (2 mu))."""

import json

import numpy as np
import pytest

from pushplan import Placement, Push, SceneConfig, World
from pushplan import pushes as push_ops
from pushplan.poses import rotation_error_deg

MU = 0.5


def push_box(size, height, offset=0.0, length=0.25):
    world = World(SceneConfig(object="box", size=size, friction=MU))
    before = world.place_at_rest(Placement(0.0, 0.0, 0.0, "-z"), 3.0)
    x0 = -size[0] / 2 - 0.05
    push = Push(np.array([x0, offset, height]), np.array([x0 + length, offset, height]), 0.1)
    assert push_ops.execute(world, push, push.periods(0.05), 0.05, 3.0)
    return before, world.object_pose(), world.resting_face()


def test_box_pushed_through_its_centre_line_low_slides_straight():
    before, after, face = push_box((0.1, 0.1, 0.1), height=0.02)
    assert face == "-z"
    assert after[0] - before[0] > 0.1
    assert abs(after[1] - before[1]) < 1e-3
    assert rotation_error_deg(before, after) < 0.5


def test_tall_box_pushed_above_tipping_height_tips_over():
    w = 0.08
    tip_height = w / (2 * MU)  # 0.08 m
    _, _, face = push_box((w, 0.08, 0.3), height=2.5 * tip_height)
    assert face == "+x"  # it falls forward, onto the face that led the push


def test_tall_box_pushed_below_tipping_height_slides():
    w = 0.08
    before, after, face = push_box((w, 0.08, 0.3), height=0.5 * w / (2 * MU))
    assert face == "-z"
    assert after[0] - before[0] > 0.1


@pytest.mark.parametrize("offset", [0.03, -0.03])
def test_off_centre_push_turns_the_way_its_moment_says(offset):
    _, after, _ = push_box((0.1, 0.1, 0.1), height=0.03, offset=offset)
    # Pushing along +x at y = offset applies a moment about z of -offset * F.
    yaw = 2 * np.arctan2(after[6], after[3])
    assert np.sign(yaw) == -np.sign(offset)
    assert abs(np.degrees(yaw)) > 5.0


def test_a_push_anchored_to_the_moved_object_moves_it_as_planned():
    # A uniform table: the physics is the same after a turn and shift in the plane.
    from pushplan.poses import quat_mul, translation_error, yaw_quat

    world = World(SceneConfig(object="box", size=(0.1, 0.1, 0.1), friction=MU))
    planned = world.place_at_rest(Placement(0.0, 0.0, 0.0, "-z"), 3.0)
    push = Push(np.array([-0.1, 0.02, 0.03]), np.array([0.1, 0.02, 0.03]), 0.1)
    assert push_ops.execute(world, push, 20, 0.05, 3.0)
    outcome = world.object_pose()
    yaw, shift = np.radians(25.0), np.array([0.03, -0.02])
    turn = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    moved = planned.copy()
    moved[:2] += shift
    moved[3:] = quat_mul(yaw_quat(yaw), planned[3:])
    expected = outcome.copy()
    expected[:2] = turn @ outcome[:2] + shift
    expected[3:] = quat_mul(yaw_quat(yaw), outcome[3:])
    lands = []
    for line in (push_ops.anchored(world, push, planned, moved, 0.05), push):
        world.settle_at(moved, 3.0)
        assert push_ops.execute(world, line, 20, 0.05, 3.0)
        landed = world.object_pose()
        lands.append((translation_error(landed, expected), rotation_error_deg(landed, expected)))
    assert lands[0][0] < 1e-3 and lands[0][1] < 0.5  # where the plan meant, turned and shifted with the object
    assert lands[1][0] > 0.01  # the same line in the table's frame pushes the moved box elsewhere


def test_simulate_command_reports_the_outcome(capsys):
    from pushplan.cli import main

    assert main(["simulate", "--object", "box", "--push=-0.2,0,0.03:0.1,0,0.03", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["touched"]
    assert set(out) >= {"pose", "translation_m", "rotation_deg", "resting_face"}
    assert out["resting_face"] == "-z" and out["rotation_deg"] < 0.5
    # The finger centre ends at x = 0.1; the box's back face is then r = 0.015 m ahead of it.
    assert out["pose"][0] == pytest.approx(0.1 + 0.015 + 0.05, abs=3e-3)
