"""Mesh objects, goal symmetry and rolling resistance (issue 19)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pushplan import Placement, PlannerConfig, Problem, Push, SceneConfig, World, plan, replay
from pushplan import pushes as push_ops
from pushplan.errors import PushplanError
from pushplan.poses import quat_conj, quat_from_axis_angle, quat_mul, rotate, rotation_error_deg
from pushplan.scene import mesh as mesh_module

OBJECTS = Path(__file__).resolve().parents[1] / "examples" / "objects"


@pytest.fixture(autouse=True)
def own_cache(tmp_path_factory, monkeypatch):
    """Decompositions go to a folder of the test run's, never the user's cache."""
    monkeypatch.setenv(mesh_module.CACHE_ENV, str(tmp_path_factory.getbasetemp() / "mesh-cache"))


def pushed(scene: SceneConfig, face) -> np.ndarray:
    """The object's pose after an off-centre push along +x at 2 cm height (it slides and turns)."""
    world = World(scene)
    world.place_at_rest(Placement(0.0, 0.0, 0.0, face), 3.0)
    push = Push(np.array([-0.1, 0.02, 0.02]), np.array([0.15, 0.02, 0.02]), 0.1)
    assert push_ops.execute(world, push, push.periods(0.05), 0.05, 3.0)
    return world.object_pose()


def test_a_mesh_cube_is_pushed_as_the_built_in_box():
    box = pushed(SceneConfig(object="box", size=(0.1, 0.1, 0.1), mass=0.5), "-z")
    cube = pushed(SceneConfig(object="mesh", mesh=str(OBJECTS / "cube.obj"), mass=0.5), 0)
    assert box[0] > 0.05  # it was pushed
    assert rotation_error_deg(box, np.r_[box[:3], 1.0, 0, 0, 0]) > 3.0  # and turned
    assert np.linalg.norm(cube[:3] - box[:3]) < 0.002
    assert rotation_error_deg(cube, box) < 1.0


def test_symmetric_rotation_error_ignores_the_symmetric_turns_only():
    q = quat_from_axis_angle([1.0, 1.0, 0.0], 0.7)
    pose = np.r_[0.0, 0.0, 0.1, q]
    spun = np.r_[pose[:3], quat_mul(q, quat_from_axis_angle([0, 0, 1.0], 1.1))]  # about the body z axis
    turned = np.r_[pose[:3], quat_mul(quat_from_axis_angle([0, 0, 1.0], 1.1), q)]  # about the world vertical
    half = np.r_[pose[:3], quat_mul(q, quat_from_axis_angle([0, 1.0, 0], np.pi))]
    assert rotation_error_deg(spun, pose, "axis") == pytest.approx(0.0, abs=1e-5)
    assert rotation_error_deg(spun, pose) == pytest.approx(np.degrees(1.1))
    assert rotation_error_deg(turned, pose, "yaw") == pytest.approx(0.0, abs=1e-5)
    assert rotation_error_deg(turned, pose, "axis") > 10.0
    assert rotation_error_deg(half, pose, "box") == pytest.approx(0.0, abs=1e-5)
    # A tilt about a horizontal body axis counts under `axis`: the angle between the axes.
    tilted = np.r_[pose[:3], quat_mul(q, quat_from_axis_angle([1.0, 0, 0], 0.3))]
    assert rotation_error_deg(tilted, pose, "axis") == pytest.approx(np.degrees(0.3))
    # The cylinder's goal is symmetric about its axis by default; the polyflap's and the box's are not.
    assert Problem(scene=SceneConfig(object="cylinder")).symmetry == "axis"
    assert Problem().symmetry == "none" and Problem(scene=SceneConfig(object="box")).symmetry == "none"


def test_a_rolling_cylinder_stops_where_rolling_friction_says():
    """A solid cylinder rolling at v with rolling friction mu [m] decelerates at a = 2 mu g / (3 r).

    (The resisting torque mu m g about the contact line, whose moment of inertia is 3/2 m r^2.)
    It stops after v^2 / (2 a); with none it rolls on.
    """
    for mu, stops in ((0.002, True), (0.004, True), (0.0, False)):
        world = World(SceneConfig(object="cylinder", rolling_friction=mu))
        pose = world.place_at_rest(Placement(0.0, 0.0, 0.0, "side"), 3.0)
        axis = rotate(pose[3:], np.array([0.0, 0.0, 1.0]))
        along = np.cross([0.0, 0.0, 1.0], axis)
        v, r = 0.1, 0.04
        world.data.qvel[:3] = v * along
        world.data.qvel[3:6] = rotate(quat_conj(pose[3:]), np.cross([0.0, 0.0, 1.0], v * along) / r)  # body frame
        assert world.settle(3.0, 0.01) == stops
        rolled = float(np.linalg.norm(world.object_pose()[:2] - pose[:2]))
        if stops:
            assert rolled == pytest.approx(v**2 / (2 * 2 * mu * 9.81 / (3 * r)), rel=0.15)
        else:
            assert rolled > 0.25  # 3 s at 0.1 m/s: it rolls on


def test_a_pushed_lying_cylinder_comes_to_rest_within_the_settle_time():
    world = World(SceneConfig(object="cylinder"))
    before = world.place_at_rest(Placement(0.0, 0.0, 90.0, "side"), 3.0)  # its axis along x
    push = Push(np.array([0.0, -0.12, 0.03]), np.array([0.0, 0.06, 0.03]), 0.1)
    assert push_ops.execute(world, push, push.periods(0.05), 0.05, 3.0)
    assert world.at_rest() and world.resting_face() == "side"
    # The finger's front stops at y = 0.075: the cylinder is ahead of it, having rolled on at most
    # v^2 / (2 a) = 1.5 cm (a = 2 mu g / (3 r), v = 0.1 m/s) after the finger stopped.
    assert 0.075 + 0.04 - 0.002 < world.object_pose()[1] - before[1] < 0.075 + 0.04 + 0.015 + 0.005


def test_the_default_models_have_no_rolling_friction():
    for scene in (SceneConfig(), SceneConfig(object="box"), SceneConfig(robot="katana")):
        world = World(scene)
        assert world.model.geom_condim[world._table_geom] == 3
        assert world.model.geom_friction[world._table_geom].tolist() == [0.5, 0.0, 0.0]


def test_a_mesh_plan_replays_exactly():
    cfg = dataclasses.replace(PlannerConfig(), max_iterations=30, time_limit=60.0)
    problem = Problem(
        scene=SceneConfig(object="mesh", mesh=str(OBJECTS / "tblock.obj")),
        start=Placement(0.0, -0.04, 0.0),
        goal=Placement(0.0, 0.0, 0.0),
        planner=cfg,
        seed=1,
    )
    result = plan(problem, workers=1)
    assert result.pushes
    assert replay(result).agrees


def test_a_decomposition_is_cached_by_content(tmp_path, monkeypatch):
    monkeypatch.setenv(mesh_module.CACHE_ENV, str(tmp_path / "cache"))
    copy = tmp_path / "bracket.obj"
    copy.write_bytes((OBJECTS / "lbracket.obj").read_bytes())
    first = mesh_module.load(copy)[2]
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 1
    assert len(first) >= 2  # an L is not convex

    import coacd

    def refuse(*_args, **_kwargs):
        raise AssertionError("decomposed again")

    monkeypatch.setattr(coacd, "run_coacd", refuse)
    mesh_module._load_cached.cache_clear()
    second = mesh_module.load(copy)[2]
    assert all(np.array_equal(a, b) for a, b in zip(first, second, strict=True))


def test_faces_are_chosen_by_index_or_direction():
    shape = World(SceneConfig(object="mesh", mesh=str(OBJECTS / "cube.obj"))).shape
    assert shape.face_name(0) == shape.face_name("0") == shape.face_name((0.0, 0.0, -1.0))
    assert shape.face_name([0.1, 0.0, 1.0]) == shape.face_name(5)
    polyflap = World(SceneConfig()).shape
    assert polyflap.face_name([-1.0, 0.0, 0.0]) == "b" and polyflap.face_name(0) == "a"


def write(path: Path, text: str | bytes) -> Path:
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


@pytest.mark.parametrize(
    "mesh, scene, face",
    [
        ("missing.obj", "", None),
        ("garbage.stl", "", None),
        ("empty.obj", "", None),
        ("flat.obj", "", None),
        ("cube.obj", "scale = 0.0", None),
        ("cube.obj", "mass = -1.0", None),
        ("cube.obj", "", 17),
    ],
)
def test_bad_mesh_input_is_one_line_exit_2_and_no_plan(tmp_path, mesh, scene, face):
    write(tmp_path / "garbage.stl", b"solid x\nfacet normal nonsense\n\x00\x01")
    write(tmp_path / "empty.obj", "# nothing\n")
    write(tmp_path / "flat.obj", "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n")
    write(tmp_path / "cube.obj", (OBJECTS / "cube.obj").read_bytes())
    goal_face = "" if face is None else f"face = {face}\n"
    problem = write(
        tmp_path / "p.toml",
        f'[scene]\nobject = "mesh"\nmesh = "{mesh}"\n{scene}\n'
        f"[start]\nx = 0.0\ny = 0.0\n[goal]\nx = 0.0\ny = 0.05\n{goal_face}",
    )
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, "-m", "pushplan.cli", "plan", "--problem", str(problem), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("pushplan: error: "), result.stderr
    assert not (out / "plan.json").exists()


def test_faces_lists_the_stable_faces_and_draws_them(tmp_path):
    problem = tmp_path / "t.toml"
    problem.write_text(f'[scene]\nobject = "mesh"\nmesh = "{OBJECTS / "tblock.obj"}"\n')
    result = subprocess.run(
        [sys.executable, "-m", "pushplan.cli", "faces", "--problem", str(problem), "--pictures", str(tmp_path / "f")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("0: 0") and "down [0.000, 0.000, -1.000]" in lines[0]  # flat, as modelled
    stable = [line for line in lines if "cm high" in line]
    assert len(stable) >= 2
    assert len(list((tmp_path / "f").glob("face_*.png"))) == len(stable)


def test_the_goal_symmetry_is_a_problem_setting_and_a_flag(tmp_path):
    base = Problem(scene=SceneConfig(object="cylinder"), goal=Placement(0.0, 0.1, 30.0, symmetry="none"))
    assert base.symmetry == "none"
    with pytest.raises(PushplanError, match=r"goal\.symmetry"):
        Problem(goal=Placement(0.0, 0.1, symmetry="spin")).validated()
    path = tmp_path / "c.toml"
    base.save(path)
    assert Problem.load(path).symmetry == "none"
    out = tmp_path / "out"
    args = ["plan", "--problem", str(path), "--symmetry", "axis", "--max-nodes", "2", "--workers", "1"]
    subprocess.run([sys.executable, "-m", "pushplan.cli", *args, "--out", str(out)], capture_output=True, check=False)
    assert Problem.from_dict(json.loads((out / "plan.json").read_text())["problem"]).symmetry == "axis"
