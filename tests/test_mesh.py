"""Mesh objects, goal symmetry and rolling resistance (issue 19)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest

from inprocess import pushplan
from pushplan import Placement, Plan, PlannerConfig, Problem, Push, SceneConfig, World, plan, replay
from pushplan.actions import pushes as push_ops
from pushplan.errors import PushplanError
from pushplan.geometry.poses import quat_conj, quat_from_axis_angle, quat_mul, rotate, rotation_error_deg
from pushplan.sim import mesh as mesh_module

pytestmark = pytest.mark.sim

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
    result = pushplan("plan", "--problem", str(problem), "--out", str(out))
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("pushplan: error: "), result.stderr
    assert not (out / "plan.json").exists()


def test_faces_lists_the_stable_faces_and_draws_them(tmp_path):
    problem = tmp_path / "t.toml"
    problem.write_text(f'[scene]\nobject = "mesh"\nmesh = "{OBJECTS / "tblock.obj"}"\n')
    result = pushplan("faces", "--problem", str(problem), "--pictures", str(tmp_path / "f"))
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
    pushplan(*args, "--out", str(out))
    assert Problem.from_dict(json.loads((out / "plan.json").read_text())["problem"]).symmetry == "axis"


def cube_plan(seed: int = 1):
    """A short plan of the mesh cube (convex: no decomposition), a few iterations."""
    cfg = dataclasses.replace(PlannerConfig(), max_iterations=3, improve=0.0)
    problem = Problem(
        scene=SceneConfig(object="mesh", mesh=str(OBJECTS / "cube.obj"), mass=0.5),
        start=Placement(0.0, -0.04, 0.0),
        goal=Placement(0.0, 0.0, 0.0),
        planner=cfg,
        seed=seed,
    )
    return plan(problem, workers=1)


def pushplan_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return pushplan(*args, cwd=cwd)


def test_a_mesh_plan_keeps_its_mesh_beside_it_and_moves_with_its_folder(tmp_path):
    result = cube_plan()
    assert result.pushes
    (tmp_path / "out").mkdir()
    result.save(tmp_path / "out" / "plan.json")
    text = (tmp_path / "out" / "plan.json").read_text()
    data = json.loads(text)
    assert data["problem"]["scene"]["mesh"] == "cube.obj"  # beside it, named relative to its folder
    assert (tmp_path / "out" / "cube.obj").read_bytes() == (OBJECTS / "cube.obj").read_bytes()
    assert data["file_sha256"] == {"scene.mesh": hashlib.sha256((OBJECTS / "cube.obj").read_bytes()).hexdigest()}
    assert str(tmp_path) not in text and str(OBJECTS) not in text  # no machine's folders in it
    moved = tmp_path / "elsewhere" / "run-1"
    moved.parent.mkdir()
    (tmp_path / "out").rename(moved)
    work = tmp_path / "work"  # commands run from a folder of their own, not the plan's
    work.mkdir()
    replayed = pushplan_cli("replay", str(moved / "plan.json"), "--json", cwd=work)
    assert replayed.returncode == 0 and json.loads(replayed.stdout)["agrees"], replayed.stderr
    executed = pushplan_cli("execute", str(moved / "plan.json"), "--trials", "1", "--workers", "1", cwd=work)
    assert executed.returncode in (0, 1) and "reached the goal" in executed.stdout, executed.stderr
    # Saved again where it now is, it names the same file: no second copy.
    loaded = Plan.load(moved / "plan.json")
    loaded.save(moved / "plan.json")
    assert sorted(p.name for p in moved.iterdir()) == ["cube.obj", "execution-open.json", "plan.json"]


def test_a_plan_whose_mesh_changed_or_is_gone_is_refused_in_one_line(tmp_path):
    result = cube_plan()
    result.save(tmp_path / "plan.json")
    mesh = tmp_path / "cube.obj"
    mesh.write_text(
        mesh.read_text().replace("v 0.05000000 0.05000000 0.05000000", "v 0.06000000 0.05000000 0.05000000")
    )
    for command in ("replay", "execute", "view"):
        refused = pushplan_cli(command, str(tmp_path / "plan.json"), cwd=tmp_path)
        assert refused.returncode == 2, refused.stderr
        assert refused.stderr.strip().splitlines() == [
            f"pushplan: error: {tmp_path / 'plan.json'}: its scene.mesh {mesh} is not the file it was planned with "
            "(its SHA-256 differs): plan again with the file as it is now"
        ]
    assert not (tmp_path / "execution-open.json").exists()
    mesh.unlink()
    with pytest.raises(PushplanError, match=r"its scene\.mesh is not there: .*cube\.obj \(a plan names its files"):
        Plan.load(tmp_path / "plan.json")


def test_a_plan_beside_another_mesh_of_the_same_name_keeps_both(tmp_path):
    other = b"# another cube\n" + (OBJECTS / "cube.obj").read_bytes()
    (tmp_path / "cube.obj").write_bytes(other)
    result = cube_plan()
    result.save(tmp_path / "plan.json")
    named = json.loads((tmp_path / "plan.json").read_text())["problem"]["scene"]["mesh"]
    content = (OBJECTS / "cube.obj").read_bytes()
    assert named == f"cube-{hashlib.sha256(content).hexdigest()[:8]}.obj"
    assert (tmp_path / named).read_bytes() == content and (tmp_path / "cube.obj").read_bytes() == other
    assert replay(Plan.load(tmp_path / "plan.json")).agrees


def test_a_saved_problem_names_its_mesh_relative_to_itself(tmp_path):
    problem = Problem(scene=SceneConfig(object="mesh", mesh=str(OBJECTS / "cube.obj")))
    (tmp_path / "a").mkdir()
    problem.save(tmp_path / "a" / "p.toml")
    named = tomllib.loads((tmp_path / "a" / "p.toml").read_text())["scene"]["mesh"]
    assert not Path(named).is_absolute() and named.endswith("examples/objects/cube.obj")
    assert Problem.load(tmp_path / "a" / "p.toml").scene.mesh == str(OBJECTS / "cube.obj")


def test_simulate_pushes_a_mesh_object_from_its_file_or_from_a_problem(capsys):
    from pushplan.cli import main

    line = "--push=-0.2,0.02,0.03:0.1,0.02,0.03"  # off-centre: it slides and turns
    outcomes = []
    for args in (["--mesh", str(OBJECTS / "cube.obj")], ["--object", "box"]):  # both 10 cm, 0.5 kg
        assert main(["simulate", *args, line, "--json"]) == 0
        outcomes.append(json.loads(capsys.readouterr().out))
    cube, box = (np.array(o["pose"]) for o in outcomes)
    assert outcomes[0]["touched"] and outcomes[0]["translation_m"] > 0.1 and outcomes[0]["rotation_deg"] > 20
    assert np.linalg.norm(cube[:3] - box[:3]) < 0.002 and rotation_error_deg(cube, box) < 1.0
    # The push-T block at its problem's start (-7, -7.5 cm), pushed along +y through its stem.
    problem = Path(__file__).resolve().parents[1] / "examples" / "tblock.toml"
    assert main(["simulate", "--problem", str(problem), "--push=-0.07,-0.2,0.02:-0.07,-0.05,0.02", "--json"]) == 0
    tblock = json.loads(capsys.readouterr().out)
    assert tblock["touched"] and tblock["resting_face"] == "0" and 0.05 < tblock["translation_m"] < 0.15
    assert abs(tblock["pose"][0] + 0.07) < 0.01 and tblock["pose"][1] > -0.075 + 0.05
