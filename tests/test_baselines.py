"""The baseline planners and `pushplan bench`: same problem, same action space, plans that replay exactly."""

from __future__ import annotations

import dataclasses
import itertools
import json
import sqlite3
import subprocess
import sys
from collections.abc import Callable

import numpy as np
import pytest

from pushplan import Placement, PlannerConfig, Problem, replay
from pushplan.cli import main
from pushplan.config.model import ModelConfig
from pushplan.geometry.poses import rho, rotation_error_deg, translation_error
from pushplan.planning import ompl
from pushplan.planning.base import Progress, TerminationCondition
from pushplan.planning.registry import PLANNERS, plan_with
from pushplan.studies.bench import solved

pytestmark = pytest.mark.sim


def slide(seed: int = 3, dy: float = 0.04) -> Problem:
    """A 4 cm straight slide with a 3 cm / 15 degree tolerance: easy enough for every planner."""
    cfg = dataclasses.replace(PlannerConfig(), goal_tolerance_m=0.03, goal_tolerance_deg=15.0, max_iterations=2000)
    return Problem(start=Placement(0.0, -dy, 0.0, "a"), goal=Placement(0.0, 0.0, 0.0, "a"), planner=cfg, seed=seed)


@pytest.mark.parametrize("name", PLANNERS)
def test_every_registered_planner_solves_a_short_slide_through_one_interface_and_its_plan_replays_exactly(name):
    problem = slide()
    if PLANNERS[name].model == "planar":  # the planar model's planner: the same slide where nothing lifts
        problem = dataclasses.replace(problem, model=ModelConfig(kind="planar"))
    result = PLANNERS[name](problem, workers=1).solve(TerminationCondition(time_limit=60))
    assert result.success and result.stats.stop_reason == "goal"
    assert translation_error(result.final_pose, result.goal_pose) <= 0.03
    assert rotation_error_deg(result.final_pose, result.goal_pose) <= 15.0
    assert result.pushes and (result.stats.sim_steps > 0 or PLANNERS[name].model == "planar")  # planar: no MuJoCo
    assert len(result.tree.poses) == result.stats.nodes or not PLANNERS[name].draws_n  # OMPL: its own tree
    again = replay(result)
    assert all(np.array_equal(a, p.pose) for a, p in zip(again.poses, result.pushes, strict=True))


@pytest.mark.parametrize("name", ["two-level", "greedy"])
@pytest.mark.parametrize(
    ("limits", "reason"),
    [
        ({"max_iterations": 2}, "max_iterations"),
        ({"max_nodes": 1}, "max_nodes"),
        ({"time_limit": 0.0}, "time_limit"),
    ],
)
def test_a_planner_stops_where_its_termination_condition_says(name, limits, reason):
    problem = slide(dy=0.15)  # with a 2 mm tolerance: no planner is there within two iterations
    problem = dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, goal_tolerance_m=0.002))
    result = PLANNERS[name](problem, workers=1).solve(TerminationCondition(**limits))
    assert not result.success and result.stats.stop_reason == reason
    assert result.stats.iterations == {"max_iterations": 2, "max_nodes": 0, "time_limit": 0}[reason]


@pytest.mark.parametrize("name", ["ompl-rrt", "ompl-kpiece", "ompl-est"])
def test_an_ompl_planner_stops_where_the_same_termination_condition_says(name, monkeypatch):
    far = slide(dy=0.15)  # not reached in a few pushes
    for limits, reason in (({"max_iterations": 2}, "max_iterations"), ({"max_nodes": 4}, "max_nodes")):
        result = PLANNERS[name](far, workers=1).solve(TerminationCondition(time_limit=60, **limits))
        assert not result.success and result.stats.stop_reason == reason
        # Its iterations are the pushes it propagated, its nodes the poses they reached.
        assert result.stats.iterations == 2 if reason == "max_iterations" else result.stats.nodes == 4
    # Interrupted from outside OMPL's loop (here: while it simulates its third push).
    stop, whole_push = TerminationCondition(time_limit=60), ompl.whole_push
    calls = itertools.count(1)

    def interrupting(*args):
        if next(calls) == 3:
            stop.interrupt()
        return whole_push(*args)

    monkeypatch.setattr(ompl, "whole_push", interrupting)
    result = PLANNERS[name](far, workers=1).solve(stop)
    assert result.stats.stop_reason == "interrupted" and 3 <= result.stats.iterations <= 4


def stop_at_iteration(n: int, stop: TerminationCondition) -> Callable[[Progress], None]:
    """A progress callback that interrupts `stop` once iteration `n` is reported."""

    def told(p: Progress) -> None:
        if p.iteration == n:
            stop.interrupt()

    return told


def test_a_planner_stops_at_the_goal_or_when_interrupted():
    far = slide(dy=0.15)  # with a 2 mm tolerance: not reached within three iterations
    far = dataclasses.replace(far, planner=dataclasses.replace(far.planner, goal_tolerance_m=0.002))
    for greedy_start in (0, 20):  # stopped in the tree, and in greedy's start
        far = dataclasses.replace(far, planner=dataclasses.replace(far.planner, greedy_start=greedy_start))
        stop = TerminationCondition(max_iterations=50)
        result = PLANNERS["two-level"](far, progress=stop_at_iteration(3, stop)).solve(stop)
        assert result.stats.stop_reason == "interrupted" and result.stats.iterations == 3
    # At the goal already: no iteration runs.
    at_goal = dataclasses.replace(slide(), start=slide().goal)
    result = PLANNERS["two-level"](at_goal).solve(TerminationCondition(max_iterations=50))
    assert result.success and result.stats.stop_reason == "goal" and result.stats.iterations == 0


def test_the_termination_condition_names_the_first_condition_that_holds():
    stop = TerminationCondition(time_limit=3600, max_iterations=10, max_nodes=5)
    assert stop.reason(9, 4) is None
    assert stop.reason(9, 4, reached=True) == "goal"
    assert stop.reason(10, 5) == "max_iterations" and stop.reason(9, 5) == "max_nodes"
    assert TerminationCondition(time_limit=0.0).reason(0) == "time_limit"
    stop.interrupt()
    assert stop.reason(0, 0) == "interrupted" and stop.reason(0, 0, reached=True) == "goal"


def test_an_ompl_planner_gives_the_same_plan_for_the_same_seed_and_another_for_another():
    def pushes(seed: int) -> tuple[list[dict], int]:
        result = plan_with("ompl-est", slide(seed), budget=60)
        assert result.success
        return [p.push.to_dict() for p in result.pushes], result.stats.iterations

    first, other, again = pushes(3), pushes(2), pushes(3)
    assert first == again != other


def test_greedy_only_ever_takes_pushes_that_bring_the_object_closer():
    result = plan_with("greedy", slide(seed=4, dy=0.08), budget=60)
    distances = [rho(p.pose, result.goal_pose, result.problem.scene.diameter) for p in result.pushes]
    start = rho(result.start_pose, result.goal_pose, result.problem.scene.diameter)
    assert len(distances) >= 2 and np.all(np.diff([start, *distances]) < 0)
    assert result.tree.parents == list(range(-1, len(result.pushes)))


def test_bench_runs_resumes_and_writes_a_table_a_plot_and_ompl_logs(tmp_path):
    suite = tmp_path / "suite"
    suite.mkdir()
    for seed, dy in ((3, 0.04), (4, 0.03)):
        slide(seed, dy).save(suite / f"slide-{seed}.toml")
    out = tmp_path / "bench"
    args = ["bench", "--out", str(out), "--suite", str(suite), "--planners", "greedy,ompl-kpiece,greedy"]
    args += ["--repeats", "1", "--time-limit", "30", "--workers", "2"]
    assert main(args) == 0
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 4 and {r["planner"] for r in rows} == {"greedy", "ompl-kpiece"}
    assert all(r["success"] and r["replay_agrees"] for r in rows)
    table = (out / "table.md").read_text()
    assert "| greedy | 2/2 (100%)" in table and "| ompl-kpiece | 2/2 (100%)" in table
    assert (out / "solved_vs_time.png").stat().st_size > 1000
    # OMPL's own script turns the logs into a Planner Arena database with every run in it.
    logs = sorted(str(p) for p in (out / "ompl").glob("*.log"))
    db = tmp_path / "bench.db"
    cmd = [sys.executable, "-m", "ompl.ompl_benchmark_statistics", *logs, "-d", str(db)]
    subprocess.run(cmd, check=True, capture_output=True)
    with sqlite3.connect(db) as conn:
        query = "SELECT c.name, r.solved FROM runs r JOIN plannerConfigs c ON r.plannerid = c.id"
        runs = conn.execute(query).fetchall()
    assert sorted(runs) == [("greedy", 1), ("greedy", 1), ("ompl-kpiece", 1), ("ompl-kpiece", 1)]
    # A rerun finds every run done and plans nothing.
    plans = {p.name: p.stat().st_mtime_ns for p in (out / "plans").iterdir()}
    assert main(args) == 0
    assert (out / "results.jsonl").read_text().count("\n") == 4
    assert {p.name: p.stat().st_mtime_ns for p in (out / "plans").iterdir()} == plans
    # Its folder is not an experiment's: `plots` says so.
    assert main(["plots", str(out)]) == 2


def test_bench_refuses_robust_scoring_for_the_ompl_planners(tmp_path, capsys):
    robust = dataclasses.replace(slide(), planner=dataclasses.replace(slide().planner, robust=2))
    (tmp_path / "suite").mkdir()
    robust.save(tmp_path / "suite" / "robust.toml")
    args = ["bench", "--out", str(tmp_path / "b"), "--suite", str(tmp_path / "suite"), "--planners", "ompl-rrt"]
    assert main(args) == 2
    assert "does not apply to ompl-rrt" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--planners", "two-level,bogus"], "unknown planner(s) bogus"),
        (["--suite", "no/such/folder"], "suite folder not found"),
        (["--repeats", "0"], "--repeats must be a positive integer"),
        (["--time-limit", "-1"], "--time-limit must be a positive number"),
    ],
)
def test_bench_refuses_bad_options_with_one_line(tmp_path, capsys, args, message):
    assert main(["bench", "--out", str(tmp_path / "b"), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_run_counts_as_solved_by_its_first_solution_even_if_improving_it_overran():
    row = {"success": True, "first_solution_s": 84.0, "wall_time_s": 121.5}
    assert solved(row, 120.0)
    assert not solved({**row, "first_solution_s": 120.5}, 120.0)
    assert solved({"success": True, "wall_time_s": 100.0}, 120.0)  # a row from before improvement: its wall time


def test_the_default_planners_first_solution_is_greedys_chain_and_its_plan_is_the_trees():
    problem = slide(seed=4, dy=0.08)
    problem = dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, improve=0.0))
    no_start = dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, greedy_start=0))
    told = []
    greedy, tree = plan_with("greedy", problem), plan_with("two-level", no_start)
    ours = plan_with("two-level", problem, progress=told.append)
    assert greedy.success and ours.success and tree.success

    def pushes(plan):
        return [p.push.to_dict() for p in plan.pushes]

    # The first solution is greedy's chain: found with exactly greedy's simulated steps, before the tree's.
    assert ours.stats.first_solution_sim_steps == greedy.stats.sim_steps
    assert ours.stats.sim_steps == greedy.stats.sim_steps + tree.stats.sim_steps
    assert ours.stats.first_solution_s < ours.stats.wall_time_s
    # The plan is the tree's, push for push, as without the greedy start.
    assert pushes(ours) == pushes(tree) != pushes(greedy)
    # The progress told (what `--view` draws): greedy's chain, node i the parent of node i + 1, then the tree
    # from the same start, its nodes numbered after the chain's; the plan's tree is what was told, node for node,
    # and the last report (phase "done") has the plan's counts.
    added = [(p.node_pose, p.node_parent) for p in told if p.node_pose is not None]
    n = len(greedy.pushes)
    assert [parent for _, parent in added[:n]] == list(range(n))
    assert np.array_equal([pose for pose, _ in added[:n]], [p.pose for p in greedy.pushes])
    assert np.array_equal([pose for pose, _ in added], ours.tree.poses[1:])
    assert [parent for _, parent in added] == ours.tree.parents[1:]
    assert ours.path == [0] + [k + n for k in tree.path[1:]] and ours.pushes[-1].node == ours.path[-1]
    assert told[-1].phase == "done" and told[-1].nodes == ours.stats.nodes == len(ours.tree.poses)
    assert [p.phase for p in told[:-1]] == ["greedy"] * greedy.stats.iterations + ["tree"] * tree.stats.iterations
    assert all(b.best_rho <= a.best_rho for a, b in itertools.pairwise(told[:-1]))  # the best of both, never worse
    # Stopped before the tree reaches the goal (at its first report, after greedy's one a round), the chain is the plan.
    stop, reports = TerminationCondition(time_limit=60), itertools.count(1)

    def interrupt(p: Progress) -> None:
        if next(reports) > greedy.stats.iterations:
            stop.interrupt()

    early = PLANNERS["two-level"](problem, progress=interrupt).solve(stop)
    assert early.success and pushes(early) == pushes(greedy) and early.stats.stop_reason == "interrupted"
    assert early.stats.nodes == len(early.tree.poses) >= len(greedy.pushes) + 1  # the chain, then the tree's


def test_ctrl_c_while_greedy_runs_stops_the_default_planner_without_the_tree(monkeypatch):
    from pushplan.planning.local import LocalPushPlanner
    from pushplan.planning.two_level import TwoLevelRRT

    calls = []
    real = LocalPushPlanner.select_action

    def step(*args):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(LocalPushPlanner, "select_action", step)
    monkeypatch.setattr(TwoLevelRRT, "solve", lambda self, termination: pytest.fail("the tree ran after Ctrl-C"))
    result = PLANNERS["two-level"](slide(dy=0.15), workers=1).solve(TerminationCondition(time_limit=60))
    assert result.stats.stop_reason == "interrupted" and len(calls) == 2 and len(result.pushes) <= 1
