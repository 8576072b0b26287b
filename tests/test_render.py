"""Rendering with MuJoCo's offscreen renderer (EGL on the CPU here)."""

import numpy as np
import pytest

from pushplan import World
from pushplan.viz.render import CameraConfig, Renderer, render_plan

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


def test_render_plan_writes_key_frames_and_video(easy_plan, tmp_path):
    written = render_plan(easy_plan, video=tmp_path / "plan.mp4", frames=tmp_path / "frames", width=W, height=H, fps=10)
    import imageio.v3 as iio

    pngs = sorted((tmp_path / "frames").glob("*.png"))
    assert len(pngs) == len(easy_plan.pushes) + 2  # start, every push, final
    assert all(iio.imread(p).shape == (H, W, 3) for p in pngs)
    assert tmp_path / "plan.mp4" in written
    import imageio.v2 as imageio

    with imageio.get_reader(tmp_path / "plan.mp4") as reader:
        video = [frame for frame in reader]
    assert video[0].shape == (H, W, 3)
    # Real time at 10 frames a second: at least one frame per control period of every push.
    periods = sum(p.periods for p in easy_plan.pushes)
    assert len(video) >= periods * easy_plan.problem.planner.dt * 10
    assert not list(tmp_path.glob(".*tmp*"))


def test_bad_frame_size_is_refused(easy_plan):
    from pushplan import PushplanError

    with pytest.raises(PushplanError, match="frame size"):
        render_plan(easy_plan, frames=None, width=4, height=4)
