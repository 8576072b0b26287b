"""Render a plan: its replay as a video and key frames, with a translucent goal phantom.

MuJoCo's offscreen renderer needs an OpenGL context. On Linux without a display, and
unless the user chose a back end with `MUJOCO_GL`, the renderer here uses EGL (Mesa
renders on the CPU): MuJoCo reads `MUJOCO_GL` when it is imported, long before a
render is asked for, so the choice is made on the renderer's context class instead of
in the environment of the whole process.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pushplan import pushes as push_ops
from pushplan.errors import PushplanError
from pushplan.plan import Plan
from pushplan.poses import quat_to_mat
from pushplan.world import World

PHANTOM_RGBA = (0.15, 0.85, 0.30, 0.35)
"""The goal phantom: translucent green, as the paper's wire-frame goal."""


@dataclass(frozen=True)
class CameraConfig:
    """A fixed camera aimed at the workspace."""

    azimuth: float = 135.0
    """[deg] about the vertical."""
    elevation: float = -30.0
    """[deg]; negative looks down."""
    distance: float = 1.25
    """From the point looked at [m]."""
    lookat: tuple[float, float, float] = (-0.08, 0.0, 0.12)
    """The point looked at [m]."""


class Renderer:
    """Draws a World's current state, with the goal phantom (unless `goal_pose` is None), at a fixed camera."""

    def __init__(
        self, world: World, goal_pose: np.ndarray | None, width: int, height: int, camera: CameraConfig
    ) -> None:
        import mujoco

        _use_egl_without_display()

        if (
            width < 16
            or height < 16
            or width > world.model.vis.global_.offwidth
            or height > world.model.vis.global_.offheight
        ):
            raise PushplanError(
                f"frame size must be between 16x16 and {world.model.vis.global_.offwidth}x"
                f"{world.model.vis.global_.offheight}, got {width}x{height}"
            )
        self._mujoco = mujoco
        self.world = world
        try:
            self._renderer = mujoco.Renderer(world.model, height, width)
        except Exception as err:  # the GL back end's own error types vary
            raise PushplanError(
                f"cannot render offscreen ({err}); install Mesa's EGL (libegl-mesa0) or set MUJOCO_GL"
            ) from None
        self._camera = mujoco.MjvCamera()
        self._camera.azimuth, self._camera.elevation = camera.azimuth, camera.elevation
        self._camera.distance, self._camera.lookat[:] = camera.distance, camera.lookat
        self._phantom = [] if goal_pose is None else self._phantom_geoms(goal_pose)

    def _phantom_geoms(self, pose: np.ndarray) -> list[tuple]:
        mujoco, rot = self._mujoco, quat_to_mat(pose[3:])
        geoms = []
        for geom in self.world.shape.geoms:
            kind = mujoco.mjtGeom.mjGEOM_BOX if geom.type == "box" else mujoco.mjtGeom.mjGEOM_CYLINDER
            size = np.array(list(geom.size) + [0.0] * (3 - len(geom.size)))
            if geom.type == "cylinder":
                size = np.array([geom.size[0], geom.size[0], geom.size[1]])
            geoms.append((kind, size, rot @ np.array(geom.pos) + pose[:3], rot.flatten()))
        return geoms

    def render(self) -> np.ndarray:
        """The current frame, `(height, width, 3)` uint8."""
        mujoco = self._mujoco
        self._renderer.update_scene(self.world.data, self._camera)
        scene = self._renderer.scene
        for kind, size, pos, mat in self._phantom:
            if scene.ngeom >= scene.maxgeom:
                break
            mujoco.mjv_initGeom(scene.geoms[scene.ngeom], kind, size, pos, mat, np.array(PHANTOM_RGBA, np.float32))
            scene.ngeom += 1
        return self._renderer.render().copy()

    def close(self) -> None:
        self._renderer.close()


def render_plan(
    plan: Plan,
    video: Path | None = None,
    frames: Path | None = None,
    width: int = 640,
    height: int = 480,
    fps: int = 30,
    camera: CameraConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[Path]:
    """Replay `plan` on a fresh World, writing a video and/or PNG key frames; the files written.

    Key frames: the start, the settled object after every push, and the final pose. The
    video shows the replay in real time at `fps` frames a second. `progress(done, total)`
    is told after every push.
    """
    import imageio.v3 as iio

    if fps < 1 or fps > 240:
        raise PushplanError(f"fps must be between 1 and 240, got {fps}")
    cfg = plan.problem.planner
    world = World(plan.problem.scene)
    renderer = Renderer(world, plan.goal_pose, width, height, camera or CameraConfig())
    written: list[Path] = []
    writer = None
    try:
        try:
            for folder in [frames, video.parent if video is not None else None]:
                if folder is not None:
                    folder.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise PushplanError(f"cannot write frames or video there: {err}") from None
        if video is not None:
            tmp = video.with_name(f".{video.stem}.tmp{video.suffix}")
            # A frame every k physics steps, played at 1 / (k timestep) frames a second: real time.
            world.observe_every = max(1, round(1.0 / (fps * world.model.opt.timestep)))
            writer = _video_writer(tmp, 1.0 / (world.observe_every * world.model.opt.timestep))
            world.observer = lambda w: writer.append_data(renderer.render())
        world.place_at_rest(plan.problem.start, cfg.settle_time)

        def key_frame(name: str) -> None:
            if frames is not None:
                path = frames / f"{name}.png"
                iio.imwrite(path, renderer.render())
                written.append(path)

        key_frame("00_start")
        for i, planned in enumerate(plan.pushes, start=1):
            push_ops.execute(world, planned.push, planned.periods, cfg.dt, cfg.settle_time)
            key_frame(f"{i:02d}_push")
            if progress is not None:
                progress(i, len(plan.pushes))
        key_frame(f"{len(plan.pushes) + 1:02d}_final")
        if writer is not None:
            writer.close()
            writer = None
            tmp.replace(video)
            written.append(video)
    finally:
        if writer is not None:
            writer.close()
            tmp.unlink(missing_ok=True)
        renderer.close()
    return written


def _use_egl_without_display() -> None:
    if os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY") or not sys.platform.startswith("linux"):
        return
    from mujoco.egl import GLContext
    from mujoco.rendering.classic import gl_context

    gl_context.GLContext = GLContext


def _video_writer(path: Path, fps: float):
    import imageio.v2 as imageio

    try:
        return imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=8)
    except Exception as err:  # imageio-ffmpeg's errors vary
        raise PushplanError(f"cannot write video {path}: {err}") from None
