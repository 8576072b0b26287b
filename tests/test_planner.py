import dataclasses
import itertools
import json
import multiprocessing
import os
import sys

import numpy as np
import pytest

from conftest import easy_problem, without_timings
from pushplan import LocalPushPlanner, Placement, Plan, PlannerConfig, PlanStats, SceneConfig, World, plan, replay
from pushplan.actions import pushes as push_ops
from pushplan.errors import PushplanError
from pushplan.geometry.poses import rho, rotation_error_deg, translation_error
from pushplan.planning.simulate import simulate_action

pytestmark = pytest.mark.sim


def test_easy_problem_is_solved_and_replays_to_its_final_pose(easy_plan):
    assert easy_plan.success
    goal = easy_plan.goal_pose
    assert translation_error(easy_plan.final_pose, goal) <= 0.02
    assert rotation_error_deg(easy_plan.final_pose, goal) <= 10.0
    result = replay(Plan.from_dict(json.loads(json.dumps(easy_plan.to_dict()))))
    assert result.agrees
    assert np.array_equal(result.final_pose, easy_plan.final_pose)
    # Every intermediate prediction is met too, push by push.
    assert all(np.array_equal(a, p.pose) for a, p in zip(result.poses, easy_plan.pushes, strict=True))


def test_same_seed_gives_the_same_plan_serial_or_parallel(easy_plan):
    assert easy_plan.stats.workers == 2
    serial = plan(easy_problem(), workers=1)
    assert serial.stats.workers == 1
    assert without_timings(serial.to_dict()) == without_timings(easy_plan.to_dict())
    three = plan(easy_problem(seed=0, max_iterations=6), workers=3)
    assert without_timings(three.to_dict()) == without_timings(
        plan(easy_problem(seed=0, max_iterations=6), workers=1).to_dict()
    )


def test_plan_json_has_the_documented_keys(easy_plan, tmp_path):
    easy_plan.save(tmp_path / "plan.json")
    data = json.loads((tmp_path / "plan.json").read_text())
    assert {
        "success",
        "goal_distance",
        "translation_error_m",
        "rotation_error_deg",
        "final_pose",
        "pushes",
        "seed",
        "problem",
        "stats",
        "tree",
        "path",
    } <= set(data)
    assert {"wall_time_s", "sim_steps", "nodes", "iterations", "pushes_simulated"} <= set(data["stats"])
    assert len(data["final_pose"]) == 7 and data["seed"] == easy_plan.problem.seed
    push = data["pushes"][0]
    assert {"start", "end", "speed", "periods", "duration_s", "pose", "resting_face", "node"} <= set(push)
    tree = data["tree"]
    assert len(tree["poses"]) == len(tree["parents"]) == data["stats"]["nodes"]
    assert data["path"][0] == 0 and all(tree["parents"][b] == a for a, b in itertools.pairwise(data["path"]))


# plan.json stats as written before they were a PlanStats record (pushplan plan --robot finger --seed 1
# --max-nodes 300, with --planner two-level, greedy, two-level-paper), and a failed greedy run's.
STATS_BEFORE = [
    {
        "wall_time_s": 18.403210246000526,
        "sim_steps": 722325,
        "sim_steps_per_s": 42916.02949316627,
        "nodes": 72,
        "iterations": 89,
        "pushes_simulated": 4888,
        "settle_cap_hits": 0,
        "stop_reason": "goal",
        "workers": 2,
        "planner": "two-level",
        "physics_s": 9.520650643193221,
        "ik_s": 0.0,
        "ompl_s": 0.0,
        "first_solution_s": 7.172727851000673,
        "first_solution_sim_steps": 307825,
        "improve_s": 11.230482394999854,
        "improve_tries": 81,
        "pushes_before_improve": 42,
    },
    {
        "wall_time_s": 7.537480798000615,
        "sim_steps_per_s": 50053.516804238236,
        "stop_reason": "goal",
        "iterations": 87,
        "pushes_simulated": 3288,
        "sim_steps": 337525,
        "settle_cap_hits": 0,
        "nodes": 59,
        "workers": 2,
        "planner": "greedy",
        "first_solution_s": 1.370533069000885,
        "first_solution_sim_steps": 68600,
        "improve_s": 6.16694772899973,
        "improve_tries": 100,
        "pushes_before_improve": 55,
    },
    {
        "wall_time_s": 7.9967396020001615,
        "sim_steps": 279750,
        "sim_steps_per_s": 34983.00731588513,
        "nodes": 57,
        "iterations": 67,
        "pushes_simulated": 1944,
        "settle_cap_hits": 0,
        "stop_reason": "goal",
        "workers": 2,
        "planner": "two-level-paper",
        "physics_s": 10.510723486966526,
        "ik_s": 0.0,
        "ompl_s": 0.0,
        "first_solution_s": 7.9967396020001615,
        "first_solution_sim_steps": 279750,
    },
    {
        "wall_time_s": 0.5,
        "sim_steps_per_s": 1000.0,
        "stop_reason": "local_minimum",
        "iterations": 20,
        "pushes_simulated": 200,
        "sim_steps": 500,
        "settle_cap_hits": 1,
        "nodes": 1,
        "workers": 1,
        "planner": "greedy",
        "first_solution_s": None,
        "first_solution_sim_steps": 500,
        "improve_s": 0.0,
        "improve_tries": 0,
        "pushes_before_improve": 0,
        "a_key_from_elsewhere": [1, 2],
    },
]


@pytest.mark.parametrize("stats", STATS_BEFORE)
def test_a_plan_written_before_typed_stats_loads_and_writes_the_same_stats(easy_plan, stats):
    data = {**json.loads(json.dumps(easy_plan.to_dict())), "stats": stats}
    loaded = Plan.from_dict(data)
    assert loaded.stats.nodes == stats["nodes"] and loaded.stats.stop_reason == stats["stop_reason"]
    assert loaded.stats.first_solution_s == stats["first_solution_s"]
    assert loaded.stats.improve_s == stats.get("improve_s") and loaded.stats.physics_s == stats.get("physics_s")
    assert loaded.to_dict()["stats"] == stats
    if stats["planner"] != "greedy":  # the two-level planners' key order is the record's
        assert json.dumps(loaded.to_dict()["stats"]) == json.dumps(stats)


def test_stats_not_recorded_are_left_out_of_plan_json():
    assert PlanStats().to_dict() == {
        "wall_time_s": 0.0,
        "sim_steps": 0,
        "sim_steps_per_s": 0.0,
        "nodes": 0,
        "iterations": 0,
        "pushes_simulated": 0,
        "settle_cap_hits": 0,
        "stop_reason": "",
        "workers": 1,
    }
    # No solution found: written as null beside the search's steps, as plan_with records both.
    assert PlanStats(first_solution_sim_steps=5).to_dict()["first_solution_s"] is None
    assert PlanStats.from_dict({"nodes": 3}).to_dict() == {**PlanStats().to_dict(), "nodes": 3}


def test_a_flip_goal_is_reached_by_tipping_the_polyflap():
    problem = easy_problem(seed=2, max_iterations=400)
    problem = dataclasses.replace(problem, goal=dataclasses.replace(problem.goal, face="b"))
    result = plan(problem)
    assert result.success
    assert result.pushes[-1].resting_face == "b"
    assert replay(result).agrees


def test_budget_exhausted_returns_the_best_plan_so_far():
    problem = easy_problem(seed=1, max_iterations=5, greedy_start=0)  # greedy's chain alone may reach it in 5
    result = plan(problem)
    assert not result.success and result.stats.stop_reason == "max_iterations"
    distances = rho(np.array(result.tree.poses), result.goal_pose, problem.scene.diameter)
    assert result.goal_distance == pytest.approx(distances.min())
    assert replay(result).agrees


@pytest.mark.parametrize("workers", [1, 2])
def test_ctrl_c_returns_the_best_plan_so_far_and_leaves_no_worker_process(workers):
    calls = []

    def interrupt(progress):
        calls.append(progress)
        if len(calls) == 3:
            raise KeyboardInterrupt

    from pushplan import TwoLevelRRT

    result = TwoLevelRRT(easy_problem(seed=1), progress=interrupt, workers=workers).plan()
    assert result.stats.stop_reason == "interrupted" and result.stats.iterations == 3
    assert replay(result).agrees
    assert multiprocessing.active_children() == []


def test_local_planner_chain_brings_the_object_closer_to_its_target():
    problem = easy_problem()
    world = World(problem.scene)
    start = world.place_at_rest(problem.start, 3.0)
    target = world.placement_pose(problem.goal)
    local = LocalPushPlanner(world, problem.planner, np.random.default_rng(0))
    chain = local.extend(world.snapshot(), start, target)
    assert 1 <= len(chain) <= problem.planner.max_pushes_per_edge
    distances = [rho(start, target, world.diameter)] + [o.rho for o in chain]
    assert all(b < a for a, b in itertools.pairwise(distances))  # each push improves on the last
    local.close()


def test_towards_a_position_only_goal_a_push_that_turns_the_object_runs_on_while_it_brings_it_nearer():
    # A cube pushed along +y 5 mm off its centre line turns as it goes. Judged by the whole of rho, the turn
    # soon outweighs the approach and cuts the push; towards a goal that leaves the orientation free
    # (a 180-degree tolerance), only the distance counts, and the push carries the cube much nearer.
    world = World(SceneConfig(object="box", size=(0.06, 0.06, 0.06)))
    start = world.place_at_rest(Placement(0.0, 0.0, 0.0, "-z"), 3.0)
    state, target = world.snapshot(), world.placement_pose(Placement(0.0, 0.15, 0.0, "-z"))
    line = push_ops.Push(np.array([0.005, -0.06, 0.03]), np.array([0.005, 0.2, 0.03]), 0.1)
    whole = simulate_action(world, PlannerConfig(), state, line, target)
    free = simulate_action(world, PlannerConfig(goal_tolerance_deg=180.0), state, line, target)
    assert whole is not None and free is not None
    assert free.periods > 2 * whole.periods
    assert translation_error(free.pose, target) < 0.5 * translation_error(whole.pose, target)
    assert rotation_error_deg(free.pose, start) > 20.0  # it turned, and that did not count against it
    assert free.rho == pytest.approx(0.5 * float(translation_error(free.pose, target)) / world.diameter)


def _patch_try_candidate(monkeypatch, before):
    """Make every candidate first call `before(in_worker)`: True in a worker process, False in the planner's."""
    from pushplan.planning import pool as local_planner

    planner, real = os.getpid(), local_planner.try_candidate

    def try_candidate(*args):
        before(os.getpid() != planner)
        return real(*args)

    monkeypatch.setattr(local_planner, "try_candidate", try_candidate)


@pytest.mark.skipif(sys.platform != "linux", reason="the workers inherit the patch only when forked")
@pytest.mark.parametrize(
    ("how", "error", "message"),
    [
        (lambda: 1 / 0, RuntimeError, "(?s)a candidate worker process failed:.*ZeroDivisionError: division by zero"),
        (lambda: os._exit(3), PushplanError, "a candidate worker process died"),
    ],
)
def test_a_worker_process_that_fails_or_dies_stops_the_plan_with_its_reason(monkeypatch, how, error, message):
    _patch_try_candidate(monkeypatch, lambda in_worker: how() if in_worker else None)
    with pytest.raises(error, match=message):
        plan(easy_problem(), workers=2)
    assert multiprocessing.active_children() == []  # none left behind


@pytest.mark.skipif(sys.platform != "linux", reason="the workers inherit the patch only when forked")
def test_ctrl_c_in_the_middle_of_an_iteration_stops_the_workers(monkeypatch):
    from pushplan import TwoLevelRRT

    calls = []

    def interrupt_the_20th(in_worker):
        if not in_worker:
            calls.append(1)
            if len(calls) == 20:
                raise KeyboardInterrupt

    _patch_try_candidate(monkeypatch, interrupt_the_20th)
    result = TwoLevelRRT(easy_problem(seed=1), workers=3).plan()
    assert result.stats.stop_reason == "interrupted"
    assert replay(result).agrees
    assert multiprocessing.active_children() == []


def _plan_with_two_workers() -> dict:
    return without_timings(plan(easy_problem(seed=0, max_iterations=4), workers=2).to_dict())


def test_planning_inside_a_multiprocessing_pool_worker_gives_the_same_plan():
    # Pool workers are daemonic and may not start processes: the planner's own runs them all.
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        inside = pool.apply(_plan_with_two_workers)
    assert inside == without_timings(plan(easy_problem(seed=0, max_iterations=4), workers=1).to_dict())
