"""The Katana arm: its kinematics against the closed form, IK, approach paths, and plans it executes."""

import dataclasses
import json

import mujoco
import numpy as np
import pytest

from conftest import easy_problem, without_timings
from inprocess import pushplan
from pushplan import Placement, Plan, SceneConfig, plan, replay
from pushplan.actions.pushes import execute
from pushplan.config.files import dict_digest
from pushplan.errors import PushplanError
from pushplan.execution.robot_io import observed_in
from pushplan.robots.arm import RETREAT_STRIDE, ArmMotion
from pushplan.robots.ik import ArmIK
from pushplan.robots.katana import (
    KATANA_L0,
    KATANA_L1,
    KATANA_L2,
    KATANA_LIMITS,
    katana_base,
)
from pushplan.robots.registry import robot_for
from pushplan.sim.world import World

pytestmark = pytest.mark.sim

KATANA = SceneConfig(robot="katana")
ARM = robot_for(KATANA)


def katana_problem(seed: int = 6, **planner: object):
    """A 6 cm slide of the polyflap away from the arm's base: the arm's easiest kind of push."""
    problem = easy_problem(seed, **planner)
    return dataclasses.replace(
        problem, scene=KATANA, start=Placement(-0.10, -0.05, 0.0, "a"), goal=Placement(-0.04, -0.05, 0.0, "a")
    )


@pytest.fixture(scope="module")
def katana_plan():
    return plan(katana_problem(), workers=2)


@pytest.fixture(scope="module")
def world():
    return World(KATANA)


def test_forward_kinematics_match_the_closed_form(world):
    """The wrist (J4) position of FACTS.md's closed form, with q2' = q2 - pi/2, in the arm's base frame."""
    rng = np.random.default_rng(0)
    base = katana_base(KATANA)
    for _ in range(50):
        q = rng.uniform(KATANA_LIMITS[:, 0], KATANA_LIMITS[:, 1])
        world.data.qpos[[world.model.joint(j).qposadr[0] for j in ARM.joints]] = q
        mujoco.mj_kinematics(world.model, world.data)
        wx, wy, wz = world.data.body("katana_link4").xpos - base
        q1, q2, q3 = q[0], q[1] - np.pi / 2, q[2]
        r = np.cos(q2) * KATANA_L1 + np.cos(q2 + q3) * KATANA_L2
        expected = [-np.sin(q1) * r, np.cos(q1) * r, KATANA_L0 - np.sin(q2) * KATANA_L1 - np.sin(q2 + q3) * KATANA_L2]
        # The base frame's +y is the world's +x (the arm faces the workspace), its +x the world's -y.
        np.testing.assert_allclose([-wy, wx, wz], expected, atol=1e-12)
    world.driver.park()


def test_ik_refuses_a_point_beyond_the_arm():
    assert ArmIK(ARM).solve(katana_base(KATANA) + np.array([0.7, 0.0, 0.05])) is None


def test_a_push_the_arm_cannot_realise_never_reaches_the_simulator(world):
    world.place_object(world.placement_pose(Placement(0.0, 0.0, 0.0, "a")))
    steps = world.sim_steps
    far = katana_base(KATANA) + np.array([0.8, 0.0, 0.05])
    assert world.driver.motion(far, far + np.array([0.1, 0.0, 0.0]), 0.1, 0.05, seed=0) is None
    inside = np.array([0.0, 0.0, 0.004])  # the tip would start inside the object's lower flange
    assert world.driver.motion(inside, inside + np.array([0.1, 0.0, 0.0]), 0.1, 0.05, seed=0) is None
    assert world.sim_steps == steps


def test_a_katana_plan_reaches_the_goal_and_replays_exactly_from_its_file(katana_plan, tmp_path):
    assert katana_plan.success
    assert katana_plan.problem.scene.robot == "katana"
    katana_plan.save(tmp_path / "plan.json")
    data = json.loads((tmp_path / "plan.json").read_text())
    for push in data["pushes"]:
        joints = push["joints"]
        assert len(joints["push"]) == push["periods"] + 1
        for part in ("approach", "push", "retreat"):
            rows = np.array(joints[part])
            assert rows.shape[1] == 6 and np.all(np.diff(rows[:, 0]) > 0)
            assert np.all(rows[:, 1:] >= KATANA_LIMITS[:, 0]) and np.all(rows[:, 1:] <= KATANA_LIMITS[:, 1])
        np.testing.assert_array_equal(joints["retreat"][0][1:], joints["push"][-1][1:])
    loaded = Plan.load(tmp_path / "plan.json")
    result = replay(loaded)
    assert result.agrees
    assert result.translation_diff_m == 0.0
    # Between pushes the arm holds still where its retreat ended, as a robot running the file would.
    world = World(loaded.problem.scene)
    world.place_at_rest(loaded.problem.start, loaded.problem.planner.settle_time)
    for planned in loaded.pushes:
        execute(world, planned.push, planned.periods, loaded.problem.planner.dt, loaded.problem.planner.settle_time)
        assert np.all(world.data.ctrl == 0.0)
        np.testing.assert_allclose(
            world.driver.configuration(), planned.push.motion.retreat(planned.periods)[-1, 1:], atol=1e-9
        )


def test_katana_plans_do_not_depend_on_the_worker_count(katana_plan):
    serial = plan(katana_problem(), workers=1)
    assert without_timings(serial.to_dict()) == without_timings(katana_plan.to_dict())


def _edit_retreat(data):
    data["pushes"][0]["joints"]["retreat"][-1][1] += 0.1


def _edit_approach(data):
    data["pushes"][0]["joints"]["approach"][-1][2] = 9.0


def _edit_periods(data):
    data["pushes"][0]["periods"] -= 1


def _drop_joints(data):
    del data["pushes"][0]["joints"]


def _make_it_a_finger_plan(data):
    data["problem"]["scene"]["robot"] = "finger"
    data["problem_digest"] = dict_digest(data["problem"])  # past the digest: the joints are checked too


def _speed_up_the_approach(data):
    approach = data["pushes"][0]["joints"]["approach"]
    approach[-1][0] = approach[-2][0] + 1e-3


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_edit_retreat, "retreat"),
        (_edit_approach, "joint limits"),
        (_edit_periods, "rows in its push trajectory"),
        (_drop_joints, "every push needs its joint trajectories"),
        (_make_it_a_finger_plan, "no push may carry arm joints"),
        (_speed_up_the_approach, "faster than its speed limit"),
    ],
)
def test_a_plan_with_broken_arm_trajectories_is_refused(katana_plan, tmp_path, edit, message):
    data = katana_plan.to_dict()
    edit(data)
    (tmp_path / "plan.json").write_text(json.dumps(data))
    with pytest.raises(PushplanError, match=message):
        Plan.load(tmp_path / "plan.json")


def test_a_plan_whose_arm_retreats_at_the_push_speed_as_older_plans_do_loads_with_that_retreat(katana_plan, tmp_path):
    """A retreat along every waypoint of the line (stride 1, where a joint would outrun its limit at RETREAT_STRIDE)
    reads back as it is."""
    mine = katana_plan.pushes[0]
    assert mine.push.motion.stride == RETREAT_STRIDE  # the planner's retreats take every other waypoint
    data = katana_plan.to_dict()
    joints = data["pushes"][0]["joints"]
    slow = ArmMotion(np.array(joints["approach"]), np.array(joints["push"]), 10).retreat(mine.periods)
    assert len(slow) > len(mine.push.motion.retreat(mine.periods))
    joints["retreat"] = slow.tolist()
    (tmp_path / "plan.json").write_text(json.dumps(data))
    motion = Plan.load(tmp_path / "plan.json").pushes[0].push.motion
    assert motion.stride == 1
    np.testing.assert_array_equal(motion.retreat(mine.periods), slow)


def test_an_arm_push_read_back_runs_the_same_retreat_whatever_its_stride_and_where_the_line_holds_still(katana_plan):
    """A line whose tip holds still for a period (IK had nothing to do: two equal rows) reads back as written."""
    motion, periods = katana_plan.pushes[0].push.motion, katana_plan.pushes[0].periods
    line = motion.line[: periods + 1]
    still = np.vstack([line, np.concatenate([[line[-1, 0] + 0.05], line[-1, 1:]])])
    for rows in (line, still):
        for stride in (1, RETREAT_STRIDE):
            for back in (3, 10, 100):
                written = ArmMotion(motion.approach, rows, back, stride)
                read = ArmMotion.from_dict(written.to_dict(len(rows) - 1), ARM)
                np.testing.assert_array_equal(read.retreat(len(rows) - 1), written.retreat(len(rows) - 1))


@pytest.mark.parametrize(("which", "where"), [("start", "0.2,0.25,0"), ("goal", "0.2,0.25,0"), ("goal", "-0.2,0,0")])
def test_a_start_or_goal_out_of_the_arms_reach_is_refused_with_exit_2(which, where, tmp_path):
    """Too far from the arm's base, or so near that the object would stand in it."""
    result = pushplan("plan", f"--{which}", where, "--out", str(tmp_path))
    assert result.returncode == 2
    assert "out of the katana arm's reach" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "plan.json").exists()


def test_the_default_plan_command_plans_with_the_arm(tmp_path):
    result = pushplan("plan", "--time-limit", "3", "--out", str(tmp_path))
    assert result.returncode in (0, 1), result.stderr
    written = json.loads((tmp_path / "plan.json").read_text())
    assert written["problem"]["scene"]["robot"] == "katana"


def test_a_katana_plan_executed_on_the_unperturbed_model_ends_where_planned(katana_plan):
    from pushplan.execution.loop import ExecutionConfig, execute_plan
    from pushplan.sim.perturb import Perturbation

    for closed_loop in (False, True):
        report = execute_plan(katana_plan, Perturbation(), ExecutionConfig(trials=1, closed_loop=closed_loop))
        assert report.success_rate == 1.0 and report.repairs == 0
        assert report.per_trial[0].final_pose == katana_plan.final_pose.tolist()


def test_a_katana_repair_pushes_the_object_back_with_joint_trajectories(katana_plan):
    from pushplan.actions.pushes import run_planned
    from pushplan.execution.loop import ExecutionConfig, repair
    from pushplan.geometry.poses import GoalRegion

    cfg = katana_plan.problem.planner
    model, world = World(KATANA), World(KATANA)
    missed = katana_plan.pushes[0]
    off = missed.pose.copy()
    off[0] -= 0.02  # 2 cm short of the prediction, towards the arm's base

    world.settle_at(off, cfg.settle_time)
    fix = repair(model, observed_in(world), missed, cfg, np.random.default_rng(0), ExecutionConfig())
    assert fix and all(planned.push.motion is not None for planned in fix)
    for planned in fix:
        run_planned(world, planned.push, planned.periods, cfg.dt, cfg.settle_time)
    drift = ExecutionConfig()
    assert world.object_pose() in GoalRegion(missed.pose, drift.drift_m, drift.drift_deg)


def test_a_katana_push_anchored_to_a_moved_object_is_realised_along_the_moved_line(katana_plan):
    from pushplan.actions.pushes import anchored, run_planned

    cfg = katana_plan.problem.planner
    world = World(KATANA)
    planned, first = katana_plan.start_pose, katana_plan.pushes[0]
    moved = planned.copy()
    moved[1] += 0.01  # 1 cm to the side of where the plan expects the object
    observed = world.settle_at(moved, cfg.settle_time)
    push = anchored(world, first.push, planned, observed, cfg.dt)
    assert push.motion is not None and not np.array_equal(push.motion.line, first.push.motion.line)
    np.testing.assert_allclose(push.start[:2] - first.push.start[:2], observed[:2] - planned[:2], atol=2e-3)
    assert run_planned(world, push, first.periods, cfg.dt, cfg.settle_time)
    assert np.linalg.norm(world.object_pose()[:2] - observed[:2]) > 0.01  # the moved line still reaches the object


def test_a_katana_plan_costs_the_time_its_joint_trajectories_take(katana_plan):
    data = katana_plan.to_dict()
    rows = [push["joints"][part] for push in data["pushes"] for part in ("approach", "push", "retreat")]
    assert data["cost"]["arm_motion_s"] == pytest.approx(sum(r[-1][0] - r[0][0] for r in rows))
    assert data["cost"]["arm_motion_s"] > sum(p["duration_s"] for p in data["pushes"])  # approach and retreat too
