import numpy as np
import pytest

from pushplan import Placement, SceneConfig, World
from pushplan.actions.pushes import TABLE_CLEARANCE, free_surfaces, push_through, sample_pushes_inplace

pytestmark = pytest.mark.sim


def surface_names(world, face):
    pose = world.placement_pose(Placement(0.0, 0.0, 40.0, face))
    return {world.shape.surfaces[i].name for i in free_surfaces(world, pose)}


def test_surfaces_on_the_table_are_not_pushed():
    world = World(SceneConfig())
    all_names = {s.name for s in world.shape.surfaces}
    assert surface_names(world, "a") == all_names - {"a-z"}
    assert surface_names(world, "b") == all_names - {"b-x"}
    box = World(SceneConfig(object="box"))
    assert surface_names(box, "+y") == {s.name for s in box.shape.surfaces} - {"+y"}


def test_sampled_pushes_start_outside_the_object_and_stay_above_the_table():
    world = World(SceneConfig())
    pose = world.place_at_rest(Placement(0.0, 0.0, 0.0, "a"), 3.0)
    state = world.snapshot()
    pushes = sample_pushes_inplace(world, pose, np.random.default_rng(0), 40, 0.05, 0.1, 0.05)
    assert len(pushes) == 40
    for push in pushes:
        assert min(push.start[2], push.end[2]) >= TABLE_CLEARANCE - 1e-12
        world.restore(state)
        assert world.driver.begin(push)  # the finger, put at the start, is not inside the object
        # The line passes through the object: it comes within the object's reach of its centre.
        u = (push.end - push.start) / push.length
        closest = push.start + np.clip((pose[:3] - push.start) @ u, 0, push.length) * u
        assert np.linalg.norm(closest - pose[:3]) < world.shape.radius + 0.02


def test_sampling_is_deterministic_for_a_seed():
    world = World(SceneConfig())
    pose = world.place_at_rest(Placement(0.0, 0.0, 0.0, "b"), 3.0)
    a = sample_pushes_inplace(world, pose, np.random.default_rng(7), 8, 0.05, 0.1, 0.05)
    b = sample_pushes_inplace(world, pose, np.random.default_rng(7), 8, 0.05, 0.1, 0.05)
    assert [p.to_dict() for p in a] == [p.to_dict() for p in b]


def test_push_line_is_extended_by_d_and_kept_above_the_table():
    push = push_through(np.array([0.0, 0.0, 0.05]), np.array([0.1, 0.0, 0.05]), 0.04, 0.1)
    assert np.allclose(push.start, [-0.04, 0, 0.05]) and np.allclose(push.end, [0.14, 0, 0.05])
    low = push_through(np.array([0.0, 0.0, 0.1]), np.array([0.1, 0.0, 0.0]), 0.05, 0.1)
    assert low.end[2] >= TABLE_CLEARANCE - 1e-12 and low.start[2] > 0.1


def test_a_standing_cylinder_is_also_pushed_level_along_a_chord_of_its_side():
    # Its free surfaces are the top and the side: a line from one to the other always rises
    # steeply, and the finger rides over the top after a couple of centimetres. Two points
    # of the curved side span a chord through it: a push that can stay low all the way.
    world = World(SceneConfig(object="cylinder", size=(0.08, 0.08, 0.12)))
    pose = world.place_at_rest(Placement(0.0, 0.0, 0.0, "bottom"), 3.0)
    pushes = sample_pushes_inplace(world, pose, np.random.default_rng(0), 100, 0.05, 0.1, 0.05)
    rise = [abs(p.end[2] - p.start[2]) / p.length for p in pushes]
    level = [p for p, r in zip(pushes, rise, strict=True) if r < 0.1 and max(p.start[2], p.end[2]) < 0.12]
    assert len(level) >= 10  # chords of the side: level pushes below the top
