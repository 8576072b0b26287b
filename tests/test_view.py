"""The browser viewer: the scene from the model, the recorded replay, the timeline, live planning, a real browser."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

from pushplan import replay
from pushplan.cli import main
from pushplan.geometry.poses import rotation_error_deg, translation_error
from pushplan.result.plan import Plan
from pushplan.robots.base import TIP_RADIUS as FINGER_RADIUS

pytestmark = pytest.mark.sim

viser = pytest.importorskip("viser", reason="the viewer's optional extra: pip install 'pushplan[view]'")

from pushplan.viewer.page import LivePage, PlanPage, start_server, stop_server  # noqa: E402
from pushplan.viewer.scene import SceneNodes, record  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))  # _browser: headless Chromium
SHAPES = """
<mujoco>
  <asset><mesh name="tetra" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.1"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="0.5 0.4 0.01" rgba="0.5 0.5 0.5 1"/>
    <body name="obstacle" pos="0.2 0 0.05">
      <geom name="box" type="box" size="0.01 0.02 0.03" rgba="1 0 0 1"/>
      <geom name="ball" type="sphere" size="0.02" pos="0 0 0.1" rgba="0 1 0 0.5"/>
      <geom name="pill" type="capsule" size="0.01 0.05" pos="0.1 0 0" rgba="0 0 1 1"/>
      <geom name="can" type="cylinder" size="0.03 0.04" pos="0 0.1 0"/>
      <geom name="egg" type="ellipsoid" size="0.01 0.02 0.03" pos="0 0.2 0"/>
      <geom name="tetra" type="mesh" mesh="tetra" pos="0 0.3 0"/>
      <geom name="hidden" type="sphere" size="0.01" group="4"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture
def server():
    s = start_server("127.0.0.1", 0)
    yield s
    stop_server(s)


def test_every_drawn_geom_of_any_body_becomes_a_scene_node_of_its_size_and_colour(server):
    model = mujoco.MjModel.from_xml_string(SHAPES)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    poses = np.concatenate([data.xpos, data.xquat], axis=1)
    nodes = SceneNodes(server, model, poses)
    body = model.body("obstacle").id
    frame = nodes.frames[body]
    np.testing.assert_allclose(frame.position, [0.2, 0.0, 0.05])
    box = nodes.geoms[model.geom("box").id]
    np.testing.assert_allclose(box.dimensions, [0.02, 0.04, 0.06])
    assert tuple(box.color) == (255, 0, 0)
    ball = nodes.geoms[model.geom("ball").id]
    assert ball.radius == pytest.approx(0.02) and ball.opacity == pytest.approx(0.5)
    np.testing.assert_allclose(ball.position, [0.0, 0.0, 0.1])
    can = nodes.geoms[model.geom("can").id]
    assert (can.radius, can.height) == (pytest.approx(0.03), pytest.approx(0.08))
    pill = nodes.geoms[model.geom("pill").id]
    assert np.ptp(pill.vertices[:, 2]) == pytest.approx(0.12, abs=1e-6)  # the cylinder's 0.1 and two caps of 0.01
    tetra = nodes.geoms[model.geom("tetra").id]
    assert len(tetra.faces) == 4
    floor = nodes.geoms[model.geom("floor").id]
    np.testing.assert_allclose(floor.dimensions[:2], [1.0, 0.8])
    assert model.geom("hidden").id not in nodes.geoms  # group 4: hidden, as MuJoCo's viewer does


def test_recording_ends_each_push_where_replay_does_and_finds_where_the_finger_met_the_object(easy_plan):
    world, rec = record(easy_plan)
    obj = world.model.body("object").id
    assert len(rec.keys) == len(easy_plan.pushes) + 1 and rec.keys == sorted(rec.keys)
    replayed = replay(easy_plan)
    for k, pose in enumerate(replayed.poses, start=1):
        shown = rec.frames[rec.keys[k], obj]
        assert translation_error(shown, pose) < 1e-3 and rotation_error_deg(shown, pose) < 0.5  # one step apart
    assert obj in rec.moving and 0 not in rec.moving  # the object moves, the world body does not
    for planned, contact in zip(easy_plan.pushes, rec.contacts, strict=True):
        assert contact is not None
        line = planned.push.end - planned.push.start
        t = np.clip((contact - planned.push.start) @ line / (line @ line), 0.0, 1.0)
        # The contact is on the tip's surface, where the tip centre's line passes.
        assert np.linalg.norm(planned.push.start + t * line - contact) < FINGER_RADIUS + 0.005


def test_an_arm_plan_is_recorded_with_the_arm_moving_through_its_joint_trajectories():
    from pushplan import plan
    from test_katana import katana_problem

    arm_plan = plan(katana_problem(max_nodes=4), workers=2)
    assert arm_plan.pushes
    world, rec = record(arm_plan)
    links = [world.model.body(f"katana_link{i}").id for i in range(1, 6)]
    assert set(links) <= set(rec.moving) and world.model.body("katana_base").id not in rec.moving
    # Between the settled states the arm approaches, pushes and retreats: more frames than its pushes' durations.
    assert len(rec.frames) > rec.fps * sum(p.periods * arm_plan.problem.planner.dt for p in arm_plan.pushes)
    assert all(c is not None for c in rec.contacts)


def test_the_timeline_steps_and_plays_through_the_recorded_frames(server, easy_plan):
    world, rec = record(easy_plan)
    page = PlanPage(server, easy_plan, world, rec)
    try:
        n = len(easy_plan.pushes)
        np.testing.assert_array_equal(page.scene.shown, rec.frames[rec.keys[0]])
        page.step("last")
        assert (page.push, page.after, int(page.slider.value)) == (n, True, n)
        np.testing.assert_array_equal(page.scene.shown, rec.frames[rec.keys[n]])
        page.step("first")
        page.step("next")
        assert (page.push, page.after) == (min(2, n), False)
        page.speed.value = "4x"
        page.toggle_play()
        assert page.play_button.label == "pause"
        end = time.monotonic() + 60
        while page._playing.is_set() and time.monotonic() < end:
            time.sleep(0.05)
        assert page.play_button.label == "play" and (page.push, page.after) == (n, True)
        np.testing.assert_array_equal(page.scene.shown[rec.moving], rec.frames[-1][rec.moving])
    finally:
        page.close()


def test_the_live_page_grows_the_planners_tree_and_then_shows_the_plan(server):
    from conftest import easy_problem
    from pushplan import TwoLevelRRT

    problem = easy_problem(seed=2)
    live = LivePage(server, problem)
    result = TwoLevelRRT(problem, progress=live.progress, workers=1).plan()
    assert live._parents == result.tree.parents
    np.testing.assert_allclose(np.array(live._poses)[1:], np.array(result.tree.poses)[1:])
    time.sleep(0.6)  # the page's thread draws what it heard
    assert len(live.nodes.points) == len(result.tree.poses)
    page = live.finish(result)
    try:
        assert page.n == len(result.pushes)
        assert len(page.nodes.points) == len(result.tree.poses)
    finally:
        page.close()


def test_view_refuses_a_missing_or_malformed_plan_in_one_line(tmp_path, capsys):
    assert main(["view", str(tmp_path / "none.json")]) == 2
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "pushplan.plan/1", "pushes": [')
    assert main(["view", str(bad)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("pushplan: error: ") for line in lines)
    assert "not found" in lines[0] and "bad.json" in lines[1]


def test_view_refuses_a_port_or_host_it_cannot_serve_on(easy_plan, tmp_path, capsys):
    easy_plan.save(tmp_path / "plan.json")
    assert main(["view", str(tmp_path / "plan.json"), "--port", "70000"]) == 2
    assert main(["view", str(tmp_path / "plan.json"), "--host", "192.0.2.1"]) == 2  # TEST-NET-1: no machine's own
    lines = capsys.readouterr().err.strip().splitlines()
    assert "--port must be between 0" in lines[0] and "cannot serve on --host 192.0.2.1" in lines[1]


def test_view_without_viser_says_how_to_install_it(easy_plan, tmp_path, capsys, monkeypatch):
    easy_plan.save(tmp_path / "plan.json")
    monkeypatch.setitem(sys.modules, "viser", None)  # as if not installed: importing it raises ImportError
    assert main(["view", str(tmp_path / "plan.json")]) == 2
    assert "pip install 'pushplan[view]'" in capsys.readouterr().err


@pytest.mark.browser
def test_a_real_browser_draws_the_plan_and_steps_to_its_last_push(easy_plan, tmp_path):
    import imageio.v3 as iio

    from _browser import Chromium, colour_pixels, distinct_colours, executable

    if executable() is None:
        pytest.skip("chromium is not installed (.ci/run installs it: apt-get install chromium)")
    path = tmp_path / "plan.json"
    easy_plan.save(path)
    world = record(Plan.load(path))[0]
    flange = world.model.geom_rgba[world.model.body("object").geomadr[0]][:3] * 255
    server = subprocess.Popen(
        [sys.executable, "-m", "pushplan.cli", "view", str(path), "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    browser = None
    try:
        line = server.stdout.readline()
        found = re.search(r"http://127\.0\.0\.1:\d+", line)
        assert found, f"no URL from pushplan view: {line!r} {server.stderr.read() if server.poll() else ''}"
        browser = Chromium(width=1024, height=700)
        browser.open(found.group(0))
        # WebGL draws on the CPU here: wait until the object's flange shows.
        before = browser.wait_for(lambda image: colour_pixels(image, flange) > 200, timeout=120)
        assert distinct_colours(before) > 30
        assert browser.evaluate("document.querySelectorAll('canvas').length") >= 1
        assert browser.evaluate("document.querySelectorAll('[role=slider]').length") >= 1
        buttons = browser.evaluate("[...document.querySelectorAll('button')].map(b => b.textContent.trim())")
        assert {"first", "prev", "next", "last", "play"} <= set(buttons)
        browser.click("last")

        def changed(image: np.ndarray) -> bool:
            return np.count_nonzero(np.abs(image.astype(int) - before).sum(axis=2) > 60) > 500

        after = browser.wait_for(changed, timeout=60)
        assert colour_pixels(after, flange) > 200  # still the object, moved

        downloads = tmp_path / "downloads"
        browser.save_downloads(downloads)
        browser.click("screenshot")
        end = time.monotonic() + 60
        while not list(downloads.glob("*.png")) and time.monotonic() < end:
            time.sleep(0.2)
        shot = iio.imread(next(downloads.glob("*.png")))
        assert shot.shape[0] > 100 and colour_pixels(shot[..., :3], flange) > 100  # the view, as a PNG
    finally:
        if browser is not None:
            browser.close()
        server.terminate()
        server.wait(timeout=30)
    assert browser is None or not browser.alive()
    from _browser import living_in_group

    assert not living_in_group(server.pid)


def test_plan_view_shows_planning_live_then_serves_the_plan_until_ctrl_c(tmp_path):
    from conftest import easy_problem, hear_ctrl_c

    easy_problem(seed=3).save(tmp_path / "problem.toml")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "pushplan.cli", "plan", "--problem", str(tmp_path / "problem.toml")]
        + ["--workers", "1", "--out", str(out), "--view"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=hear_ctrl_c,
    )
    try:
        summary, serving = proc.stdout.readline(), proc.stdout.readline()
        assert summary.startswith("reached the goal") and str(out / "plan.json") in summary
        assert re.match(r"viewing the plan at http://127\.0\.0\.1:\d+ \(Ctrl-C to stop\)", serving)
        assert Plan.load(out / "plan.json").success
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert "watching the planner at http://127.0.0.1:" in proc.stderr.read()
