"""Render a plan: its replay as a video and key frames, with a translucent goal phantom.

MuJoCo's offscreen renderer needs an OpenGL context. On Linux without a display, and
unless the user chose a back end with `MUJOCO_GL`, the renderer here uses EGL (Mesa
renders on the CPU): MuJoCo reads `MUJOCO_GL` when it is imported, long before a
render is asked for, so the choice is made on the renderer's context class instead of
in the environment of the whole process.
"""

from __future__ import annotations

import dataclasses
import functools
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
LINE_RGBA = (1.0, 0.45, 0.0, 1.0)
"""A key frame's push line, from the finger's start to where it stopped: orange ..."""
CONTACT_RGBA = (0.0, 0.85, 0.95, 1.0)
"""... with a cyan ball where the finger first touched the object."""


@dataclass(frozen=True)
class CameraConfig:
    """A fixed camera; the default frames the default workspace (0.5 x 0.6 m) and the arm's base beside it."""

    azimuth: float = 135.0
    """[deg] about the vertical."""
    elevation: float = -45.0
    """[deg]; negative looks down."""
    distance: float = 0.95
    """From the point looked at [m]."""
    lookat: tuple[float, float, float] = (-0.1, 0.0, 0.05)
    """The point looked at [m]."""


@dataclass(frozen=True)
class PushMark:
    """What a key frame shows of push `number` (of `total`)."""

    number: int
    total: int
    start: np.ndarray
    """Where the finger starts the push [m] ..."""
    end: np.ndarray
    """... where it stopped (the push is interrupted when rho rises) ..."""
    line_end: np.ndarray
    """... and where its line would have ended."""
    contact: np.ndarray | None
    """The finger's centre in the first control period it touched the object (None: not yet)."""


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
        self.mark: PushMark | None = None
        """The push drawn into the next frames (None: none)."""

    def _phantom_geoms(self, pose: np.ndarray) -> list[tuple]:
        mujoco, rot = self._mujoco, quat_to_mat(pose[3:])
        if self.world.shape.visual is not None:  # a mesh object: its visual mesh (data id 2 x mesh id)
            model = self.world.model
            mesh = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MESH, "visual")
            geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "visual")
            # MuJoCo keeps a mesh in its own principal frame, the geom placed where the file had it.
            at = rot @ quat_to_mat(model.geom_quat[geom])
            return [
                (mujoco.mjtGeom.mjGEOM_MESH, np.ones(3), rot @ model.geom_pos[geom] + pose[:3], at.flatten(), 2 * mesh)
            ]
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
        self._renderer.update_scene(self.world.data, self._camera)
        self._hide_parked()
        for kind, size, pos, mat, *data in self._phantom:
            geom = self._add(kind, size, pos, mat, PHANTOM_RGBA)
            if data and geom is not None:
                geom.dataid = data[0]
        if self.mark is None:
            return self._renderer.render().copy()
        self._draw_mark(self.mark)
        return caption(self._renderer.render(), f"push {self.mark.number} of {self.mark.total}")

    def _add(self, kind, size, pos, mat, rgba, label: str = "") -> object | None:
        """Add one decoration to the scene about to be drawn; the geom, or None when the scene is full."""
        scene = self._renderer.scene
        if scene.ngeom >= scene.maxgeom:
            return None
        geom = scene.geoms[scene.ngeom]
        self._mujoco.mjv_initGeom(
            geom, kind, np.asarray(size, float), np.asarray(pos, float), mat, np.array(rgba, np.float32)
        )
        geom.label = label
        scene.ngeom += 1
        return geom

    def _hide_parked(self) -> None:
        """Leave out what the robot has waiting out of the picture (the parked finger: its shadow would show)."""
        hidden = self.world.driver.out_of_sight()
        if not hidden:
            return
        mujoco, model = self._mujoco, self.world.model
        scene = self._renderer.scene
        for i in range(scene.ngeom):
            geom = scene.geoms[i]
            if geom.objtype != mujoco.mjtObj.mjOBJ_GEOM or geom.objid < 0:
                continue
            if model.geom_bodyid[geom.objid] in hidden:
                geom.rgba[3] = 0.0
                geom.size[:] = 0.0
                geom.pos[2] = -100.0

    def _draw_mark(self, mark: PushMark) -> None:
        """Push `mark`: its whole line thin, the part the finger ran as an arrow, the first contact as a ball."""
        mujoco = self._mujoco
        sphere, eye = mujoco.mjtGeom.mjGEOM_SPHERE, np.eye(3).flatten()
        self._add(sphere, [0.005, 0, 0], mark.start, eye, LINE_RGBA)
        for kind, width, end, rgba in (
            (mujoco.mjtGeom.mjGEOM_CAPSULE, 0.002, mark.line_end, (*LINE_RGBA[:3], 0.45)),
            (mujoco.mjtGeom.mjGEOM_ARROW, 0.005, mark.end, LINE_RGBA),
        ):
            geom = self._add(kind, [0, 0, 0], mark.start, eye, rgba)
            if geom is not None and np.linalg.norm(end - mark.start) > 1e-6:
                mujoco.mjv_connector(geom, kind, width, mark.start, end)
        if mark.contact is not None:
            self._add(sphere, [0.007, 0, 0], mark.contact, eye, CONTACT_RGBA)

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
    progress: Callable[[int, int, int], None] | None = None,
) -> list[Path]:
    """Replay `plan` on a fresh World, writing a video and/or PNG key frames; the files written.

    Key frames: `00_start.png`, then `NN_push.png` with the object where push NN left it and that
    push drawn (`PushMark`), and `sheet.png`, all of them on one page. The video shows the replay in
    real time at `fps` frames a second, each push drawn while it runs. `progress(done, total, push)`
    is told after every control period (`done` of `total`) of push number `push`.
    """
    import imageio.v3 as iio

    if fps < 1 or fps > 240:
        raise PushplanError(f"fps must be between 1 and 240, got {fps}")
    cfg = plan.problem.planner
    world = World(plan.problem.scene)
    renderer = Renderer(world, plan.goal_pose, width, height, camera or CameraConfig())
    written: list[Path] = []
    images: list[np.ndarray] = []
    writer = None
    total, done = sum(p.periods for p in plan.pushes), 0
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
                image = renderer.render()
                images.append(image if renderer.mark is not None else caption(image, "start (goal: green)"))
                iio.imwrite(path, images[-1])
                written.append(path)

        key_frame("00_start")
        for i, planned in enumerate(plan.pushes, start=1):
            push, step = planned.push, planned.push.speed * cfg.dt
            unit = (push.end - push.start) / push.length

            def along(distance: float, push=push, unit=unit) -> np.ndarray:
                return push.start + min(distance, push.length) * unit

            renderer.mark = PushMark(i, len(plan.pushes), push.start, along(planned.periods * step), push.end, None)
            # push_ops.execute, a control period at a time, to see where the finger first touches.
            if push_ops.begin(world, push):
                for period in range(planned.periods):
                    push_ops.advance(world, push, period, cfg.dt)
                    if renderer.mark.contact is None and world.tip_touches_object():
                        renderer.mark = dataclasses.replace(renderer.mark, contact=along((period + 1) * step))
                    done += 1
                    if progress is not None:
                        progress(done, total, i)
                push_ops.finish(world, push, planned.periods, cfg.settle_time)
            else:
                world.driver.park()  # as push_ops.execute does: never leave the finger inside the object
            key_frame(f"{i:02d}_push")
        renderer.mark = None
        if frames is not None:
            path = frames / "sheet.png"
            iio.imwrite(path, contact_sheet(images))
            written.append(path)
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


def render_faces(world: World, folder: Path, width: int = 480, height: int = 360) -> list[Path]:
    """A picture of the object resting on each of its stable faces, `face_<index>.png` in `folder`."""
    import imageio.v3 as iio

    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise PushplanError(f"cannot write pictures there: {err}") from None
    camera = CameraConfig(distance=max(0.25, 4 * world.shape.radius), lookat=(0.0, 0.0, world.shape.radius / 2))
    renderer = Renderer(world, None, width, height, camera)
    written = []
    try:
        names = [f.name for f in world.shape.faces]
        for name, (z, quat) in world.rest.items():
            world.place_object(np.concatenate([[0.0, 0.0, z], quat]))
            index = names.index(name)
            path = folder / f"face_{index}.png"
            iio.imwrite(path, caption(renderer.render(), f"face {index} ({name})"))
            written.append(path)
    finally:
        renderer.close()
    return written


def caption(image: np.ndarray, text: str) -> np.ndarray:
    """`image` `(h, w, 3)` with `text` written in its top left corner, white on a dark box."""
    from PIL import Image, ImageDraw

    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture, "RGBA")
    font = _font(max(10, image.shape[0] // 18))
    margin = max(3, image.shape[0] // 80)
    left, top, right, bottom = draw.textbbox((2 * margin, 2 * margin), text, font=font)
    draw.rectangle((left - margin, top - margin, right + margin, bottom + margin), fill=(0, 0, 0, 150))
    draw.text((2 * margin, 2 * margin), text, font=font, fill=(255, 255, 255, 255))
    return np.asarray(picture)


@functools.cache
def _font(size: int):
    """PIL's own font (no font file to find) at `size` pixels, loaded once."""
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def contact_sheet(images: list[np.ndarray], columns: int = 6, gap: int = 4) -> np.ndarray:
    """Equal-sized frames `(h, w, 3)` side by side, `columns` a row, on white, in reading order."""
    h, w, _ = images[0].shape
    columns = min(columns, len(images))
    rows = -(-len(images) // columns)
    sheet = np.full((rows * (h + gap) - gap, columns * (w + gap) - gap, 3), 255, np.uint8)
    for k, image in enumerate(images):
        r, c = divmod(k, columns)
        sheet[r * (h + gap) : r * (h + gap) + h, c * (w + gap) : c * (w + gap) + w] = image
    return sheet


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
