"""Physics sanity: what a textbook predicts for a pushed box (Mason; tipping at h > w / (2 mu))."""

import json

import numpy as np
import pytest

from pushplan import Placement, Push, SceneConfig, World
from pushplan.actions import pushes as push_ops
from pushplan.geometry.poses import rotation_error_deg

pytestmark = pytest.mark.sim

MU = 0.5


def push_box(size, height, offset=0.0, length=0.25, com_offset=None):
    world = World(SceneConfig(object="box", size=size, friction=MU, com_offset=com_offset))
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


@pytest.mark.parametrize("dy", [0.03, -0.03])
def test_a_push_through_the_centre_turns_a_box_whose_centre_of_mass_is_off_the_push_line(dy):
    # Along +x through the box's centre, with its centre of mass at y = dy: the push's moment about it is +dy * F.
    _, after, face = push_box((0.1, 0.1, 0.1), height=0.03, com_offset=(0.0, dy, 0.0))
    yaw = 2 * np.arctan2(after[6], after[3])
    assert face == "-z" and np.sign(yaw) == np.sign(dy) and abs(np.degrees(yaw)) > 5.0
    before, after, _ = push_box((0.1, 0.1, 0.1), height=0.03, com_offset=(0.03, 0.0, 0.0))  # on the line: straight
    assert abs(after[1] - before[1]) < 1e-3 and rotation_error_deg(before, after) < 0.5


def test_a_centre_of_mass_moved_towards_the_leading_face_lowers_the_tipping_height():
    # Sliding takes F = mu m g; it tips about the leading edge once F h > m g d, d from the centre of mass to that
    # edge: h > d / mu, 0.08 m centred (d = 0.04), 0.04 m with the centre of mass 0.02 m forward, 0.12 m backward.
    faces = [push_box((0.08, 0.08, 0.3), height=0.06, com_offset=(dx, 0.0, 0.0))[2] for dx in (0.0, 0.02, -0.02)]
    assert faces == ["-z", "+x", "-z"]


def test_moving_the_centre_of_mass_after_compiling_is_compiling_it_there():
    import mujoco

    from pushplan.sim.build import move_com_inplace

    def model(simple: bool, inertial: tuple | None = None) -> mujoco.MjModel:
        spec = mujoco.MjSpec()
        body = spec.worldbody.add_body(name="object", pos=[0.0, 0.0, 0.3], quat=[0.9, 0.1, 0.3, 0.2])
        body.simple = simple
        body.add_freejoint()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.04, 0.03], density=600.0)
        if inertial is not None:
            body.explicitinertial = True
            body.ipos, body.mass, body.inertia = inertial
        return spec.compile()

    shift = np.array([0.01, -0.02, 0.005])
    moved = model(simple=False)
    reference = model(True, (shift.tolist(), float(moved.body_mass[1]), moved.body_inertia[1].tolist()))
    move_com_inplace(moved, shift)
    seen = []
    for m in (moved, reference):
        data = mujoco.MjData(m)
        data.qvel[:] = [0.1, -0.2, 0.3, 1.0, -2.0, 0.5]  # spinning: the accelerations feel the whole mass matrix
        mujoco.mj_forward(m, data)
        seen.append(np.concatenate([data.xipos[1], data.qacc]))
    np.testing.assert_allclose(seen[0], seen[1], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="simple body"):  # a box compiled as MuJoCo's "simple" body cannot move it
        move_com_inplace(model(simple=True), shift)
    box = World(SceneConfig(object="box", com_offset=(0.01, -0.02, 0.005))).model
    np.testing.assert_array_equal(box.body_ipos[box.body("object").id], [0.01, -0.02, 0.005])


def test_a_push_anchored_to_the_moved_object_moves_it_as_planned():
    # A uniform table: the physics is the same after a turn and shift in the plane.
    from pushplan.geometry.poses import quat_mul, translation_error, yaw_quat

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
