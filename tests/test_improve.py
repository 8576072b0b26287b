"""The paper's closed loop inside a push, and path improvement: shorter plans that still replay exactly."""

import dataclasses
import itertools

import numpy as np
import pytest

from conftest import easy_problem, without_timings
from pushplan import Placement, Plan, Problem, SceneConfig, replay
from pushplan.actions import pushes as push_ops
from pushplan.config.planner import PlannerConfig
from pushplan.geometry.poses import quat_mul, rho_to, yaw_quat
from pushplan.planning.improve import cost_key, improve, run
from pushplan.planning.registry import plan_with
from pushplan.planning.simulate import RHO_FALL, RHO_RISE, simulate_action
from pushplan.sim.world import World

pytestmark = pytest.mark.sim


def test_a_push_is_cut_at_the_first_control_period_where_rho_rises_once_it_has_fallen():
    """A box pushed through its centre towards a pose 4 cm on: rho falls, then rises as the box overshoots.

    SIMULATE ACTION must keep exactly the control periods before that first rise (Algorithm 4).
    """
    cfg = PlannerConfig()
    world = World(SceneConfig(object="box"))
    start = world.place_at_rest(Placement(0.0, 0.0, 0.0, "-z"), cfg.settle_time)
    state = world.snapshot()
    target = start.copy()
    target[1] += 0.04
    line = push_ops.push_through(np.array([0.0, -0.05, 0.03]), np.array([0.0, 0.05, 0.03]), 0.1, cfg.push_speed)
    push = world.driver.realise(line, np.zeros(push_ops.PUSH_UNIFORMS), cfg.dt)  # the finger: started at the box
    world.restore(state)
    outcome = simulate_action(world, cfg, state, push, target)
    assert outcome is not None

    # The same push open loop, rho read every control period: where does it first rise after falling?
    distance = rho_to(target, world.diameter)
    world.restore(state)
    assert push_ops.begin(world, push)
    initial = best = distance(start)
    cut = None
    for period in range(push.periods(cfg.dt)):
        push_ops.advance(world, push, period, cfg.dt)
        zeta = distance(world.object_pose())
        if best < initial - RHO_FALL and zeta > best + RHO_RISE:
            cut = period  # periods 0 .. period - 1 improved
            break
        best = min(best, zeta)
    assert cut is not None and cut < push.periods(cfg.dt) - 1, "the line must run past the target for this test"
    assert outcome.periods == cut
    # Cut there, the box settles nearer the target than where the whole line would leave it.
    whole = World(world.scene)
    whole.place_at_rest(Placement(0.0, 0.0, 0.0, "-z"), cfg.settle_time)
    push_ops.execute(whole, push, push.periods(cfg.dt), cfg.dt, cfg.settle_time)
    assert outcome.rho < distance(whole.object_pose())


def _flip(seed: int, **planner: object) -> Problem:
    """The default problem (the paper's flip) with the finger."""
    return Problem(planner=dataclasses.replace(PlannerConfig(), **planner), seed=seed)


@pytest.fixture(scope="module")
def flip_plans():
    """The paper's planner's plan of the flip (seed 1: 39 pushes), and it improved with a count budget of 30 tries."""
    problem = _flip(1, improve_tries=30)
    paper = plan_with("two-level-paper", problem, workers=2)
    return paper, improve(paper, workers=2)


def test_improvement_shortens_a_plan_that_still_reaches_the_goal_and_replays_exactly(flip_plans):
    paper, better = flip_plans
    assert paper.success and better.success
    assert len(better.pushes) < len(paper.pushes)
    assert better.stats.pushes_before_improve == len(paper.pushes) and better.stats.improve_tries == 30
    assert better.stats.physics_s > paper.stats.physics_s  # the time improvement spent in MuJoCo is counted
    again = replay(Plan.from_dict(better.to_dict()))
    assert again.agrees
    assert all(np.array_equal(a, p.pose) for a, p in zip(again.poses, better.pushes, strict=True))
    # The improved pushes are grafted onto the tree: the path is still the plan's route through it.
    tree, path = better.tree, better.path
    assert path[0] == 0 and all(tree.parents[b] == a for a, b in itertools.pairwise(path))
    assert [p.node for p in better.pushes][-1] == path[-1] and len(tree.poses) == better.stats.nodes
    assert np.allclose(tree.poses[path[-1]], better.final_pose)


def test_pushes_rerun_after_a_change_move_with_the_object_from_the_pose_they_were_planned_from(flip_plans):
    """Rerouted, the object meets a later push off the pose that push was planned from: run with `anchor`,
    the push is turned and shifted with the object (in the plane), and the push kept is the one that ran."""
    paper, _ = flip_plans
    cfg = paper.problem.planner
    world = World(paper.problem.scene)
    world.place_at_rest(paper.problem.start, cfg.settle_time)
    as_planned = run(world, world.snapshot(), paper.pushes[:3], cfg)  # without `anchor`: the pushes themselves
    assert as_planned is not None
    assert all(push is p.push for (_, _, push), p in zip(as_planned, paper.pushes, strict=False))

    planned = paper.pushes[0].pose  # where push 1 was planned from
    off = planned.copy()
    off[:2] += [0.01, -0.005]
    off[3:] = quat_mul(yaw_quat(np.radians(5.0)), planned[3:])
    observed = world.settle_at(off, cfg.settle_time)
    rest = paper.pushes[1:2]
    moved = run(world, world.snapshot(), rest, cfg, anchor=[planned])
    assert moved is not None
    ran, meant = moved[0][2], rest[0].push
    assert not np.allclose(ran.start, meant.start, atol=5e-3)
    for a, b in ((ran.start, meant.start), (ran.end, meant.end)):  # the same place relative to the object
        assert np.linalg.norm(a[:2] - observed[:2]) == pytest.approx(np.linalg.norm(b[:2] - planned[:2]), abs=1e-9)
        assert a[2] == b[2]


def test_the_same_seed_and_count_budget_give_the_same_improved_plan(flip_plans):
    paper, better = flip_plans
    serial = improve(paper, workers=1)
    assert without_timings(serial.to_dict()) == without_timings(better.to_dict())


def test_improvement_stops_after_patience_x_n_candidates_in_a_row_change_nothing(flip_plans):
    paper, _ = flip_plans

    def improved(tries: int) -> Plan:
        cfg = dataclasses.replace(paper.problem.planner, improve_tries=tries, improve_patience=1)
        return improve(dataclasses.replace(paper, problem=dataclasses.replace(paper.problem, planner=cfg)), workers=2)

    done = improved(400)
    n, tries = len(done.pushes), done.stats.improve_tries
    assert n > 1 and tries < 400  # stopped by its patience, not by the count
    last_kept = tries - max(5, n)  # the candidate after which P x n = n (at least 5) changed nothing
    same, fewer = improved(last_kept), improved(last_kept - 1)
    assert same.to_dict()["pushes"] == done.to_dict()["pushes"]
    assert cost_key(fewer.pushes, fewer.problem) > cost_key(done.pushes, done.problem)


def test_improvement_stops_when_it_stops_paying_and_tells_how_far_it_is(flip_plans):
    """improve_effort E: it stops once E x (n - 1) x (the search's steps to its first solution) steps pass
    without a gain; counted in simulated steps, so the same on one worker as on two."""
    paper, _ = flip_plans
    cfg = dataclasses.replace(paper.problem.planner, improve_tries=400, improve_effort=0.002)
    problem = dataclasses.replace(paper.problem, planner=cfg)
    told = []
    done = improve(dataclasses.replace(paper, problem=problem), workers=2, progress=told.append)
    assert 0 < done.stats.improve_tries < 400 and done.success
    assert [p.phase for p in told] == ["shortening"] * (done.stats.improve_tries + 1)
    assert [p.iteration for p in told] == list(range(done.stats.improve_tries + 1))
    assert all(p.share < 1 for p in told[:-1]) and told[-1].share == 1  # stopped by the rule, at its first poll
    assert all(b.pushes <= a.pushes for a, b in itertools.pairwise(told)) and told[-1].pushes == len(done.pushes)
    serial = improve(dataclasses.replace(paper, problem=problem), workers=1)
    assert without_timings(serial.to_dict()) == without_timings(done.to_dict())


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_improvement_never_lengthens_a_plan_nor_loses_the_goal(seed):
    for name in ("two-level-paper", "greedy"):
        found = plan_with(name, easy_problem(seed, improve=0.0), workers=1)
        better = improve(dataclasses.replace(found, problem=easy_problem(seed, improve_tries=10)), workers=1)
        assert found.success and better.success
        # Never longer: fewer pushes, or as many and no more motion (a kept change of as many has less).
        assert cost_key(better.pushes, better.problem) <= cost_key(found.pushes, found.problem)
        assert replay(better).agrees


def test_improvement_is_off_at_zero_and_the_paper_planner_never_improves():
    off = plan_with("two-level", easy_problem(2, improve=0.0, max_pushes_to_goal=5), workers=1)
    paper = plan_with("two-level-paper", easy_problem(2), workers=1)
    assert off.stats.improve_tries == 0 and off.stats.improve_s == 0.0
    assert "improve_s" not in paper.stats.to_dict() and paper.stats.first_solution_s == paper.stats.wall_time_s
    assert [p.push.to_dict() for p in off.pushes] == [p.push.to_dict() for p in paper.pushes]


def test_plan_cost_is_the_finger_travel_along_its_lines(easy_plan):
    cost = easy_plan.to_dict()["cost"]
    cfg = easy_plan.problem.planner
    assert cost["pushes"] == len(easy_plan.pushes) and cost["arm_motion_s"] is None
    travelled = sum(np.linalg.norm(p.push.velocity) * p.periods * cfg.dt for p in easy_plan.pushes)
    assert cost["finger_path_m"] == pytest.approx(travelled)
    assert {"first_solution_s", "improve_s"} <= set(easy_plan.stats.to_dict())


def test_improvement_judges_the_goal_with_the_problems_symmetry_not_the_objects():
    """A standing cylinder slid 10 cm, its spin counted (goal symmetry none, the cylinder's own: axis).

    Shortening judged with the object's symmetry accepts a route that ends spun 10.5 degrees (seed 12,
    20 tries: 1 push instead of 3) and keeps `success`; the improved plan must meet the goal as the
    problem counts it.
    """
    cfg = dataclasses.replace(PlannerConfig(), max_iterations=200, improve_tries=20)
    problem = Problem(
        scene=SceneConfig(object="cylinder", size=(0.08, 0.08, 0.12)),
        start=Placement(0.0, -0.05, 0.0),
        goal=Placement(0.0, 0.05, 0.0, symmetry="none"),
        planner=cfg,
        seed=12,
    )
    better = plan_with("two-level", problem, workers=1)
    assert better.success and better.stats.improve_tries > 0
    assert better.rotation_error_deg <= cfg.goal_tolerance_deg  # symmetry none: the spin counts
    assert better.translation_error_m <= cfg.goal_tolerance_m
    assert replay(better).agrees
