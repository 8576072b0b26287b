"""Push-T: the planar model against textbook pushing and against gym-pusht itself, travel, planning, the protocol."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

pytest.importorskip("gym_pusht")
from shapely.geometry import LineString, Point

from pushplan import Plan, replay
from pushplan.cli import main
from pushplan.execution.protocol import serving
from pushplan.planar.calibrate import StrokeRecord, fit
from pushplan.planar.episodes import run_episode
from pushplan.planar.model import PlanarModel, PlanarParams
from pushplan.planar.planner import Stroke, execute, wrap
from pushplan.planar.pusht import (
    AGENT_RADIUS_M,
    GOAL,
    PushTTable,
    planner_for,
    t_footprint,
    to_pixels,
    uniform_t_footprint,
)
from pushplan.planar.remote import pusht_session
from pushplan.planar.shape import polygons_footprint
from pushplan.planar.travel import TIGHT_CLEARANCE_M

BOX = polygons_footprint([[[-0.05, -0.03], [0.05, -0.03], [0.05, 0.03], [-0.05, 0.03]]])


def env_at(pose: np.ndarray, agent=(0.2, 0.2)) -> PushTTable:
    """gym-pusht's env with the T at planar `pose` and the agent at `agent` [m].

    The angle is set first: pymunk turns a body about its centre of gravity, so setting it after the position
    (as gym-pusht's reset to a state does) moves the frame's origin."""
    table = PushTTable.reset(0)
    table.env.agent.position = tuple(to_pixels(agent))
    table.env.block.angle = float(pose[2])
    table.env.block.position = tuple(to_pixels(pose[:2]))
    table.env.space.step(table.env.dt)
    table.coverage = table.max_coverage = float(table.env._get_coverage())
    table.succeeded = table.coverage > 0.95
    return table


def test_box_pushed_through_its_centre_slides_straight() -> None:
    model = PlanarModel(BOX, 0.015)
    track, _ = model.sweep(np.zeros((1, 3)), np.array([[-0.08, 0.0]]), np.array([[0.02, 0.0]]))
    end = track[-1, 0]
    assert end[0] == pytest.approx(0.085, abs=1e-3)  # its side ends where the disc's edge does: 0.02 + 0.015 + 0.05
    assert abs(end[1]) < 1e-9 and abs(end[2]) < 1e-9


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_box_pushed_off_centre_turns_the_way_the_moment_says(side: float) -> None:
    # A push in +x at y > 0 has a moment -y * f_x about the centre: clockwise, so the yaw falls.
    model = PlanarModel(BOX, 0.015)
    track, _ = model.sweep(np.zeros((1, 3)), np.array([[-0.08, side * 0.02]]), np.array([[0.0, side * 0.02]]))
    assert np.sign(track[-1, 0, 2]) == -side
    assert track[-1, 0, 0] > 0.01


def test_frictionless_contact_pushes_only_along_the_normal() -> None:
    # The disc grazes the top side, 0.1 mm into it, moving along it: frictionless, the box only goes down by
    # that much; with friction it is dragged along too.
    start, end = np.array([[-0.04, 0.0449]]), np.array([[0.04, 0.0449]])
    slid = PlanarModel(BOX, 0.015).sweep(np.zeros((1, 3)), start, end)[0][-1, 0]
    assert abs(slid[0]) < 1e-6 and -3e-4 < slid[1] < -0.9e-4  # (it tilts as the disc passes, so a little more)
    dragged = PlanarModel(BOX, 0.015, PlanarParams(mu=0.5)).sweep(np.zeros((1, 3)), start, end)[0][-1, 0]
    assert dragged[0] > 2e-5


def test_friction_drags_the_object_sideways() -> None:
    # An oblique push: without friction the box moves along the normal only; with friction it follows the disc.
    start, end = np.array([[-0.08, 0.0]]), np.array([[0.0, 0.03]])
    slid = PlanarModel(BOX, 0.015).sweep(np.zeros((1, 3)), start, end)[0][-1, 0]
    stuck = PlanarModel(BOX, 0.015, PlanarParams(mu=1.0)).sweep(np.zeros((1, 3)), start, end)[0][-1, 0]
    assert stuck[1] > slid[1] + 0.005


def test_a_sticking_contact_carries_the_disc_with_the_object() -> None:
    """With friction enough, the contact does not slide: the disc's foot on the object's side moves only by the
    disc's radius times the object's turn (a disc that does not turn with it touches it by another rim point)."""
    start, end = np.array([[-0.08, 0.01]]), np.array([[0.0, 0.05]])

    def in_body(pose: np.ndarray, disc: np.ndarray) -> np.ndarray:
        c, s = math.cos(pose[2]), math.sin(pose[2])
        return np.array([[c, s], [-s, c]]) @ (disc - pose[:2])

    for mu, stays in ((5.0, True), (0.0, False)):
        track, discs = PlanarModel(BOX, 0.015, PlanarParams(mu=mu)).sweep(np.zeros((1, 3)), start, end, step=2e-4)
        moved = np.flatnonzero(np.any(track[:, 0] != 0.0, axis=1))
        first, last = in_body(track[moved[0], 0], discs[moved[0], 0]), in_body(track[-1, 0], discs[-1, 0])
        rolled = 0.015 * abs(track[-1, 0, 2] - track[moved[0], 0, 2])
        assert (abs(np.linalg.norm(last - first) - rolled) < 1e-3) == stays


def test_a_t_against_a_wall_is_pushed_off_it_when_nothing_brings_it_nearer() -> None:
    planner = planner_for()
    planner.goal = np.array([0.0, 0.6, 0.0])  # beyond the top wall: every push that helps goes through it
    pose = np.array([0.0, 0.249 - 0.12 - 0.004, 0.0])  # the stem's end 4 mm below the wall's face
    gap = float(planner._wall_gap(pose[None])[0])
    stroke = planner.choose(pose, np.array([0.0, -0.2]), np.random.default_rng(5))
    assert stroke is not None
    assert float(planner._wall_gap(stroke.predicted[None])[0]) > gap + 0.003


def test_coverage_equals_gym_pushts_on_random_poses() -> None:
    rng = np.random.default_rng(0)
    fp = t_footprint()
    for _ in range(20):
        pose = np.array([*rng.uniform(-0.05, 0.05, 2), rng.uniform(-math.pi, math.pi)])
        table = env_at(pose)
        assert fp.coverage(table.observe()[0], GOAL) == pytest.approx(table.env._get_coverage(), abs=1e-6)


def test_a_push_in_gym_pusht_moves_the_t_as_the_model_predicts() -> None:
    """Within 0.5 mm and 0.5 degrees over pushes that move the T 3-8 cm and turn it up to 45 degrees."""
    model = PlanarModel(t_footprint(), AGENT_RADIUS_M)
    rng = np.random.default_rng(1)
    pushed = 0
    for _ in range(6):
        pose = np.array([0.0, 0.0, rng.uniform(-math.pi, math.pi)])
        agent = np.array([-0.15, rng.uniform(-0.03, 0.08)])
        table = env_at(pose, agent)
        pose, first = table.observe()
        path: list[np.ndarray] = [first]
        for k in range(1, 21):
            table._step(agent + np.array([0.2 * k / 20, 0.0]), path)
        table._arrive(agent + np.array([0.2, 0.0]), path)
        after = table.observe()[0]
        predicted = model.push(pose, np.asarray(path), step=5e-4)
        pushed += np.linalg.norm(after[:2] - pose[:2]) > 0.01
        assert np.linalg.norm(predicted[:2] - after[:2]) < 5e-4
        assert abs(math.degrees(wrap(predicted[2] - after[2]))) < 0.5
    assert pushed >= 4


def test_travel_keeps_its_clearance_round_the_object() -> None:
    planner = planner_for()
    rng = np.random.default_rng(2)
    travelled = backed_off = 0
    for _ in range(40):
        pose = np.array([*rng.uniform(-0.12, 0.12, 2), rng.uniform(-math.pi, math.pi)])
        a, b = rng.uniform(-0.23, 0.23, (2, 2))
        if rng.random() < 0.3:  # the disc where a push left it: touching the object
            body = planner.model.footprint.placed(pose)
            a = np.asarray(body.exterior.interpolate(rng.random(), normalized=True).coords[0])
            a = a + (a - pose[:2]) / np.linalg.norm(a - pose[:2]) * AGENT_RADIUS_M
        if not planner.travel.reachable(pose, a, b[None])[0]:
            continue
        way = planner.travel.path(pose, a, b)
        assert way is not None  # reachable means a way is found
        travelled += 1
        body = planner.model.footprint.placed(pose).buffer(AGENT_RADIUS_M + 0.9 * TIGHT_CLEARANCE_M)
        start = 1 if body.contains(Point(a)) else 0  # a disc that starts touching first backs away, straight
        backed_off += start
        if len(way) - start >= 2:
            assert not body.intersects(LineString(way[start:]))
        assert np.allclose(way[0], a) and np.allclose(way[-1], b)
    assert travelled >= 25 and backed_off >= 3


def test_a_plan_replayed_in_the_model_covers_the_goal() -> None:
    planner = planner_for()
    rng = np.random.default_rng(3)
    start = np.array([0.08, -0.06, 2.0])
    chain = planner.plan(start, np.array([0.2, 0.2]), rng)
    pose = start
    for stroke in chain:
        pose = planner.model.push(pose, np.concatenate([stroke.travel, [stroke.end]]))
        assert np.allclose(pose, stroke.predicted, atol=2e-3)
    assert planner.coverage(pose) > 0.95
    again = planner.plan(start, np.array([0.2, 0.2]), np.random.default_rng(3))
    assert [s.to_dict() for s in again] == [s.to_dict() for s in chain]  # the same seed, the same plan


def test_an_episode_reaches_gym_pushts_success() -> None:
    row = run_episode(14)
    assert row.success and row.coverage > 0.95 and row.env_steps <= 300


def test_an_episode_through_the_protocol_is_the_one_in_process() -> None:
    with serving(pusht_session(0), 1) as address:
        remote = run_episode(14, address=address)
    local = run_episode(14)
    assert (remote.success, remote.env_steps, remote.pushes, remote.replans) == (
        local.success,
        local.env_steps,
        local.pushes,
        local.replans,
    )
    assert remote.coverage == pytest.approx(local.coverage, abs=1e-9)


def test_a_server_serving_other_seeds_is_named(tmp_path) -> None:
    with serving(pusht_session(100), 1) as address:
        assert main(["pusht", "--episodes", "1", "--robot-address", address, "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "flags",
    [
        ["--episodes", "0"],
        ["--first-seed", "-1"],
        ["--robot-address", "nonsense"],
        ["--robot-address", "127.0.0.1:99999"],
        ["--robot-address", "127.0.0.1:1"],  # nothing listens there
    ],
)
def test_bad_flags_one_line_and_nothing_written(flags: list[str], tmp_path, capsys) -> None:
    out = tmp_path / "o"
    assert main(["pusht", *flags, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pushplan: error:") and "Traceback" not in err[0]
    assert not out.exists()


def test_out_that_is_a_file_is_refused(tmp_path, capsys) -> None:
    out = tmp_path / "file"
    out.write_text("mine")
    assert main(["pusht", "--episodes", "1", "--out", str(out)]) == 2
    assert "is a file" in capsys.readouterr().err and out.read_text() == "mine"


def test_an_episode_starting_on_the_goal_is_done_at_once() -> None:
    table = env_at(GOAL + np.array([0.0005, 0.0, 0.0]))
    episode = execute(planner_for(), table, np.random.default_rng(0), reached=lambda pose: table.succeeded)
    assert episode.success and episode.pushes == 0 and table.steps == 0


def test_calibration_recovers_the_t_from_a_uniform_solids_guess() -> None:
    """Records made by gym-pusht's T (its centre of gravity and moment, frictionless), fitted from a uniform T."""
    truth = PlanarModel(t_footprint(), AGENT_RADIUS_M)
    rng = np.random.default_rng(4)
    records = []
    for _ in range(4):
        yaw = rng.uniform(-math.pi, math.pi)
        cog_y = 0.045 * math.cos(yaw)  # where the T's centre of gravity is, the frame's origin at (0, 0)
        before = np.array([0.0, 0.0, yaw])
        path = np.array([[-0.12, cog_y + rng.uniform(-0.025, 0.025)], [0.0, 0.0]])
        path[1] = path[0] + np.array([0.2, rng.uniform(-0.03, 0.03)])
        records.append(StrokeRecord(before, path, truth.push(before, path)))
        assert np.linalg.norm(records[-1].after[:2]) > 0.005  # each one pushes it
    result = fit(uniform_t_footprint(), AGENT_RADIUS_M, records, PlanarParams(mu=0.3), max_evaluations=80, step=2e-3)
    assert result.after.mean_m < 0.2 * result.before.mean_m
    assert result.params.mu < 0.05
    assert result.params.gyration == pytest.approx(math.sqrt(3000) * 1e-3, rel=0.1)
    turning_centre = uniform_t_footprint().cog + np.asarray(result.params.cog_shift)
    assert turning_centre == pytest.approx([0.0, 0.045], abs=2e-3)  # gym-pusht's, not the area's 40.7 mm


def test_without_gym_pusht_one_line_with_the_install_hint(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "gym_pusht", None)
    assert main(["pusht", "--episodes", "1", "--out", "/nonexistent/never-written"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'pushplan[pusht]'" in err[0]


@pytest.fixture(scope="module")
def pusht_plan(tmp_path_factory):
    """`pushplan plan --problem pusht`, as a user runs it: the shipped Push-T problem on the planar model."""
    out = tmp_path_factory.mktemp("pusht-plan")
    assert main(["plan", "--problem", "pusht", "--out", str(out), "--workers", "1"]) == 0
    return Plan.load(out / "plan.json")


def test_the_shipped_pusht_problem_plans_to_gym_pushts_goal_and_replays_exactly(pusht_plan) -> None:
    from pushplan.planar.plans import PlanarSetup

    setup = PlanarSetup.of(pusht_plan.problem)
    # The T as gym-pusht builds it: its convex pieces exactly (6300 mm^2), its centre of gravity at (0, 45) mm of
    # its body frame, which gym-pusht's goal pose (256, 256) px, 45 deg, puts at the table's (-31.8, 31.8) mm.
    assert setup.footprint.outline.area == pytest.approx(0.0063, abs=1e-12)
    assert setup.footprint.gyration == pytest.approx(math.sqrt(3000.0) * 1e-3, abs=1e-6)
    assert setup.goal == pytest.approx([-0.0318198, 0.0318198, math.pi / 4], abs=1e-7)
    assert pusht_plan.success and pusht_plan.pushes
    assert setup.footprint.coverage(_planar(pusht_plan.final_pose), setup.goal) > 0.95
    assert replay(pusht_plan).agrees
    assert pusht_plan.cost()["travel_m"] > 0.0  # the disc's way round the T counts in the plan's cost


def test_a_planar_plans_travel_goes_round_the_object_never_through_it(pusht_plan) -> None:
    from pushplan.planar.plans import PlanarSetup

    setup = PlanarSetup.of(pusht_plan.problem)
    before = setup.start
    for push in pusht_plan.pushes:
        body = setup.footprint.placed(before)
        way = LineString(push.travel) if len(push.travel) > 1 else Point(push.travel[0])
        assert way.distance(body) >= setup.model.radius - 1e-9  # the disc's edge never inside the T
        assert push.travel[-1] == pytest.approx(push.push.start[:2])  # it ends where the push's line starts
        before = _planar(push.pose)


def test_the_planar_plan_performed_on_gym_pusht_open_loop_reaches_its_success(pusht_plan) -> None:
    table = PushTTable.reset(pusht_plan.problem.seed)  # env.reset(seed=0): the problem's start
    for push in pusht_plan.pushes:
        table.perform(Stroke(push.travel, push.push.start[:2], push.push.end[:2], _planar(push.pose)))
    assert table.succeeded  # gym-pusht's own is_success: more than 95% of its goal covered


def test_a_planar_plan_is_not_executed_on_mujocos_worlds(pusht_plan, tmp_path, capsys) -> None:
    pusht_plan.save(tmp_path / "plan.json")
    assert main(["execute", str(tmp_path / "plan.json"), "--trials", "1"]) == 2
    assert "is a plan on the planar model: it executes on a planar table" in capsys.readouterr().err
    assert not (tmp_path / "execution-open.json").exists()


def test_an_edited_planar_plan_does_not_replay_as_it_says(pusht_plan, tmp_path) -> None:
    import json

    pusht_plan.save(tmp_path / "plan.json")
    data = json.loads((tmp_path / "plan.json").read_text())
    data["pushes"][0]["end"][0] += 0.01
    (tmp_path / "plan.json").write_text(json.dumps(data))
    assert not replay(Plan.load(tmp_path / "plan.json")).agrees


def test_a_planar_problem_refuses_mujocos_planners_and_mujoco_refuses_a_coverage_goal(capsys) -> None:
    import dataclasses

    from pushplan import PlannerConfig, Problem
    from pushplan.errors import PushplanError
    from pushplan.planning.registry import plan_with

    planar = Problem.load("pusht")
    with pytest.raises(PushplanError, match="the greedy planner plans with the mujoco model, this problem's is planar"):
        plan_with("greedy", planar)
    with pytest.raises(PushplanError, match="goal_coverage is a planar model's goal test"):
        Problem(planner=PlannerConfig(goal_coverage=0.95)).validated()
    with pytest.raises(PushplanError, match=r"model\.radius must be a number above 0"):
        dataclasses.replace(planar, model=dataclasses.replace(planar.model, radius=-1.0)).validated()


def _planar(pose) -> np.ndarray:
    from pushplan.planar.shape import pose2d

    return pose2d(np.asarray(pose))


def test_a_planar_box_reaches_a_pose_goal_within_its_tolerances_and_replays(tmp_path) -> None:
    from pathlib import Path

    from pushplan import Problem
    from pushplan.planning.registry import plan_with

    problem = Problem.load(Path(__file__).resolve().parents[1] / "examples" / "planar_box.toml")
    result = plan_with(None, problem)
    assert result.stats.planner == "planar" and result.success
    assert result.translation_error_m <= problem.planner.goal_tolerance_m
    assert result.rotation_error_deg <= problem.planner.goal_tolerance_deg
    assert all(p.travel is not None and len(p.travel) >= 1 for p in result.pushes)
    result.save(tmp_path / "plan.json")
    assert replay(Plan.load(tmp_path / "plan.json")).agrees
