"""Every arm behind the Robot interface: the Panda's kinematics against its DH table, IK, approach paths,
the tip on its line, plans that replay, the MJCF round trip, and bad MJCF input refused."""

import dataclasses
import itertools
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
import tomli_w

from conftest import easy_problem, without_timings
from inprocess import pushplan
from pushplan import Placement, Plan, PlannerConfig, Problem, SceneConfig, plan, replay
from pushplan.actions import pushes as push_ops
from pushplan.errors import PushplanError
from pushplan.robots.arm import NEAR_GAP, STANDOFF
from pushplan.robots.base import TIP_RADIUS
from pushplan.robots.ik import LINE_TOLERANCE, REACH_TOLERANCE, ArmIK
from pushplan.robots.motion import ApproachPlanner
from pushplan.robots.panda import PANDA_HOME, PANDA_LIMITS, PANDA_SPEEDS, dh_frames, panda_spec
from pushplan.robots.registry import robot_for
from pushplan.sim.world import World

pytestmark = pytest.mark.sim

ARMS = ("katana", "panda")
PANDA = SceneConfig(robot="panda")


def slide(scene: SceneConfig, seed: int = 2):
    """A 6 cm slide of the polyflap away from the arm's base, in reach of every arm."""
    problem = easy_problem(seed)
    return dataclasses.replace(
        problem, scene=scene, start=Placement(-0.10, -0.05, 0.0, "a"), goal=Placement(-0.04, -0.05, 0.0, "a")
    )


@pytest.fixture(scope="module")
def panda_plan():
    return plan(slide(PANDA), workers=1)


@pytest.fixture(scope="module")
def panda_file(tmp_path_factory):
    """The built-in Panda written out as an MJCF file, as a user would give one."""
    path = tmp_path_factory.mktemp("arm") / "panda.xml"
    path.write_text(panda_spec().to_xml())
    return path


def mjcf_scene(path, **changes) -> SceneConfig:
    arm = robot_for(PANDA)
    settings = {
        "robot": "mjcf",
        "robot_file": str(path),
        "tip_site": "fingertip",
        "base": (float(arm.base[0]), float(arm.base[1]), 0.0),
        "home": tuple(float(q) for q in PANDA_HOME),
        "joint_speeds": tuple(float(s) for s in PANDA_SPEEDS),
    }
    return SceneConfig(**{**settings, **changes})


def test_panda_forward_kinematics_match_its_dh_table():
    """The tip site against Franka's modified DH parameters: the flange plus the 0.10 m rod along joint 7's axis."""
    world = World(PANDA)
    arm = world.robot
    rng = np.random.default_rng(0)
    qpos = [world.model.joint(j).qposadr[0] for j in arm.joints]
    for _ in range(50):
        q = rng.uniform(PANDA_LIMITS[:, 0], PANDA_LIMITS[:, 1])
        world.data.qpos[qpos] = q
        mujoco.mj_kinematics(world.model, world.data)
        flange = dh_frames(q)[-1]
        expected = arm.base + flange[:3, 3] + 0.10 * flange[:3, 2]
        np.testing.assert_allclose(world.data.site(arm.tip_site).xpos, expected, atol=1e-9)


@pytest.mark.parametrize("name", ARMS)
def test_ik_reaches_sampled_points_to_a_millimetre_within_the_joint_limits(name):
    arm = robot_for(SceneConfig(robot=name))
    ik = ArmIK(arm)
    rng = np.random.default_rng(3)
    points = 0
    while points < 60:
        p = np.array([rng.uniform(-0.25, 0.25), rng.uniform(-0.3, 0.3), rng.uniform(0.016, 0.15)])
        if not arm.reaches(p[0], p[1]):
            continue
        points += 1
        q = ik.solve(p)
        assert q is not None, f"no IK solution for {p}"
        assert np.all(q >= arm.limits[:, 0]) and np.all(q <= arm.limits[:, 1])
        assert np.linalg.norm(ik.tip(q) - p) <= REACH_TOLERANCE


def test_the_panda_keeps_its_elbow_up_and_its_finger_down():
    """The posture task on the redundant joints: the elbow up, in the vertical plane of the arm, the finger down."""
    world = World(PANDA)
    arm = world.robot
    ik = ArmIK(arm)
    for point in ([-0.1, -0.2, 0.03], [0.1, 0.15, 0.03], [0.2, 0.0, 0.05], [-0.1, 0.0, 0.02]):
        q = ik.solve(np.array(point))
        assert q is not None
        world.driver.hold(q)
        mujoco.mj_kinematics(world.model, world.data)
        elbow, wrist = world.data.body("arm/panda_link4").xpos, world.data.body("arm/panda_link6").xpos
        assert elbow[2] > wrist[2] + 0.2 and wrist[2] > point[2] + 0.15
        assert abs(q[2]) < 0.05 and abs(q[4]) < 0.05  # no roll of the upper arm or forearm: elbow in the plane
        rod = world.data.site(arm.tip_site).xpos - world.data.body("arm/panda_link7").xpos
        assert rod[2] / np.linalg.norm(rod) < -0.6  # at least 37 degrees below the horizontal


@pytest.mark.parametrize("name", ARMS)
def test_an_approach_around_the_object_is_collision_free_at_every_checked_state(name):
    world = World(SceneConfig(robot=name))
    arm = world.robot
    world.place_object(world.placement_pose(Placement(-0.05, 0.0, 0.0, "b")))
    planner = ApproachPlanner(world.model, arm)
    planner.set_scene(world.data.qpos)
    ik = ArmIK(arm)
    # From one side of the object to the other, low down: the straight joint motion goes through it.
    q_from, q_to = ik.solve(np.array([-0.05, -0.14, 0.03])), ik.solve(np.array([-0.05, 0.14, 0.03]))
    n = 60
    assert not all(planner.valid(q_from + (q_to - q_from) * s) for s in np.linspace(0, 1, n))
    path = planner.plan(q_from, q_to, seed=1)
    assert path is not None and len(path) > 2
    np.testing.assert_array_equal(path[0], q_from)
    np.testing.assert_array_equal(path[-1], q_to)
    for a, b in itertools.pairwise(path):
        for s in np.linspace(0.0, 1.0, n):
            assert planner.valid(a + (b - a) * s)


def test_the_approach_checker_sees_every_body_that_is_not_the_arm():
    """A body in the scene with collision bits of its own (an obstacle) is still in the arm's way."""
    arm = robot_for(PANDA)
    q = ArmIK(arm).solve(np.array([0.0, 0.2, 0.05]))

    def checker(obstacle: bool) -> ApproachPlanner:
        spec = mujoco.MjSpec()
        spec.compiler.degree = False
        spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1.0, 1.0, 0.01])
        box = spec.worldbody.add_body(name="object", pos=[0.5, 0.5, 0.5])
        box.add_freejoint(name="object")
        box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.01, 0.01])
        if obstacle:  # a post the tip's link passes through, with bits no arm geom collides with
            spec.worldbody.add_geom(
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[0.03, 0.2, 0],
                pos=[0.0, 0.2, 0.2],
                contype=64,
                conaffinity=64,
            )
        arm.add_to(spec)
        planner = ApproachPlanner(spec.compile(), arm)
        planner.set_scene(planner.data.qpos.copy())
        return planner

    assert checker(obstacle=False).valid(q)
    assert not checker(obstacle=True).valid(q)


@pytest.mark.parametrize("name", ARMS)
def test_an_arms_push_starts_just_short_of_the_object_and_first_touches_it_pushing(name):
    """The approach ends NEAR_GAP short of where the tip first meets the object, one joint segment on from
    a standoff STANDOFF behind on the line: the tip comes to rest clear of the object, and touches it pushing."""
    world = World(SceneConfig(robot=name))
    cfg = PlannerConfig()
    pose = world.place_at_rest(Placement(-0.05, 0.0, 30.0, "a"), cfg.settle_time)
    state = world.snapshot()
    pushes = push_ops.sample_pushes_inplace(
        world, pose, np.random.default_rng(0), 8, cfg.push_distance, cfg.push_speed, cfg.dt
    )
    assert len(pushes) == 8
    ik, approach = ArmIK(world.robot), world.driver.approach
    for push in pushes:
        world.restore(state)
        approach.set_scene(world.data.qpos)
        assert approach.tip_clearance(push.start) <= NEAR_GAP
        direction = (push.end - push.start) / push.length
        behind = push.start - ik.tip(push.motion.approach[-2, 1:])  # where the approach planner's path ends
        assert 0.0 < behind @ direction <= STANDOFF + 1e-3
        assert np.linalg.norm(behind - (behind @ direction) * direction) < 2e-3  # on the line
        assert push_ops.begin(world, push)
        world.step(world.steps_for(0.2))  # the arm at rest where the approach ends
        assert not world.tip_touches_object() and world.tip_clearance() > 0.0
        touched = next(
            (
                k
                for k in range(push.periods(cfg.dt))
                if push_ops.advance(world, push, k, cfg.dt) or world.tip_touches_object()
            ),
            None,
        )
        assert touched is not None


@pytest.mark.parametrize("name", ARMS)
def test_the_servos_keep_the_tip_on_a_tracked_line(name):
    """Differential IK at the control rate, executed through the position servos: the tip stays on its line."""
    world = World(SceneConfig(robot=name))
    ik = ArmIK(world.robot)
    start, end = np.array([-0.2, 0.2, 0.04]), np.array([0.0, 0.2, 0.04])  # clear of the object
    path = ik.track_line(ik.solve(start), start, end, 0.1, 0.05)
    assert path is not None and len(path) == 41
    world.place_object(world.placement_pose(Placement(0.0, -0.15, 0.0, "a")))
    trajectory = np.column_stack([np.arange(len(path)) * 0.05, path])
    world.driver.hold(path[0])
    tip, worst = world.data.site(world.robot.tip_site), 0.0
    for k in range(len(path) - 1):
        world.driver.drive(trajectory[k : k + 2])
        along = np.clip((tip.xpos - start) @ (end - start) / np.sum((end - start) ** 2), 0.0, 1.0)
        worst = max(worst, float(np.linalg.norm(tip.xpos - (start + along * (end - start)))))
    assert worst <= LINE_TOLERANCE
    assert np.linalg.norm(tip.xpos - end) < 0.005


def test_a_panda_plan_names_its_robot_and_replays_exactly_from_its_file(panda_plan, tmp_path):
    assert panda_plan.success
    panda_plan.save(tmp_path / "plan.json")
    data = json.loads((tmp_path / "plan.json").read_text())
    assert data["robot"] == {"name": "panda", "joints": [f"arm/panda_j{i}" for i in range(1, 8)]}
    for push in data["pushes"]:
        for part in ("approach", "push", "retreat"):
            rows = np.array(push["joints"][part])
            assert rows.shape[1] == 8 and np.all(np.diff(rows[:, 0]) > 0)
            assert np.all(rows[:, 1:] >= PANDA_LIMITS[:, 0]) and np.all(rows[:, 1:] <= PANDA_LIMITS[:, 1])
    result = replay(Plan.load(tmp_path / "plan.json"))
    assert result.agrees and result.translation_diff_m == 0.0


def test_the_panda_written_as_mjcf_and_loaded_back_plans_the_same(panda_plan, panda_file, tmp_path):
    """The MJCF round trip: `robot = "mjcf"` on the built-in Panda's file gives the same plan, timings aside."""
    problem = slide(mjcf_scene(panda_file))
    (tmp_path / "arm").mkdir()
    (tmp_path / "arm" / "panda.xml").write_text(panda_file.read_text())
    data = problem.to_dict()
    data["scene"]["robot_file"] = "arm/panda.xml"  # relative to the problem file
    (tmp_path / "problem.toml").write_text(tomli_w.dumps(data))
    loaded = Problem.load(tmp_path / "problem.toml")
    assert loaded.scene.robot_file == str((tmp_path / "arm" / "panda.xml").resolve())
    result = plan(loaded, workers=1)
    ours, theirs = without_timings(result.to_dict()), without_timings(panda_plan.to_dict())
    for d in (ours, theirs):
        d.pop("problem"), d.pop("problem_digest"), d.pop("robot"), d.pop("file_sha256", None)
    assert ours == theirs
    assert result.to_dict()["robot"]["joints"] == panda_plan.to_dict()["robot"]["joints"]
    assert replay(result).agrees


def _no_site(path):
    return {"tip_site": "nowhere"}


def _missing_file(path):
    return {"robot_file": str(path.parent / "missing.xml")}


def _not_xml(path):
    """A file cut short: the error says where MuJoCo stopped reading it."""
    broken = path.parent / "broken.xml"
    broken.write_text("<mujoco><worldbody><body")
    return {"robot_file": str(broken)}


def _no_hinges(path):
    """An arm of one slide joint: nothing the planner can turn."""
    xml = path.parent / "slider.xml"
    xml.write_text(
        '<mujoco><worldbody><body name="b"><joint name="s" type="slide" axis="1 0 0"/>'
        '<geom size="0.02"/><site name="fingertip" pos="0 0 0.1"/></body></worldbody></mujoco>'
    )
    return {"robot_file": str(xml), "home": None, "joint_speeds": None}


def _too_high(path):
    return {"base": (-0.35, 0.0, 0.0), "robot_file": str(_raised(path))}


def _raised(path):
    """The Panda on a 1.5 m column: its tip no longer gets down to the table."""
    spec = mujoco.MjSpec.from_file(str(path))
    spec.body("panda_link0").pos = [0.0, 0.0, 1.5]
    out = path.parent / "raised.xml"
    out.write_text(spec.to_xml())
    return out


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_missing_file, "robot_file not found"),
        (_not_xml, "Line number=1"),  # where: its first line alone is "XML parse error 6:"
        (_no_site, "no such site"),
        (_no_hinges, "no hinge joints"),
        (_too_high, "cannot reach the table"),
    ],
)
def test_bad_mjcf_input_is_refused_with_one_line_and_exit_2(panda_file, tmp_path, change, message):
    scene = mjcf_scene(panda_file, **change(panda_file))
    with pytest.raises(PushplanError, match=message):
        robot_for(scene)
    problem = slide(scene).to_dict()
    (tmp_path / "problem.toml").write_text(tomli_w.dumps(problem))
    result = pushplan("plan", "--problem", str(tmp_path / "problem.toml"), "--out", str(tmp_path))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pushplan: error:") and message in lines[0]
    assert not (tmp_path / "plan.json").exists()


def test_a_tip_radius_other_than_the_fingers_keeps_pushes_above_the_table(panda_file):
    world = World(mjcf_scene(panda_file, tip_radius=0.01))
    assert world.robot.tip_radius == 0.01 != TIP_RADIUS
    assert world.model.geom("finger_tip").size[0] == 0.01


def test_a_panda_plan_executes_as_planned_open_and_closed_loop_and_renders(panda_plan, tmp_path):
    from pushplan.execution.loop import ExecutionConfig, execute_plan
    from pushplan.render.frames import render_plan
    from pushplan.sim.perturb import Perturbation

    for closed_loop in (False, True):
        report = execute_plan(panda_plan, Perturbation(), ExecutionConfig(trials=1, closed_loop=closed_loop))
        assert report.per_trial[0].final_pose == panda_plan.final_pose.tolist()
    written = render_plan(panda_plan, frames=tmp_path / "frames", width=160, height=120)
    assert len(written) == len(panda_plan.pushes) + 2
    import imageio.v3 as iio

    assert np.any(iio.imread(written[0]) != iio.imread(written[-2]))  # the start and after the last push


def test_the_shipped_mjcf_problem_is_the_built_in_panda_written_out():
    from pushplan.config.files import SHIPPED

    assert (SHIPPED / "panda.xml").read_text().split("\n", 1)[1] == panda_spec().to_xml()
    scene = Problem.load("mjcf_panda").scene
    ours, builtin = robot_for(scene), robot_for(PANDA)
    assert ours.describe()["joints"] == builtin.describe()["joints"]
    assert (ours.min_reach, ours.max_reach) == (builtin.min_reach, builtin.max_reach)


def test_an_mjcf_setting_for_another_robot_is_refused():
    with pytest.raises(PushplanError, match=r'scene\.robot_file is a setting of robot = "mjcf", not of katana'):
        Problem(scene=SceneConfig(robot="katana", robot_file="arm.xml")).validated()
    with pytest.raises(PushplanError, match=r"unknown robot 'ur5'; choose finger, katana, panda, mjcf"):
        Problem(scene=SceneConfig(robot="ur5")).validated()


@pytest.mark.slow
def test_the_shipped_mjcf_problem_plans_the_default_flip_as_the_built_in_panda():
    """The round trip on the default problem (about 2 minutes): problems/mjcf_panda.toml against robot = "panda"."""
    budget = PlannerConfig(max_iterations=400, time_limit=1e6)
    builtin = plan(Problem(scene=PANDA, planner=budget, seed=0), workers=1)
    loaded = Problem.load("mjcf_panda")
    from_file = plan(dataclasses.replace(loaded, planner=budget), workers=1)
    ours, theirs = without_timings(from_file.to_dict()), without_timings(builtin.to_dict())
    for d in (ours, theirs):
        d.pop("robot"), d.pop("problem_digest"), d.pop("file_sha256", None), d["problem"].pop("scene")
    assert builtin.success and ours == theirs


SMALL_ARM = """<mujoco><compiler angle="radian"/><worldbody>
  <geom name="floor" type="plane" size="1 1 0.1"/>
  <body name="base">
    <geom type="cylinder" size="0.05 0.02" pos="0 0 0.02"/>
    <body name="shoulder" pos="0 0 0.1">
      <joint name="pan" axis="0 0 1" range="-3 3"/>
      <geom name="low" type="capsule" size="0.04 0.03" pos="0 0 -0.026"/>
      <body name="upper" pos="0 0 0.1">
        <joint name="lift" axis="0 1 0" range="-0.5 2.5"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
        <body name="fore" pos="0.3 0 0">
          <joint name="elbow" axis="0 1 0" range="-2.5 2.5"/>
          <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.025"/>
          <body name="hand" pos="0.25 0 0">
            <joint name="wrist" axis="0 1 0" range="-2.5 2.5"/>
            <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.005"/>
            <site name="tip" pos="0.12 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </body>
</worldbody>
<actuator><position joint="pan" kp="100" forcerange="-40 40"/></actuator>
</mujoco>"""


def test_an_mjcf_arm_whose_shoulder_sits_low_on_its_base_plans_and_replays(tmp_path):
    """A link only the pan joint turns keeps its height: its nearness to the table is no collision."""
    (tmp_path / "arm.xml").write_text(SMALL_ARM)
    scene = SceneConfig(
        robot="mjcf",
        robot_file=str(tmp_path / "arm.xml"),
        tip_site="tip",
        base=(-0.35, 0.0, 0.0),
        home=(0.0, -0.5, 0.6, 1.2),
    )
    world = World(scene)
    arm = world.robot
    assert arm.joints == ("arm/pan", "arm/lift", "arm/elbow", "arm/wrist") and arm.pan == 0
    assert world.model.actuator("arm/pan").forcerange[1] == 40.0  # the file's torque limit, on the planner's servo
    assert world.model.nu == 4  # the file's one actuator replaced by four servos
    checker = ApproachPlanner(world.model, arm)
    world.place_object(world.placement_pose(Placement(0.1, 0.2, 0.0, "a")))
    checker.set_scene(world.data.qpos)
    assert checker.valid(arm.home)
    assert world.data.geom("arm/low").xpos[2] - 0.07 < 0.005  # 4 mm above the table, inside the clearance
    problem = slide(scene)
    result = plan(
        dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, max_iterations=4)), workers=1
    )
    assert result.pushes and replay(result).agrees


def test_a_plan_keeps_a_standalone_mjcf_file_beside_it_and_names_one_with_meshes_where_it_is(tmp_path):
    """An arm's MJCF file that names no other file travels with the plan; one that names its meshes stays put, and
    the plan names it relative to its own folder (with its SHA-256, as every file a plan names)."""
    arms = tmp_path / "arms"
    arms.mkdir()
    (arms / "arm.xml").write_text(SMALL_ARM)
    (arms / "cube.obj").write_bytes((Path(__file__).parents[1] / "examples" / "objects" / "cube.obj").read_bytes())
    looks = '<geom type="mesh" mesh="looks" contype="0" conaffinity="0"/>'
    # `file = "..."`, spaced: valid XML, and the file still names a mesh.
    meshy = SMALL_ARM.replace("<worldbody>", '<asset><mesh name="looks" file = "cube.obj"/></asset><worldbody>')
    (arms / "meshy.xml").write_text(meshy.replace('<body name="base">', f'<body name="base">{looks}'))
    pose = np.array([0.0, 0.0, 0.05, 1.0, 0.0, 0.0, 0.0])
    for name, named in (("arm.xml", "arm.xml"), ("meshy.xml", "../arms/meshy.xml")):
        scene = SceneConfig(
            robot="mjcf",
            robot_file=str(arms / name),
            tip_site="tip",
            base=(-0.35, 0.0, 0.0),
            home=(0.0, -0.5, 0.6, 1.2),
        )
        out = tmp_path / f"plan-{name}"
        out.mkdir()
        Plan(slide(scene).validated(), pose, pose, [], False).save(out / "plan.json")
        data = json.loads((out / "plan.json").read_text())
        assert data["problem"]["scene"]["robot_file"] == named and "scene.robot_file" in data["file_sha256"]
        assert (out / "arm.xml").is_file() == (name == "arm.xml")
        assert Plan.load(out / "plan.json").problem.scene.robot_file == str((out / named).resolve())
    moved = tmp_path / "moved" / "plan"
    moved.parent.mkdir()
    (tmp_path / "plan-arm.xml").rename(moved)
    assert Plan.load(moved / "plan.json").problem.scene.robot_file == str(moved / "arm.xml")
