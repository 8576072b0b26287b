import dataclasses
import itertools
import json
import multiprocessing
import os
import sys

import numpy as np
import pytest

from conftest import easy_problem, without_timings
from pushplan import LocalPushPlanner, Plan, World, plan, replay
from pushplan.errors import PushplanError
from pushplan.poses import rho, rotation_error_deg, translation_error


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
    assert easy_plan.stats["workers"] == 2
    serial = plan(easy_problem(), workers=1)
    assert serial.stats["workers"] == 1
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


def test_a_flip_goal_is_reached_by_tipping_the_polyflap():
    problem = easy_problem(seed=2, max_iterations=400)
    problem = dataclasses.replace(problem, goal=dataclasses.replace(problem.goal, face="b"))
    result = plan(problem)
    assert result.success
    assert result.pushes[-1].face == "b"
    assert replay(result).agrees


def test_budget_exhausted_returns_the_best_plan_so_far():
    problem = easy_problem(seed=1, max_iterations=5)
    result = plan(problem)
    assert not result.success and result.stats["stop_reason"] == "max_iterations"
    distances = rho(np.array(result.tree["poses"]), result.goal_pose, problem.scene.diameter)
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
    assert result.stats["stop_reason"] == "interrupted" and result.stats["iterations"] == 3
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


def _patch_try_candidate(monkeypatch, before):
    """Make every candidate first call `before(in_worker)`: True in a worker process, False in the planner's."""
    from pushplan import local_planner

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
    assert result.stats["stop_reason"] == "interrupted"
    assert replay(result).agrees
    assert multiprocessing.active_children() == []


def _plan_with_two_workers() -> dict:
    return without_timings(plan(easy_problem(seed=0, max_iterations=4), workers=2).to_dict())


def test_planning_inside_a_multiprocessing_pool_worker_gives_the_same_plan():
    # Pool workers are daemonic and may not start processes: the planner's own runs them all.
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        inside = pool.apply(_plan_with_two_workers)
    assert inside == without_timings(plan(easy_problem(seed=0, max_iterations=4), workers=1).to_dict())
