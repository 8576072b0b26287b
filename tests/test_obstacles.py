"""Obstacles: problem files, bad input, the physics of walls and movable objects, sampling and planning among them."""

import dataclasses
import itertools
import json
import subprocess

import mujoco
import numpy as np
import pytest

from inprocess import pushplan
from pushplan import Obstacle, Placement, PlannerConfig, Problem, PushplanError, SceneConfig, World, replay
from pushplan.actions import pushes as push_ops
from pushplan.geometry.poses import quat_mul, yaw_quat
from pushplan.planning.registry import plan_with
from pushplan.planning.simulate import simulate_action
from pushplan.planning.two_level import TwoLevelRRT, paper

pytestmark = pytest.mark.sim

CUBE = (0.06, 0.06, 0.06)
WALL = Obstacle("wall", size=(0.30, 0.02, 0.08), x=0.0, y=0.10)
"""A wall along x whose near face is at y = 0.09."""


def cube_scene(*obstacles: Obstacle) -> SceneConfig:
    return SceneConfig(object="box", size=CUBE, obstacles=obstacles)


def can(**changes: object) -> Obstacle:
    """A light movable can in the way of a straight push along +y from the origin."""
    return dataclasses.replace(
        Obstacle("cylinder", size=(0.05, 0.05, 0.08), x=0.0, y=0.0, movable=True, mass=0.05), **changes
    )


def can_problem(seed: int = 1, **changes: object) -> Problem:
    """The cube pushed 14 cm along y, position only, through where the can stands."""
    cfg = dataclasses.replace(PlannerConfig(), goal_tolerance_deg=180.0, max_iterations=60)
    start, goal = Placement(0.0, -0.08, 0.0, "-z"), Placement(0.0, 0.06, 0.0, "-z")
    return Problem(scene=cube_scene(can(**changes)), start=start, goal=goal, planner=cfg, seed=seed)


def wall_problem(seed: int = 1, **changes: object) -> Problem:
    """The cube pushed 14 cm along y, position only, past a wall 16 cm wide across its way."""
    wall = Obstacle("wall", size=(0.16, 0.02, 0.08), x=0.0, y=0.0)
    cfg = dataclasses.replace(PlannerConfig(), goal_tolerance_deg=180.0, max_iterations=200, improve=0.0, **changes)
    start, goal = Placement(0.0, -0.07, 0.0, "-z"), Placement(0.0, 0.07, 0.0, "-z")
    return Problem(scene=cube_scene(wall), start=start, goal=goal, planner=cfg, seed=seed)


def straight_push(world: World, y0: float, y1: float) -> bool:
    line = push_ops.Push(np.array([0.0, y0, 0.03]), np.array([0.0, y1, 0.03]), 0.1)
    return push_ops.execute(world, line, line.periods(0.05), 0.05, 3.0)


# --- the problem ---------------------------------------------------------------------------
def test_obstacles_round_trip_through_toml_as_obstacle_tables(tmp_path):
    problem = dataclasses.replace(Problem(), scene=cube_scene(WALL, can(x=0.15, max_displacement=0.05, friction=0.4)))
    problem = dataclasses.replace(problem, start=Placement(0.0, -0.1, 0.0, "-z"), goal=Placement(0.0, -0.2, 0.0, "-z"))
    path = tmp_path / "p.toml"
    problem.save(path)
    assert "[[obstacle]]" in path.read_text() and "obstacles" not in path.read_text()
    assert Problem.load(path) == problem
    assert "obstacle" not in Problem().to_dict()  # no obstacles: the dict (and plan.json) as before


def test_the_commented_clutter_example_loads():
    problem = Problem.load("clutter")  # shipped, by name
    assert [o.kind for o in problem.scene.obstacles] == ["wall", "cylinder"]
    TwoLevelRRT(problem)  # its start and goal are clear of the obstacles


BAD = {
    "overlaps the start": ("kind = 'box'\nx = 0.0\ny = -0.1", "obstacle[0] (a box at (0.0, -0.1)) overlaps the start"),
    "overlaps the goal": ("kind = 'wall'\nx = 0.0\ny = 0.1", "obstacle[0] (a wall at (0.0, 0.1)) overlaps the goal"),
    "off the table": ("kind = 'box'\nx = 0.6\ny = 0.0", "obstacle[0] at (0.6, 0.0) is off the table"),
    "negative size": ("kind = 'box'\nsize = [0.1, -0.1, 0.1]\nx = 0.2\ny = 0.0", "obstacle[0].size must be"),
    "nan size": ("kind = 'box'\nsize = [nan, 0.1, 0.1]\nx = 0.2\ny = 0.0", "obstacle[0].size must be"),
    "unknown kind": ("kind = 'pyramid'\nx = 0.2\ny = 0.0", "obstacle[0].kind must be one of box, cylinder, wall"),
    "unknown key": ("kind = 'box'\nheight = 0.1", "obstacle[0]: unknown key 'height'"),
    "no x": ("kind = 'box'\ny = 0.2", "obstacle[0]: missing key 'x'"),  # never silently at the table's centre
    "no y": ("kind = 'box'\nx = 0.2", "obstacle[0]: missing key 'y'"),
    # Counted from 0, as the [[obstacle]] array, `scene.obstacles` and the flags `--scene.obstacles.1.x` count them.
    "the second of two": ("x = 0.2\ny = 0.0\n[[obstacle]]\nx = 0.2\ny = 0.0\nmass = -1.0", "obstacle[1].mass must be"),
    "second inside first": (
        "x = 0.2\ny = 0.0\n[[obstacle]]\nx = 0.2\ny = 0.01\nmovable = true",
        "obstacle[1] is movable and starts inside obstacle[0]",
    ),
}


def run_plan(problem, out, *flags: str) -> subprocess.CompletedProcess:
    return pushplan("plan", "--problem", str(problem), "--out", str(out), *flags)


def bad_problem(tmp_path, table: str):
    problem = tmp_path / "bad.toml"
    problem.write_text(
        "[scene]\nobject = 'box'\nsize = [0.06, 0.06, 0.06]\n"
        "[start]\nx = 0.0\ny = -0.1\nface = '-z'\n[goal]\nx = 0.0\ny = 0.1\nface = '-z'\n"
        f"[[obstacle]]\n{table}\n"
    )
    return problem


def one_error_line(result: subprocess.CompletedProcess) -> str:
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pushplan: error: "), result.stderr
    return lines[0].removeprefix("pushplan: error: ")


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_obstacles_are_one_error_line_naming_the_file_exit_2_and_no_plan(case, tmp_path):
    table, message = BAD[case]
    problem, out = bad_problem(tmp_path, table), tmp_path / "out"
    line = one_error_line(run_plan(problem, out))
    assert line.startswith(f"{problem}: {message}"), line  # FILE: obstacle[i] ..., i as the flags count
    assert not out.exists()  # nothing written, not even the output folder


def test_a_bad_obstacle_given_by_a_flag_is_named_by_that_flag(tmp_path):
    problem, out = bad_problem(tmp_path, "x = 0.2\ny = 0.0\n[[obstacle]]\nx = -0.2\ny = 0.0"), tmp_path / "out"
    line = one_error_line(run_plan(problem, out, "--scene.obstacles.1.size", "0.1,-0.1,0.1"))
    assert line.startswith("--scene.obstacles.1.size must be 3 numbers above 0"), line
    # A fault of the whole obstacle (here: over the start) names the flags that placed it, and the obstacle.
    line = one_error_line(run_plan(problem, out, "--scene.obstacles.1.x", "0.0", "--scene.obstacles.1.y", "-0.1"))
    assert line.startswith("--scene.obstacles.1.x, --scene.obstacles.1.y: obstacle[1] (a box at (0.0, -0.1)) overlaps")
    assert not out.exists()


def test_a_bad_obstacle_through_the_api_is_named_as_in_scene_obstacles():
    bad = dataclasses.replace(WALL, size=(0.3, float("nan"), 0.08))
    with pytest.raises(PushplanError, match=r"^scene\.obstacles\[1\]\.size must be 3 numbers"):
        dataclasses.replace(Problem(), scene=cube_scene(WALL, bad)).validated()
    with pytest.raises(TypeError, match="'x' and 'y'"):
        Obstacle("box")  # no position, no obstacle: none stands at the origin by default


# --- physics -------------------------------------------------------------------------------
def test_a_push_against_a_wall_stops_the_object_at_the_wall():
    free, walled = World(cube_scene()), World(cube_scene(WALL))
    for world in (free, walled):
        world.place_at_rest(Placement(0.0, 0.0, 0.0, "-z"), 3.0)
        assert straight_push(world, -0.1, 0.2)
    assert free.object_pose()[1] > 0.15  # without the wall the push carries the cube far past it
    # With it, the cube's far face ends at the wall's near face (y = 0.09), give or take the contact's softness.
    assert walled.object_pose()[1] == pytest.approx(0.09 - 0.03, abs=0.002)
    assert abs(walled.object_pose()[0]) < 0.005  # pushed square on, it stays on the line


def test_a_movable_obstacle_is_pushed_by_the_object_and_its_pose_replays_exactly():
    world = World(cube_scene(can()))
    world.place_at_rest(Placement(0.0, -0.08, 0.0, "-z"), 3.0)
    assert straight_push(world, -0.16, 0.08)
    assert world.obstacle_poses()[0, 1] > 0.05 and world.at_rest()  # the cube shoved the can along
    result = plan_with("greedy", can_problem(), workers=1)
    moved = result.final_obstacle_poses
    assert result.success and moved is not None and np.linalg.norm(moved[0, :2]) > 0.05
    again = replay(result)
    assert again.agrees and again.obstacle_diff_m <= 1e-9
    data = result.to_dict()
    assert np.allclose(data["pushes"][-1]["obstacle_poses"], moved)
    result.pushes[-1].obstacles[0, 0] += 1e-3  # a prediction the replay does not meet
    assert not replay(result).agrees


def test_a_push_that_moves_an_obstacle_past_max_displacement_is_no_outcome():
    for limit, kept in ((None, True), (0.2, True), (0.03, False)):
        problem = can_problem(max_displacement=limit)
        world = World(problem.scene)
        world.place_at_rest(problem.start, 3.0)
        line = push_ops.Push(np.array([0.0, -0.16, 0.03]), np.array([0.0, 0.08, 0.03]), 0.1)
        target = world.placement_pose(problem.goal)
        outcome = simulate_action(world, problem.planner, world.snapshot(), line, target)
        assert (outcome is not None) == kept, limit
    # A whole plan keeps the can within its 3 cm: greedy gets the cube round it.
    problem = can_problem(max_displacement=0.03)
    problem = dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, improve=0.0))
    result = plan_with("greedy", problem, workers=1)
    assert result.success and np.linalg.norm(result.final_obstacle_poses[0, :2]) <= 0.03


def test_a_small_trap_that_the_rrt_solves_and_greedy_cannot(monkeypatch):
    # Every way round the wall first takes the cube further from the goal, so pushing at the goal is a
    # local minimum (round a narrower wall, or a can it may push aside 3 cm, greedy gets: towards a
    # position-only goal the turns on the way cost it nothing).
    from pushplan.planning.greedy import Greedy

    problem = wall_problem()
    steps, real = [], Greedy.solve
    monkeypatch.setattr(Greedy, "solve", lambda *args: steps.append(1) or real(*args))
    greedy = plan_with("greedy", problem, workers=1)
    assert not greedy.success and greedy.stats.stop_reason == "local_minimum" and steps
    # The wall stands in the straight way, so the default planner does not try greedy first: the tree alone.
    steps.clear()
    result = plan_with("two-level", problem, workers=1)
    assert result.success and replay(result).agrees and not steps


def test_a_fixture_across_the_straight_way_blocks_it_a_low_sill_or_one_beside_it_does_not():
    start, goal = np.array([0.0, -0.07, 0.03, 1.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.07, 0.03, 1.0, 0.0, 0.0, 0.0])
    wall = Obstacle("wall", size=(0.16, 0.02, 0.08), x=0.0, y=0.0)

    def blocked(*obstacles: Obstacle, to: np.ndarray = goal) -> bool:
        return World(cube_scene(*obstacles)).way_blocked(start, to)

    assert blocked(wall)
    assert blocked(dataclasses.replace(wall, size=(0.02, 0.02, 0.08), x=0.005))  # a post across the centre line
    assert blocked(dataclasses.replace(wall, size=(0.16, 0.02, 0.02)))  # a 2 cm curb
    assert blocked(Obstacle("cylinder", size=(0.03, 0.03, 0.08), x=0.0, y=0.05))  # a round post near the goal
    assert not blocked(dataclasses.replace(wall, size=(0.02, 0.02, 0.08), x=0.035))  # a post clipping one side
    assert not blocked(dataclasses.replace(wall, size=(0.16, 0.02, 0.004)))  # a 4 mm sill, below STEP_OVER_M
    assert not blocked(Obstacle("box", size=(0.16, 0.02, 0.08), x=0.0, y=0.0, movable=True))  # movable: pushed aside
    assert not blocked(Obstacle("cylinder", size=(0.03, 0.03, 0.08), x=0.0, y=0.1))  # beyond the goal
    assert not blocked()
    assert not blocked(wall, to=start + [0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # a way along the wall, not across it


# --- search --------------------------------------------------------------------------------
def test_sampled_states_never_overlap_static_obstacles():
    # Two blocks cover a third of the workspace: unchecked, about a third of the samples would overlap one.
    blocks = (
        Obstacle("box", size=(0.5, 0.1, 0.05), x=0.0, y=-0.1),
        Obstacle("box", size=(0.2, 0.2, 0.05), x=0.1, y=0.2),
    )
    cfg = dataclasses.replace(PlannerConfig(), goal_bias=0.0)
    problem = Problem(cube_scene(*blocks), Placement(-0.2, 0.05, 0.0, "-z"), Placement(0.2, 0.05, 0.0, "-z"), cfg)
    rrt = TwoLevelRRT(problem)
    rng = np.random.default_rng(0)
    # An independent check: MuJoCo's contacts between the cube, put there, and the blocks.
    model = rrt.world.model
    data = mujoco.MjData(model)
    blocks_ids = {model.geom(f"obstacle{i}").id for i in range(2)}
    for _ in range(300):
        data.qpos[:7] = rrt.random_state(rng)
        mujoco.mj_forward(model, data)
        pairs, dist = data.contact.geom[: data.ncon], data.contact.dist[: data.ncon]
        into = np.isin(pairs, list(blocks_ids)).any(axis=1) & (dist < 0.0)
        assert not into.any(), data.qpos[:2]


def test_the_arms_approach_goes_round_an_obstacle_never_through_it():
    wall = Obstacle("wall", size=(0.02, 0.24, 0.06), x=-0.12, y=0.0)  # low, between the arm's base and the cube
    world = World(SceneConfig(object="box", size=CUBE, robot="katana", obstacles=(wall,)))
    world.place_at_rest(Placement(0.0, 0.0, 0.0, "-z"), 3.0)
    world.driver.hold(world.driver.ik.solve(np.array([-0.2, 0.0, 0.03])))  # the tip low on the base's side of the wall
    model, data = world.model, mujoco.MjData(world.model)
    data.qpos[:] = world.data.qpos
    links = [g for g in range(model.ngeom) if model.body(model.geom_bodyid[g]).name.startswith("katana_link")]
    links = [g for g in links if model.geom_contype[g]]

    def clearance(q: np.ndarray) -> float:
        data.qpos[[model.joint(j).qposadr[0] for j in world.robot.joints]] = q
        mujoco.mj_kinematics(model, data)
        return min(mujoco.mj_geomDistance(model, data, g, model.geom("obstacle0").id, 0.1, None) for g in links)

    found = push_ops.sample_pushes_inplace(world, world.object_pose(), np.random.default_rng(0), 6, 0.05, 0.1, 0.05)
    assert len(found) == 6
    for push in found:
        path = push.motion.approach[:, 1:]
        assert clearance(path[0]) > 0 and clearance(path[-1]) > 0
        # Straight through joint space the arm would sweep through the wall; the approach goes over it.
        assert min(clearance(q) for q in np.linspace(path[0], path[-1], 100)) < 0
        dense = np.concatenate([np.linspace(a, b, 50) for a, b in itertools.pairwise(path)])
        assert min(clearance(q) for q in dense) > 0


# --- seeing --------------------------------------------------------------------------------
def test_simulate_places_the_object_among_a_problems_obstacles(tmp_path, capsys):
    from pushplan.cli import main

    problem = dataclasses.replace(can_problem(), scene=cube_scene(WALL, can(x=0.15, y=-0.08)))
    problem = dataclasses.replace(problem, start=Placement(0.0, 0.0, 0.0, "-z"))
    problem.save(tmp_path / "p.toml")
    assert main(["simulate", "--problem", str(tmp_path / "p.toml"), "--push=0,-0.1,0.03:0,0.2,0.03", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["pose"][1] == pytest.approx(0.06, abs=0.002)  # stopped by the wall
    assert out["obstacle_poses"][0][:2] == pytest.approx([0.15, -0.08], abs=1e-4)  # the can, untouched


def test_the_tree_view_draws_the_obstacles(tmp_path, monkeypatch):
    import matplotlib.axes

    from pushplan.render.plots import plot_tree

    result = plan_with("greedy", can_problem(), workers=1)
    drawn = []
    original = matplotlib.axes.Axes.add_patch
    monkeypatch.setattr(
        matplotlib.axes.Axes,
        "add_patch",
        lambda ax, p: drawn.append((type(p).__name__, p.get_fill())) or original(ax, p),
    )
    assert plot_tree(result, tmp_path / "tree.png").exists()
    # The can where it starts (filled) and where the plan leaves it (an outline), and the workspace.
    assert drawn == [("Circle", True), ("Circle", False), ("Rectangle", False)]


def test_a_movable_obstacle_inside_another_is_refused():
    with pytest.raises(PushplanError, match=r"scene\.obstacles\[1\] is movable and starts inside obstacle\[0\]"):
        World(cube_scene(WALL, can(y=0.11)))
    World(cube_scene(WALL, dataclasses.replace(WALL, x=0.1)))  # fixtures may overlap: they never move


def test_the_goal_bias_backs_off_while_goal_directed_extensions_bring_the_tree_no_closer(monkeypatch):
    problem = wall_problem(goal_backoff=1)
    seen = []
    original = TwoLevelRRT.random_state

    def spy(self, rng, goal_bias=None):
        seen.append(goal_bias)
        return original(self, rng, goal_bias)

    monkeypatch.setattr(TwoLevelRRT, "random_state", spy)
    # The paper's local planner (`rrt.paper`): the backoff seen along the search that this seed's numbers describe.
    assert TwoLevelRRT(paper(problem), workers=1).plan().success
    assert seen[0] == 0.5 and set(seen) == {0.5, 0.25, 0.125, 0.0625}  # halved, down to an eighth
    assert 0.5 in seen[seen.index(0.0625) :]  # and restored once a node came closer


def test_a_new_obstacle_kind_is_one_registry_entry_that_the_model_and_the_plots_follow(tmp_path, monkeypatch):
    import matplotlib.axes

    from pushplan.render.plots import plot_tree
    from pushplan.sim import obstacles

    # A round post of a kind nobody outside the registry has heard of: a disc in the model and on the plot.
    monkeypatch.setitem(obstacles.OBSTACLE_KINDS, "post", obstacles.ObstacleShape((0.03, 0.03, 0.12), round=True))
    problem = dataclasses.replace(can_problem(), scene=cube_scene(Obstacle("post", x=0.15, y=0.0)))
    world = World(problem.validated().scene)
    assert world.model.geom("obstacle0").type == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert world.model.geom("obstacle0").size[:2] == pytest.approx([0.015, 0.06])
    one_step = dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, max_iterations=1))
    result = plan_with("greedy", one_step, workers=1)
    drawn = []
    original = matplotlib.axes.Axes.add_patch
    monkeypatch.setattr(
        matplotlib.axes.Axes, "add_patch", lambda ax, p: drawn.append(type(p).__name__) or original(ax, p)
    )
    plot_tree(result, tmp_path / "tree.png")
    assert drawn == ["Circle", "Rectangle"]  # the post as a disc, and the workspace


# --- perturbed worlds ----------------------------------------------------------------------
def test_a_perturbed_world_scales_each_movable_obstacles_friction_and_mass_by_draws_of_its_own():
    from pushplan.planning.local import LocalPushPlanner
    from pushplan.sim.perturb import Perturbation, drawn_world

    problem = dataclasses.replace(
        can_problem(), scene=cube_scene(WALL, can(x=0.15, friction=0.4), can(x=-0.15, y=-0.05, mass=0.1))
    )
    ranges = Perturbation(friction=0.3, mass=0.2)
    world, factors = drawn_world(problem, ranges, 0, 0)
    nominal = World(problem.scene)
    assert len(factors.obstacles) == 2 and factors.obstacles[0] != factors.obstacles[1]
    for i, drawn in zip(world.movable, factors.obstacles, strict=True):
        geom, body = world.model.geom(f"obstacle{i}"), world.model.body(f"obstacle{i}")
        assert geom.friction[0] == pytest.approx(drawn.friction * nominal.model.geom(f"obstacle{i}").friction[0])
        assert body.mass[0] == pytest.approx(drawn.mass * nominal.model.body(f"obstacle{i}").mass[0])
        assert body.inertia == pytest.approx(drawn.mass * nominal.model.body(f"obstacle{i}").inertia)
        assert 0.7 <= drawn.friction <= 1.3 and 0.8 <= drawn.mass <= 1.2
    assert world.model.geom("obstacle0").friction[0] == nominal.model.geom("obstacle0").friction[0]  # the wall
    # The object's factors are drawn first: the same with or without movable obstacles.
    bare_factors = drawn_world(dataclasses.replace(problem, scene=cube_scene(WALL)), ranges, 0, 0)[1]
    assert dataclasses.replace(factors, obstacles=()) == bare_factors
    # Unperturbed: the nominal model, obstacles and all.
    same = drawn_world(problem, Perturbation(), 0, 0)[0]
    for array in ("geom_friction", "body_mass", "body_inertia", "body_simple"):
        assert np.array_equal(getattr(same.model, array), getattr(nominal.model, array))
    # The obstacles' factors come from a stream of their own: the caller's generator (a robust
    # planner's, which goes on to draw its next copy and its targets) goes on as without them.
    with_them, without = np.random.default_rng(0), np.random.default_rng(0)
    drawn = [ranges.draw(with_them, 2) for _ in range(2)]
    assert [dataclasses.replace(f, obstacles=()) for f in drawn] == [ranges.draw(without) for _ in range(2)]
    assert with_them.random() == without.random()
    # Robust planning's copies are perturbed the same way.
    robust = dataclasses.replace(problem.planner, robust=2, robust_friction=0.3, robust_mass=0.2)
    local = LocalPushPlanner(World(problem.scene), robust, np.random.default_rng(0))
    local.close()
    for copy, drawn in local._pool.bench.copies:
        assert copy.model.body("obstacle2").mass[0] == pytest.approx(drawn.obstacles[1].mass * 0.1)


# --- executing among movable obstacles ------------------------------------------------------
def test_an_observation_carries_the_movable_obstacles_and_one_without_them_is_read_as_before():
    from pushplan.execution.robot_io import (
        Guarded,
        RobotFailure,
        SimulatedRobot,
        observation_dict,
        observation_of,
        observed_in,
    )

    world = World(cube_scene(WALL, can(x=0.15)))
    world.place_at_rest(Placement(0.0, -0.08, 0.0, "-z"), 3.0)
    seen = observed_in(world)
    assert np.array_equal(seen.obstacles, world.obstacle_poses()) and seen.obstacles.shape == (1, 7)
    message = json.loads(json.dumps(observation_dict(seen)))  # as the protocol carries it
    assert np.array_equal(observation_of(message).obstacles, seen.obstacles)
    older = {k: v for k, v in message.items() if k != "obstacle_poses"}  # a robot's side that does not send them
    assert observation_of(older).obstacles is None
    assert "obstacle_poses" not in observation_dict(observed_in(World(cube_scene(WALL))))  # no movable: as before
    with pytest.raises(RobotFailure, match="obstacle poses are 7 finite numbers"):
        observation_of({**message, "obstacle_poses": [[0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0]]})
    guard = Guarded(SimulatedRobot(world, 3.0), kind=world.robot, timeout=5.0, max_jump=0.3, movable=2)
    with pytest.raises(RobotFailure, match="an observation has 1 obstacle poses; the scene has 2"):
        guard.observe()


def test_the_closed_loops_model_puts_the_movable_obstacles_where_they_were_seen():
    from pushplan.execution.loop import observe_on
    from pushplan.execution.robot_io import Observation

    problem = can_problem()
    model = World(problem.scene)
    model.place_at_rest(problem.start, 3.0)
    assert straight_push(model, -0.14, 0.1)  # the model's own simulation (a check, a repair) shoves the can along
    assert model.obstacle_poses()[0, 1] > 0.05
    there = np.array([[0.1, 0.1, 0.04, 1.0, 0.0, 0.0, 0.0]])
    observe_on(model, Observation(problem_start := model.object_pose(), 1.0, None, there))
    assert np.array_equal(model.obstacle_poses(), there) and np.array_equal(model.object_pose(), problem_start)
    observe_on(model, Observation(problem_start, 2.0))  # not seen, not predicted: where the problem starts it
    assert model.obstacle_poses()[0, :2] == pytest.approx([0.0, 0.0], abs=1e-9)


def test_a_replan_starts_from_the_movable_obstacles_where_the_robots_side_sees_them(monkeypatch):
    from pushplan.execution.loop import ExecutionConfig, execute_live
    from pushplan.execution.robot_io import SimulatedRobot
    from pushplan.planning import two_level as rrt
    from pushplan.result.plan import Plan

    problem = can_problem()
    problem = dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, max_iterations=2))
    real = World(problem.scene)
    can_at = int(real.model.joint("obstacle0").qposadr[0])
    real.data.qpos[can_at : can_at + 2] = [0.12, 0.1]  # the real can is not where the problem says
    start = real.place_at_rest(problem.start, 3.0)
    seen_by_replans = []

    class Spy(rrt.LocalPushPlanner):
        def __init__(self, world, *args, **kwargs):
            seen_by_replans.append(world.obstacle_poses())  # the replanning World at its root
            super().__init__(world, *args, **kwargs)

    monkeypatch.setattr(rrt, "LocalPushPlanner", Spy)
    empty = Plan(problem, start, World(problem.scene).placement_pose(problem.goal), [], False)  # replans at once
    cfg = ExecutionConfig(closed_loop=True, max_replans=1, replan_time=5.0)
    execute_live(empty, SimulatedRobot(real, 3.0), cfg)
    assert len(seen_by_replans) == 1
    assert seen_by_replans[0][0, :2] == pytest.approx([0.12, 0.1], abs=1e-3)  # not the problem's (0, 0)


def test_without_obstacle_poses_from_the_robots_side_the_loop_assumes_the_plans_predictions(monkeypatch):
    from pushplan.execution import loop as execution
    from pushplan.execution.loop import ExecutionConfig, execute_live
    from pushplan.execution.robot_io import SimulatedRobot, observed_in

    plan = plan_with("greedy", can_problem(), workers=1)
    assert plan.pushes and plan.final_obstacle_poses[0, 1] > 0.02  # the plan shoves the can

    class Blind(SimulatedRobot):  # an older robot's side: it reports the object alone
        def observe(self):
            return observed_in(self.world)._replace(obstacles=None)

    given = []
    original = execution.observe_on
    monkeypatch.setattr(
        execution, "observe_on", lambda model, seen: given.append(seen.obstacles) or original(model, seen)
    )
    rows = []
    real = World(plan.problem.scene)
    real.place_at_rest(plan.problem.start, 3.0)
    result = execute_live(plan, Blind(real, 3.0), ExecutionConfig(closed_loop=True), record=rows.append)
    assert result.success and result.replans == result.repairs == 0
    assert given[0] is None  # before the first push: where the problem starts them
    for seen, planned in zip(given[1:], plan.pushes, strict=False):
        assert np.array_equal(seen, planned.obstacles)  # after push k: where push k was predicted to leave them
    assert all("obstacle_poses" not in r["after"] for r in rows if r["kind"] == "push")
    rows = []
    real = World(plan.problem.scene)
    real.place_at_rest(plan.problem.start, 3.0)
    assert execute_live(plan, SimulatedRobot(real, 3.0), ExecutionConfig(closed_loop=True), record=rows.append).success
    assert all(len(r["after"]["obstacle_poses"]) == 1 for r in rows if r["kind"] == "push")  # seen, and recorded


def test_over_the_protocol_the_movable_obstacles_are_observed_as_in_process(tmp_path):
    from pushplan.execution.loop import ExecutionConfig, execute_plan, execute_remote
    from pushplan.sim.perturb import Perturbation
    from test_live import robot_sim, without_times

    plan = plan_with("greedy", can_problem(), workers=1)
    plan.save(tmp_path / "plan.json")
    cfg = ExecutionConfig(trials=2, seed=3, closed_loop=True, workers=1, replan_time=5.0)
    local = execute_plan(plan, Perturbation.parse("friction=0.3,mass=0.2"), cfg)
    rows: list[dict] = []
    served = ("--perturb", "friction=0.3,mass=0.2", "--seed", "3", "--connections", "2")
    with robot_sim(tmp_path / "plan.json", *served) as (address, _):
        remote = execute_remote(plan, address, cfg, record=rows.append)
    assert [without_times(r) for r in remote.per_trial] == [without_times(r) for r in local.per_trial]
    assert all(len(r.factors["obstacles"]) == 1 for r in remote.per_trial)  # the can's own draws
    pushes = [r for r in rows if r["kind"] == "push"]
    assert pushes and all(len(r["after"]["obstacle_poses"]) == 1 for r in pushes)


def test_a_repairs_pushes_predict_the_movable_obstacles_as_a_plans_do():
    from pushplan.execution.loop import ExecutionConfig, repair
    from pushplan.execution.robot_io import observed_in

    plan = plan_with("greedy", can_problem(), workers=1)
    model = World(plan.problem.scene)
    off = plan.pushes[0].pose.copy()
    off[0] += 0.015  # the object seen 1.5 cm off where the first push should have left it
    model.settle_at(off, 3.0)
    fix = repair(
        model, observed_in(model), plan.pushes[0], plan.problem.planner, np.random.default_rng(0), ExecutionConfig()
    )
    assert fix and all(p.obstacles.shape == (1, 7) for p in fix)  # what a robot's side that does not see them assumes


def test_a_repair_towards_a_position_only_goal_turns_the_object_back_to_the_pose_it_missed():
    # The goal leaves the orientation free, but the plan's later pushes were planned from the missed
    # pose: seen there turned 10 degrees, the object is pushed back within the drift tolerance, turn and all.
    from pushplan.execution.loop import ExecutionConfig, repair
    from pushplan.execution.robot_io import observed_in
    from pushplan.geometry.poses import GoalRegion

    problem = can_problem()
    problem = dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, improve=0.0))
    plan = plan_with("greedy", problem, workers=1)
    missed, tolerance = plan.pushes[0], ExecutionConfig()
    model = World(plan.problem.scene)
    turned = missed.pose.copy()
    turned[3:] = quat_mul(yaw_quat(np.radians(10.0)), turned[3:])
    model.settle_at(turned, 3.0)
    near = GoalRegion(missed.pose, tolerance.drift_m, tolerance.drift_deg)
    assert model.object_pose() not in near
    fix = repair(model, observed_in(model), missed, plan.problem.planner, np.random.default_rng(0), tolerance)
    assert fix and fix[-1].pose in near
