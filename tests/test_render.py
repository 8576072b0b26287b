"""Rendering with MuJoCo's offscreen renderer (EGL on the CPU here)."""

import numpy as np
import pytest

from pushplan import World
from pushplan.actions.pushes import Push
from pushplan.render.frames import CameraConfig, PushMark, Renderer, render_plan

pytestmark = pytest.mark.sim

W, H = 320, 240


def green(img):
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (g > r + 40) & (g > b + 40)


def pink(img):
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (r > 180) & (r > g + 60) & (b > g + 20)


def neutral_grey(img):
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (np.abs(r - g) < 12) & (np.abs(g - b) < 14) & (r > 60) & (r < 200)


def object_mask(world, renderer, pose):
    """Pixels where the object at `pose` is drawn: a render with it there against one with it gone."""
    world.place_object(pose)
    there = renderer.render()
    world.place_object(np.r_[5.0, 5.0, 0.5, pose[3:]])
    gone = renderer.render()
    return np.any(there != gone, axis=2), there


def test_goal_phantom_and_both_flanges_are_visible(easy_plan):
    world = World(easy_plan.problem.scene)
    plain = Renderer(world, None, W, H, CameraConfig())
    at_goal, _ = object_mask(world, plain, easy_plan.goal_pose)
    at_start, start_img = object_mask(world, plain, easy_plan.start_pose)
    plain.close()
    with_phantom = Renderer(world, easy_plan.goal_pose, W, H, CameraConfig())
    world.place_object(easy_plan.start_pose)
    img = with_phantom.render()
    with_phantom.close()
    assert img.shape == (H, W, 3)
    # The phantom's green is drawn, and where the object would be at the goal.
    phantom = green(img)
    assert phantom.sum() > 200
    assert (phantom & at_goal).sum() > 0.8 * phantom.sum()
    # Both flanges show in their colours where the object is.
    assert (pink(start_img) & at_start).sum() > 100
    assert (neutral_grey(start_img) & at_start).sum() > 100


def orange(img):
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (r > 200) & (g > 70) & (g < 160) & (b < 60)


def test_render_plan_writes_key_frames_and_video(easy_plan, tmp_path):
    ticks = []
    written = render_plan(
        easy_plan, video=tmp_path / "plan.mp4", frames=tmp_path / "frames", width=W, height=H, fps=10,
        progress=lambda done, total, push: ticks.append((done, total, push)),
    )  # fmt: skip
    # Progress is told every control period, up to all of them, with the push it is in.
    periods = sum(p.periods for p in easy_plan.pushes)
    assert len(ticks) == periods and ticks[-1] == (periods, periods, len(easy_plan.pushes))
    import imageio.v3 as iio

    pngs = sorted((tmp_path / "frames").glob("*_*.png"))
    assert [p.name for p in pngs] == ["00_start.png"] + [
        f"{i:02d}_push.png" for i in range(1, len(easy_plan.pushes) + 1)
    ]
    images = [iio.imread(p) for p in pngs]
    assert all(img.shape == (H, W, 3) for img in images)
    # No two frames alike (the last push's is the final pose: no copy of it); each push's line is drawn.
    assert len({img.tobytes() for img in images}) == len(images)
    sheet = iio.imread(tmp_path / "frames" / "sheet.png")
    assert sheet.shape[0] >= H and sheet.shape[1] >= len(images) * W  # all of them on one page
    assert tmp_path / "plan.mp4" in written
    import imageio.v2 as imageio

    with imageio.get_reader(tmp_path / "plan.mp4") as reader:
        video = [frame for frame in reader]
    assert video[0].shape == (H, W, 3)
    # Real time at 10 frames a second: at least one frame per control period of every push.
    assert len(video) >= periods * easy_plan.problem.planner.dt * 10
    assert not list(tmp_path.glob(".*tmp*"))


def test_a_push_frame_shows_the_push_line_contact_and_number(easy_plan):
    world = World(easy_plan.problem.scene)
    renderer = Renderer(world, None, W, H, CameraConfig())
    world.place_object(easy_plan.start_pose)
    plain = renderer.render()
    start, end = np.array([0.0, -0.25, 0.03]), np.array([0.0, -0.1, 0.03])
    renderer.mark = PushMark(2, 5, start, end, end + [0.0, 0.05, 0.0], contact=np.array([0.0, -0.16, 0.03]))
    marked = renderer.render()
    renderer.close()
    assert orange(plain).sum() == 0 and orange(marked).sum() > 50  # the line
    cyan = (marked[..., 0] < 60) & (marked[..., 1] > 150) & (marked[..., 2] > 170)
    assert cyan.sum() > 5  # the contact
    caption = np.any(marked[: H // 8, : W // 3] != plain[: H // 8, : W // 3], axis=2)
    assert caption.sum() > 100  # "push 2 of 5" in the top left corner


def test_the_parked_finger_leaves_no_trace_in_the_picture(easy_plan):
    """It waits 0.8 m above the table centre, out of the picture, but its shadow was a dark disc there."""
    world = World(easy_plan.problem.scene)
    renderer = Renderer(world, None, W, H, CameraConfig())
    world.place_object(easy_plan.start_pose)
    parked = renderer.render()
    away = Push(np.array([5.0, 5.0, 0.8]), np.array([5.1, 5.0, 0.8]), 0.1)
    world.driver.begin(away)  # the finger put far off the table
    world.place_object(easy_plan.start_pose)  # parks it again
    world.driver.begin(away)
    import mujoco

    mujoco.mj_forward(world.model, world.data)
    gone = renderer.render()
    renderer.close()
    assert np.array_equal(parked, gone)


def test_the_finger_is_out_of_sight_while_parked_and_in_sight_at_a_push_start(easy_plan):
    import mujoco

    world = World(easy_plan.problem.scene)
    world.place_object(easy_plan.start_pose)  # parks the finger
    mujoco.mj_forward(world.model, world.data)
    assert world.driver.out_of_sight() == [world.model.body("finger").id]
    world.driver.begin(Push(np.array([0.0, -0.3, 0.03]), np.array([0.0, -0.2, 0.03]), 0.1))
    mujoco.mj_forward(world.model, world.data)
    assert world.driver.out_of_sight() == []


def test_bad_frame_size_is_refused(easy_plan):
    from pushplan import PushplanError

    with pytest.raises(PushplanError, match="frame size"):
        render_plan(easy_plan, frames=None, width=4, height=4)
