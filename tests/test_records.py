"""The planners' plain records: stop reasons, simulation costs and trees, without a World."""

from __future__ import annotations

import json

import numpy as np

from pushplan.planning.base import StopReason, TerminationCondition
from pushplan.result.plan import PlanStats, SimCost
from pushplan.result.tree import Tree


def test_a_stop_reason_is_its_plain_text_in_plan_json_and_in_a_message():
    stats = PlanStats(stop_reason=StopReason.LOCAL_MINIMUM)
    assert json.dumps(stats.to_dict()) == json.dumps({**stats.to_dict(), "stop_reason": "local_minimum"})
    assert f"{StopReason.GOAL}" == "goal" == StopReason.GOAL and str(StopReason.TIME_LIMIT) == "time_limit"
    stop = TerminationCondition(max_iterations=3)
    assert stop.reason(2) is None and stop.reason(3) is StopReason.MAX_ITERATIONS
    assert stop.reason(3, reached=True) is StopReason.GOAL
    stop.interrupt()
    assert stop.reason(0) is StopReason.INTERRUPTED


def test_sim_costs_add_and_subtract_field_by_field():
    a, b = SimCost(10, 1, 0.5, 0.25, 0.125), SimCost(3, 0, 0.25, 0.0, 0.125)
    assert a + b == SimCost(13, 1, 0.75, 0.25, 0.25) and (a + b) - b == a and a - a == SimCost()
    assert sum([a, b], SimCost()) == a + b


def test_stats_add_a_cost_and_its_times_only_where_they_are_recorded():
    cost = SimCost(100, 2, 1.0, 0.5, 0.25)
    untimed = PlanStats(sim_steps=10, pushes_simulated=4).adding(cost, 6)
    assert (untimed.sim_steps, untimed.settle_cap_hits, untimed.pushes_simulated) == (110, 2, 10)
    assert untimed.physics_s is None and untimed.ik_s is None
    timed = PlanStats.of_search(cost, 6, timed=True, nodes=3).adding(cost, 1)
    assert (timed.physics_s, timed.ik_s, timed.ompl_s, timed.pushes_simulated, timed.nodes) == (2.0, 1.0, 0.5, 7, 3)
    ended = timed.ended(4.0, StopReason.GOAL)
    assert (ended.wall_time_s, ended.sim_steps_per_s, ended.stop_reason) == (4.0, 50.0, "goal")


def test_a_tree_writes_the_plan_json_it_is_read_from():
    tree = Tree()
    root = tree.add(np.array([0.0, 0.1, 0.03, 1.0, 0.0, 0.0, 0.0]), -1, 0, 0.0)
    node = tree.add(np.array([0.05, 0.1, 0.03, 1.0, 0.0, 0.0, 0.0]), root, 1, 0.5)
    assert tree.path_to(node) == [0, 1] and len(tree) == 2
    data = json.loads(json.dumps(tree.to_dict()))
    assert data == {
        "poses": [p.tolist() for p in tree.poses],
        "parents": [-1, 0],
        "iterations": [0, 1],
        "time_s": [0.0, 0.5],
    }
    assert Tree.from_dict(data).to_dict() == data
    untimed = {k: v for k, v in data.items() if k != "time_s"}
    assert Tree.from_dict(untimed).to_dict() == untimed
    assert Tree().to_dict() == {} and Tree.from_dict({}).to_dict() == {}
    grown = tree.copy()
    grown.add(tree.poses[1], 1, 2, 0.75)
    assert len(tree) == 2 and len(grown) == 3
