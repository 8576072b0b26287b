"""What a new user trips over in the first hour (issue 31): plan files edited by hand, errors in the words typed,
MJCF angles, worlds mixed in calibration, mesh faces, the missing small commands."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import easy_problem
from pushplan.cli import COMMANDS, main
from pushplan.errors import PushplanError

SUITE = Path(__file__).resolve().parents[1] / "benchmarks" / "suite"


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
    moved = "it ends 5.000 cm and 0.000 deg from the plan's final_pose"
    for change, said in (
        (lambda d: d["final_pose"].__setitem__(1, d["final_pose"][1] + 0.05), moved),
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


def test_plot2d_draws_one_plan_from_above(plan_file, capsys):
    import imageio.v3 as iio
    import numpy as np

    assert main(["plot2d", str(plan_file)]) == 0
    picture = plan_file.with_suffix(".png")
    assert f"wrote {picture}" in capsys.readouterr().out
    pixels = iio.imread(picture)[..., :3].reshape(-1, 3).astype(int)
    orange = np.all(np.abs(pixels - [255, 127, 14]) < 30, axis=1)  # the push arrows (tab:orange)
    green = np.all(np.abs(pixels - [44, 160, 44]) < 30, axis=1)  # the goal's outline (tab:green)
    assert orange.sum() > 50 and green.sum() > 200
    assert main(["plot2d", str(plan_file), "--out", str(plan_file.parent / "top.gif")]) == 2
    assert "--out must end in .png, .pdf or .svg" in one_line_error(capsys)
    assert not list(plan_file.parent.glob("*.gif")) and not list(plan_file.parent.glob(".*part*"))


@pytest.mark.parametrize(
    ("args", "suggested"),
    [
        (["plan", "--time-limt", "3"], "unknown option --time-limt; did you mean '--time-limit'?"),
        (["plan", "--scene.frction=0.3"], "unknown option --scene.frction; did you mean '--scene.friction'?"),
        (["replay", "plan.json", "--vdeo", "x.mp4"], "unknown option --vdeo; did you mean '--video'?"),
        (["plam"], "unknown command 'plam'; did you mean 'plan'?"),
        (["plan", "--planner", "greedi"], "--planner must be one of"),
    ],
)
def test_a_mistyped_flag_or_command_gets_a_did_you_mean(args, suggested, capsys):
    assert main(args) == 2
    assert suggested in one_line_error(capsys)


def test_a_mistyped_key_in_a_problem_file_gets_a_did_you_mean(tmp_path, capsys):
    for text, said in (
        ("[scene]\nfrction = 0.3\n", "[scene]: unknown key 'frction'; did you mean 'friction'?"),
        ("[planer]\npushes = 3\n", "unknown key 'planer'; did you mean 'planner'?"),
        ("[scene]\ncolour = 'red'\n", "unknown key 'colour'; allowed: "),
    ):
        (tmp_path / "p.toml").write_text(text)
        assert main(["plan", "--problem", str(tmp_path / "p.toml"), "--out", str(tmp_path / "out")]) == 2
        assert said in one_line_error(capsys)


def test_bench_picks_problems_by_name_or_pattern():
    from pushplan.studies.bench import BenchConfig

    assert list(BenchConfig(suite=SUITE, only=("box-04-turn-45",)).problems()) == ["box-04-turn-45"]
    assert list(BenchConfig(suite=SUITE, only=("box-0[12]*", "polyflap-01-*")).problems()) == [
        "box-01-slide-5cm",
        "box-02-slide-15cm",
        "polyflap-01-slide-5cm",
    ]
    with pytest.raises(PushplanError, match=r"has no problem 'box-turn-45'; did you mean 'box-04-turn-45'\?"):
        BenchConfig(suite=SUITE, only=("box-turn-45",)).problems()


def test_bench_refuses_an_unknown_problem_before_writing(tmp_path, capsys):
    out = tmp_path / "bench"
    assert main(["bench", "--out", str(out), "--suite", str(SUITE), "--problems", "nothing-like-it"]) == 2
    assert "--problems: " in one_line_error(capsys) and not out.exists()


def test_plan_in_python_takes_the_planner_and_settings_as_keywords():
    import pushplan

    result = pushplan.plan(easy_problem(), planner="greedy", time_limit=20.0, pushes=6, seed=4, workers=1)
    assert result.stats.planner == "greedy" and result.problem.seed == 4
    assert result.problem.planner.time_limit == 20.0 and result.problem.planner.pushes == 6
    with pytest.raises(PushplanError, match=r"no setting 'time_limt'; did you mean 'time_limit'\?"):
        pushplan.plan(easy_problem(), time_limt=3)
    with pytest.raises(PushplanError, match=r"unknown planner 'greedi'; did you mean 'greedy'\?"):
        pushplan.plan(easy_problem(), planner="greedi")


def test_planned_push_attributes_are_named_as_in_plan_json(easy_plan):
    first = easy_plan.pushes[0]
    written = easy_plan.to_dict()["pushes"][0]
    for key in ("resting_face", "periods", "pose", "node"):
        assert json.loads(json.dumps(getattr(first, key) if key != "pose" else first.pose.tolist())) == written[key]
    assert first.obstacle_poses is first.obstacles is None


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_shows_each_value_by_its_own_name(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    shown = capsys.readouterr().out
    assert "{None}" not in shown and "{[" not in shown and "{None," not in shown


def test_calibrate_refuses_pushes_from_different_worlds_and_fits_one_by_trial(easy_plan, tmp_path, capsys):
    from pushplan.execution.loop import ExecutionConfig, execute_remote
    from test_live import robot_sim

    plan_file, record = tmp_path / "plan.json", tmp_path / "pushes.jsonl"
    easy_plan.save(plan_file)
    rows: list[dict] = []
    with robot_sim(plan_file, "--perturb", "friction=0.4", "--seed", "5", "--connections", "2") as (address, proc):
        report = execute_remote(easy_plan, address, ExecutionConfig(trials=2), record=rows.append)
        said = [proc.stdout.readline() for _ in range(2)]  # robot-sim says what it drew for each world
    for trial, line in enumerate(said):
        friction = report.per_trial[trial].factors["friction"]
        assert line.startswith(f"robot-sim: trial {trial}, perturbed friction=0.4 seed 5 trial {trial}: "), line
        assert f"friction x{friction:.3f}, finger friction x" in line
    pushes = [row for row in rows if row["kind"] == "push"]
    assert {row["world"] for row in pushes} == {f"perturbed friction=0.4 seed 5 trial {t}" for t in (0, 1)}
    record.write_text("".join(json.dumps(row) + "\n" for row in rows))
    args = ["calibrate", str(record), "--problem", str(plan_file), "--out", str(tmp_path / "c.toml")]
    assert main([*args, "--max-evaluations", "5"]) == 2
    line = one_line_error(capsys)
    assert "holds pushes from 2 different worlds" in line and "fit one world with --trial T (trials here: 0, 1)" in line
    assert not (tmp_path / "c.toml").exists()
    assert main([*args, "--max-evaluations", "5", "--trial", "1"]) == 0 and (tmp_path / "c.toml").exists()


def test_calibrate_fits_the_pushes_of_one_unperturbed_world_together(easy_plan, tmp_path):
    from pushplan.execution.calibrate import read_records
    from pushplan.execution.loop import ExecutionConfig, execute_plan
    from pushplan.sim.perturb import Perturbation

    record = tmp_path / "pushes.jsonl"
    with record.open("w") as rows:  # only the start moves: the same physics in every trial
        execute_plan(
            easy_plan,
            Perturbation(pose=0.002),
            ExecutionConfig(trials=2),
            record=lambda r: rows.write(json.dumps(r) + "\n"),
        )
    pushes, _ = read_records(record, easy_plan.problem)
    assert {p.world for p in pushes} == {"the model"} and {p.trial for p in pushes} == {0, 1}


PRISMS = {
    "hexagonal, flat": (6, 0.08, 0.04),
    "hexagonal, tall": (6, 0.05, 0.12),
    "octagonal, flat": (8, 0.08, 0.04),
    "octagonal, tall": (8, 0.05, 0.12),
    "32-sided cylinder": (32, 0.06, 0.10),
    "32-sided disc": (32, 0.06, 0.02),
}
"""Prisms as mesh files: sides, across corners [m], height [m]. Each rests on both caps and on its sides."""


def prism_scene(folder: Path, name: str):
    import trimesh

    from pushplan import SceneConfig

    sides, across, height = PRISMS[name]
    path = folder / f"{name.replace(' ', '_').replace(',', '')}.obj"
    trimesh.creation.cylinder(radius=across / 2, height=height, sections=sides).export(path)
    return SceneConfig(object="mesh", mesh=str(path))


@pytest.fixture
def own_mesh_cache(tmp_path_factory, monkeypatch):
    from pushplan.sim import mesh as mesh_module

    monkeypatch.setenv(mesh_module.CACHE_ENV, str(tmp_path_factory.getbasetemp() / "mesh-cache"))


@pytest.mark.parametrize("name", sorted(PRISMS))
def test_a_prism_mesh_rests_on_its_caps_and_its_sides(name, tmp_path, own_mesh_cache):
    """Every face a person calls stable is: both caps (its centre of mass half its height up) and the sides
    (the inscribed radius up); a hexagonal cap's contact chatters in MuJoCo, and still it rests."""
    import math

    from pushplan import World

    sides, across, height = PRISMS[name]
    world = World(prism_scene(tmp_path, name))
    faces = world.shape.faces
    assert set(world.rest) == {f.name for f in faces}, f"not stable: {set(f.name for f in faces) - set(world.rest)}"
    caps = [f for f in faces if abs(f.normal[2]) > 0.99]
    assert len(caps) == 2 and len(faces) > 2
    for face in faces:
        up = height / 2 if face in caps else across / 2 * math.cos(math.pi / sides)
        assert world.rest[face.name][0] == pytest.approx(up, abs=0.002), face.name


def test_a_hexagonal_prism_plans_a_slide_on_its_cap_and_replays(tmp_path, own_mesh_cache):
    import dataclasses

    import pushplan

    scene = prism_scene(tmp_path, "hexagonal, flat")
    problem = pushplan.Problem(
        scene=scene, start=pushplan.Placement(0.0, -0.03, 0.0, 0), goal=pushplan.Placement(0.0, 0.03, 0.0, 0)
    )
    problem = dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, goal_tolerance_deg=20.0))
    result = pushplan.plan(problem, workers=1, improve=0.0, time_limit=60.0)
    assert result.success and result.pushes[-1].resting_face == "0"
    assert pushplan.replay(result).agrees


STANDING_TALL = {("hexagonal, tall", "0"), ("octagonal, tall", "0"), *(("32-sided disc", str(i)) for i in range(2, 11))}
"""Precarious rests: tall prisms on a cap (12 cm tall, 5 cm across) and the disc on its rim (a coin on its edge,
6 cm across, 2 cm thick): seed 1 found no push in 120 s that slides the hexagonal one, nor the disc, 6 cm and leaves
it resting so (checked; the octagonal one not yet): a planning limit, not a face's. (The flat prisms on every face,
and the 32-sided cylinder standing, plan; the cylinder lying is checked with its goal's symmetry `axis`.)"""


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PRISMS))
def test_every_stable_face_of_a_prism_mesh_plans_from_and_to_it(name, tmp_path, own_mesh_cache):
    import pushplan
    from pushplan import World

    scene = prism_scene(tmp_path, name)
    round_ = "axis" if PRISMS[name][0] > 8 else None  # a 32-sided can rolled about its axis is where it should be
    failed = []
    for face in World(scene).rest:
        start = pushplan.Placement(0.0, -0.03, 0.0, face)
        goal = pushplan.Placement(0.0, 0.03, 0.0, face, symmetry=round_)
        problem = pushplan.Problem(scene=scene, start=start, goal=goal, seed=1)
        result = pushplan.plan(problem, workers=1, improve=0.0, time_limit=120.0, goal_tolerance_deg=20.0)
        assert pushplan.replay(result).agrees
        if not result.success:
            failed.append((name, face))
    assert set(failed) <= STANDING_TALL, failed


def in_view(points, camera, fovy_deg: float, aspect: float) -> bool:
    """Do all `points` lie inside the picture of MuJoCo's free camera `camera`?"""
    import math

    import numpy as np

    az, el = math.radians(camera.azimuth), math.radians(camera.elevation)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = np.asarray(points) - (np.array(camera.lookat) - camera.distance * forward)
    depth = rel @ forward
    tan_y = math.tan(math.radians(fovy_deg) / 2)
    return bool(np.all(depth > 0) and np.all(np.abs(rel @ up) <= tan_y * depth * 1.0001)) and bool(
        np.all(np.abs(rel @ right) <= tan_y * aspect * depth * 1.0001)
    )


def test_an_arm_plans_key_frames_frame_the_whole_arm_and_the_object(tmp_path):
    import numpy as np

    from pushplan import Plan, Problem, SceneConfig, World
    from pushplan.render.frames import CameraConfig, Renderer, plan_camera, scene_points

    problem = Problem(scene=SceneConfig(robot="katana"), seed=0)
    world = World(problem.scene)
    start = world.place_at_rest(problem.start, 3.0)
    still = Plan(problem, start, world.placement_pose(problem.goal), [], False)
    camera = plan_camera(still, 640, 480)
    fovy = float(world.model.vis.global_.fovy)
    assert in_view(scene_points(world), camera, fovy, 640 / 480)
    assert not in_view(scene_points(world), CameraConfig(), fovy, 640 / 480)  # the fixed camera cut the arm off
    # Drawn: the arm's pixels (a render with it against one without) keep off the picture's edges.
    renderer = Renderer(world, None, 640, 480, camera)
    with_arm = renderer.render()
    arm = world.model.geom_bodyid >= world.model.body("object").id + 1
    world.model.geom_rgba[arm, 3] = 0.0
    without = renderer.render()
    renderer.close()
    drawn = np.any(with_arm != without, axis=2)
    assert drawn.sum() > 2000 and not (drawn[0].any() or drawn[-1].any() or drawn[:, 0].any() or drawn[:, -1].any())


def test_a_push_arrow_is_as_thick_in_pixels_however_far_the_camera_is(easy_plan):
    import numpy as np

    from pushplan import World
    from pushplan.render.frames import CameraConfig, PushMark, Renderer

    def orange_pixels(distance: float) -> int:
        world = World(easy_plan.problem.scene)
        world.place_object(easy_plan.start_pose)
        renderer = Renderer(world, None, 640, 480, CameraConfig(distance=distance, lookat=(0.0, -0.15, 0.03)))
        start, end = np.array([0.0, -0.25, 0.03]), np.array([0.0, -0.15, 0.03])
        renderer.mark = PushMark(1, 1, start, end, end, None)
        image = renderer.render().astype(int)
        renderer.close()
        r, g, b = image[..., 0], image[..., 1], image[..., 2]
        return int(((r > 200) & (g > 70) & (g < 160) & (b < 60)).sum())

    near, far = orange_pixels(0.95), orange_pixels(1.9)
    assert near > 150  # 10 cm of arrow at the default distance: plainly visible at 640 x 480
    assert far > 0.35 * near  # twice as far: half as long, as thick


def test_a_face_picture_shows_the_objects_axes(tmp_path):
    import imageio.v3 as iio

    from pushplan import Problem, World
    from pushplan.render.frames import render_faces

    world = World(Problem().scene)
    written = render_faces(world, tmp_path)
    assert len(written) == len(world.rest)
    for path in written:
        image = iio.imread(path)[..., :3].astype(int)
        r, g, b = image[..., 0], image[..., 1], image[..., 2]
        red = (r > 150) & (g < 70) & (b < 70)
        blue = (b > 150) & (r < 90) & (g < 120)
        assert red.sum() > 30 and blue.sum() > 30, path.name


def test_the_viewer_says_the_face_and_frames_every_tree_node(easy_plan):
    viser = pytest.importorskip("viser", reason="the viewer's optional extra: pip install 'pushplan[view]'")
    import math

    import numpy as np

    from pushplan.render.frames import CameraConfig
    from pushplan.viewer.page import PAGE_ASPECT, TREE_LIFT, PlanPage, start_server, stop_server
    from pushplan.viewer.scene import record

    assert viser
    server = start_server("127.0.0.1", 0)
    try:
        world, rec = record(easy_plan)
        page = PlanPage(server, easy_plan, world, rec)
        try:
            assert f"resting on face {easy_plan.pushes[0].resting_face}" in page.panel.content
            camera = server.initial_camera
            position, look_at = np.asarray(camera.position), np.asarray(camera.look_at)
            offset = look_at - position
            distance = float(np.linalg.norm(offset))
            az = math.degrees(math.atan2(offset[1], offset[0]))
            el = math.degrees(math.asin(offset[2] / distance))
            seen = CameraConfig(azimuth=az, elevation=el, distance=distance, lookat=tuple(look_at))
            nodes = np.asarray(easy_plan.tree.poses)[:, :3] + [0.0, 0.0, TREE_LIFT]
            assert in_view(nodes, seen, math.degrees(camera.fov), PAGE_ASPECT)
        finally:
            page.close()
    finally:
        stop_server(server)


def test_a_plan_whose_tree_skipped_iterations_loads(plan_file, capsys):
    """An iteration that adds no node leaves a gap in tree.iterations: they are iteration numbers, not nodes."""
    n = len(json.loads(plan_file.read_text())["tree"]["parents"])
    edited(plan_file, lambda d: d["tree"].__setitem__("iterations", [3 * i for i in range(n)]))
    assert main(["plot2d", str(plan_file)]) == 0
    edited(plan_file, lambda d: d["tree"].__setitem__("parents", [n] * n))
    assert main(["plot2d", str(plan_file)]) == 2
    assert "tree.parents must be" in one_line_error(capsys)
