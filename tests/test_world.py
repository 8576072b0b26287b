import numpy as np
import pytest

from pushplan import Placement, Push, SceneConfig, World
from pushplan.actions import pushes as push_ops
from pushplan.geometry.poses import rotation_error_deg

pytestmark = pytest.mark.sim


def test_snapshot_restore_is_bit_exact():
    world = World(SceneConfig())
    pose = world.place_at_rest(Placement(0.0, 0.0, 0.0, "a"), 3.0)
    state = world.snapshot()
    push = Push(pose[:3] + [0.0, -0.12, 0.05], pose[:3] + [0.0, 0.12, 0.05], 0.1)
    results = []
    for _ in range(2):
        world.restore(state)
        push_ops.execute(world, push, 20, 0.05, 3.0)
        results.append(world.snapshot())
    assert np.array_equal(results[0], results[1])
    assert not np.array_equal(results[0], state)


@pytest.mark.parametrize(
    ("kind", "faces"),
    [
        ("polyflap", {"a", "b", "ab"}),
        ("box", {"-z", "+z", "-x", "+x", "-y", "+y"}),
        ("cylinder", {"bottom", "top", "side"}),
    ],
)
def test_objects_rest_on_their_faces(kind, faces):
    world = World(SceneConfig(object=kind))
    assert set(world.rest) == faces
    for face in world.rest:
        pose = world.place_at_rest(Placement(0.05, -0.05, 30.0, face), 3.0)
        assert world.resting_face() == face
        assert world.at_rest()
        # Put down by its placement, it stays where it was put.
        assert np.linalg.norm(pose[:2] - [0.05, -0.05]) < 1e-3
        assert world.lowest_point(pose) == pytest.approx(0.0, abs=2e-3)


def test_polyflap_faces_are_different_orientations():
    world = World(SceneConfig())
    a = world.placement_pose(Placement(0, 0, 0, "a"))
    b = world.placement_pose(Placement(0, 0, 0, "b"))
    # Flipping from one flange to the other turns the polyflap 90 degrees about its fold.
    assert rotation_error_deg(a, b) == pytest.approx(90.0, abs=1.0)
