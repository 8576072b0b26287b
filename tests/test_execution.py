import mujoco
import numpy as np
import pytest

from pushplan import Placement, Push, PushplanError, SceneConfig
from pushplan.actions import pushes as push_ops
from pushplan.execution.loop import ExecutionConfig, execute_plan
from pushplan.execution.robot_io import observed_in
from pushplan.sim.perturb import Factors, Perturbation, real_world

pytestmark = pytest.mark.sim


@pytest.mark.parametrize("closed_loop", [False, True])
def test_zero_perturbation_reproduces_the_plan_exactly(easy_plan, closed_loop):
    report = execute_plan(easy_plan, Perturbation(), ExecutionConfig(trials=3, closed_loop=closed_loop))
    assert report.success_rate == 1.0 and report.replans == 0 and report.repairs == 0
    for trial in report.per_trial:
        assert trial.final_pose == easy_plan.final_pose.tolist()
        assert trial.pushes_executed == len(easy_plan.pushes)


def test_closed_loop_reaches_the_goal_where_open_loop_misses(easy_plan):
    perturbation = Perturbation(friction=0.3, pose=0.01)
    # Seed 3 draws a world in which the open-loop plan ends 7 cm from the goal.
    cfg = ExecutionConfig(trials=1, seed=3, replan_time=60.0, workers=1)
    open_loop = execute_plan(easy_plan, perturbation, cfg)
    closed = execute_plan(easy_plan, perturbation, ExecutionConfig(**{**cfg.__dict__, "closed_loop": True}))
    assert open_loop.success_rate == 0.0
    assert closed.success_rate == 1.0 and closed.repairs + closed.replans >= 1
    assert closed.per_trial[0].factors == open_loop.per_trial[0].factors


def test_the_rest_of_a_plan_still_reaches_the_goal_from_its_start_but_not_from_far_off(easy_plan):
    from pushplan import World
    from pushplan.execution.loop import befores_of, still_reaches

    problem = easy_plan.problem
    model, world = World(problem.scene), World(problem.scene)
    world.place_at_rest(problem.start, problem.planner.settle_time)
    befores = befores_of(easy_plan.start_pose, easy_plan.pushes)
    assert still_reaches(model, observed_in(world), easy_plan.pushes, befores, easy_plan.goal_pose, problem.planner)
    far = world.object_pose()
    far[0] += 0.10  # 10 cm to the side of where the plan starts: the pushes follow it, and end 10 cm off
    world.settle_at(far, problem.planner.settle_time)
    assert not still_reaches(model, observed_in(world), easy_plan.pushes, befores, easy_plan.goal_pose, problem.planner)


def test_lower_friction_moves_the_tipping_height_up():
    # Tipping needs h > w / (2 mu): at mu = 0.5 a push at 0.12 m tips a 0.08 m wide box; at mu = 0.25 it slides.
    faces = []
    for factor in (1.0, 0.5):
        scene = SceneConfig(object="box", size=(0.08, 0.08, 0.3), friction=0.5)
        world = real_world(scene, Factors(friction=factor))
        world.place_at_rest(Placement(0.0, 0.0, 0.0, "-z"), 3.0)
        push = Push(np.array([-0.1, 0.0, 0.12]), np.array([0.15, 0.0, 0.12]), 0.1)
        push_ops.execute(world, push, push.periods(0.05), 0.05, 3.0)
        faces.append(world.resting_face())
    assert faces == ["+x", "-z"]


def test_a_heavier_object_with_a_shifted_centre_of_mass_is_modelled():
    world = real_world(SceneConfig(object="box"), Factors(mass=1.5, com_shift=(0.02, 0.0, 0.0)))
    nominal = real_world(SceneConfig(object="box"), Factors())
    body = world.model.body("object").id
    assert world.model.body_mass[body] == pytest.approx(1.5 * nominal.model.body_mass[body])
    # Where MuJoCo puts it: a box compiled as a "simple" body would keep it at the box's centre whatever body_ipos says.
    mujoco.mj_forward(world.model, world.data)
    mujoco.mj_forward(nominal.model, nominal.data)
    assert world.data.xipos[body] - nominal.data.xipos[body] == pytest.approx([0.02, 0.0, 0.0])


def test_perturbation_draws_stay_in_their_ranges():
    p = Perturbation(friction=0.3, mass=0.2, com=0.01, pose=0.005)
    rng = np.random.default_rng(0)
    for _ in range(200):
        f = p.draw(rng)
        assert 0.7 <= f.friction <= 1.3 and 0.7 <= f.finger_friction <= 1.3 and 0.8 <= f.mass <= 1.2
        assert np.linalg.norm(f.com_shift) <= 0.01 + 1e-12 and np.linalg.norm(f.start_shift) <= 0.005 + 1e-12
        assert abs(f.start_yaw) <= 0.005


@pytest.mark.parametrize("text", ["friction=-0.3", "mass=2", "com=1", "pose=nan", "speed=1", "friction", "mass=heavy"])
def test_bad_perturbations_are_refused(text):
    with pytest.raises(PushplanError):
        Perturbation.parse(text)


def test_parse_reads_every_range():
    assert Perturbation.parse("friction=0.3,mass=0.2,com=0.01,pose=0.005") == Perturbation(0.3, 0.2, 0.01, 0.005)
    assert Perturbation.parse("") == Perturbation()


def test_robust_planning_is_deterministic_and_replays_on_the_model():
    import dataclasses

    from conftest import easy_problem
    from pushplan import plan, replay

    problem = easy_problem(robust=3, robust_mode="worst")
    one, two = plan(problem, workers=1), plan(problem, workers=2)
    assert one.success
    assert one.to_dict()["pushes"] == two.to_dict()["pushes"]
    assert replay(one).agrees
    nominal = plan(dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, robust=0)), workers=1)
    # Scoring on copies costs simulation: more steps per push tried.
    assert one.stats.sim_steps / one.stats.pushes_simulated > nominal.stats.sim_steps / nominal.stats.pushes_simulated


def test_robust_score_runs_the_push_on_each_copy_as_executed_and_adds_the_spread():
    from pushplan import Placement, PlannerConfig, World
    from pushplan.actions.pushes import run_planned
    from pushplan.geometry.poses import rho
    from pushplan.planning.local import LocalPushPlanner
    from pushplan.sim.perturb import displaced

    cfg = PlannerConfig(pushes=24, robust=3, robust_mode="expected")
    world = World(SceneConfig())
    pose = world.place_at_rest(Placement(0.0, 0.0, 0.0, "a"), 3.0)
    target = world.placement_pose(Placement(0.0, 0.1, 0.0, "a"))
    state = world.snapshot()
    best = LocalPushPlanner(world, cfg, np.random.default_rng(0)).select_action(state, pose, target)
    # The same copies, drawn the same way, each running the chosen push open loop, by hand.
    rng = np.random.default_rng(0)
    rhos, spreads = [best.rho], [0.0]
    for factors in [Perturbation.of_planner(cfg).draw(rng) for _ in range(3)]:
        copy = real_world(SceneConfig(), factors)
        copy.restore(state)
        copy.place_object(displaced(copy.object_pose(), factors))
        assert run_planned(copy, best.push, best.periods, cfg.dt, cfg.settle_time)
        rhos.append(rho(copy.object_pose(), target, copy.diameter))
        spreads.append(rho(copy.object_pose(), best.pose, copy.diameter))
    assert best.score == pytest.approx(np.mean(rhos) + np.mean(spreads), abs=1e-12)
    assert min(spreads[1:]) > 0.0  # the copies really land elsewhere than the model


def test_a_repair_brings_the_object_back_near_the_prediction_it_missed(easy_plan):
    from pushplan import World
    from pushplan.actions.pushes import run_planned
    from pushplan.execution.loop import repair
    from pushplan.geometry.poses import GoalRegion, translation_error

    problem, cfg = easy_plan.problem, easy_plan.problem.planner
    model, world = World(problem.scene), World(problem.scene)
    missed = easy_plan.pushes[0]
    off = missed.pose.copy()
    off[0] += 0.03  # the push left the object 3 cm to the side of its prediction
    world.settle_at(off, cfg.settle_time)

    tolerance = ExecutionConfig()
    near = GoalRegion(missed.pose, tolerance.drift_m, tolerance.drift_deg)
    assert world.object_pose() not in near
    fix = repair(model, observed_in(world), missed, cfg, np.random.default_rng(0), tolerance)
    assert 1 <= len(fix) <= cfg.max_pushes_per_edge
    assert fix[-1].pose in near
    for planned in fix:  # on a world like the model the repair does what it predicts (to the settling's mm)
        run_planned(world, planned.push, planned.periods, cfg.dt, cfg.settle_time)
        assert translation_error(world.object_pose(), planned.pose) < 0.003
    assert world.object_pose() in near


@pytest.mark.parametrize(
    ("setting", "named"),
    [
        ({"trials": 0}, "--trials"),
        ({"seed": -1}, "--seed"),
        ({"workers": 0}, "--workers"),
        ({"replan_time": float("nan")}, "--replan-time"),
        ({"robot_timeout": 0.0}, "--robot-timeout"),
        ({"drift_m": -0.01}, "drift_m"),
        ({"max_repairs": 1.5}, "max_repairs"),
    ],
)
def test_an_execution_setting_out_of_its_range_is_refused_naming_it(setting, named):
    assert ExecutionConfig().validated() == ExecutionConfig()
    with pytest.raises(PushplanError, match=f"^{named} must be"):
        ExecutionConfig(**setting).validated()


def test_drawn_factors_write_the_json_of_a_draw_and_read_as_the_model_when_zero():
    from pushplan.execution.report import ErrorSummary

    drawn = Perturbation(friction=0.3, com=0.01).draw(np.random.default_rng(0))
    assert list(drawn.to_dict()) == ["friction", "finger_friction", "mass", "com_shift", "start_shift", "start_yaw"]
    assert (
        Perturbation().draw(np.random.default_rng(0), 2).to_dict()["obstacles"] == [{"friction": 1.0, "mass": 1.0}] * 2
    )
    assert ErrorSummary.of([3.0, 1.0, 2.0]).to_dict() == {"median": 2.0, "p90": 3.0, "max": 3.0}
