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

from pushplan.actions import pushes as push_ops
from pushplan.errors import PushplanError
from pushplan.geometry.poses import quat_to_mat
from pushplan.result.plan import Plan
from pushplan.sim.build import GEOM_TYPES
from pushplan.sim.world import World

PHANTOM_RGBA = (0.15, 0.85, 0.30, 0.35)
"""The goal phantom: translucent green, as the paper's wire-frame goal."""
LINE_RGBA = (1.0, 0.45, 0.0, 1.0)
"""A key frame's push line, from the finger's start to where it stopped: orange ..."""
CONTACT_RGBA = (0.0, 0.85, 0.95, 1.0)
"""... with a cyan ball where the finger first touched the object."""
AXIS_RGBA = ((0.9, 0.1, 0.1, 1.0), (0.1, 0.75, 0.1, 1.0), (0.15, 0.3, 0.95, 1.0))
"""The object's x, y and z axes in a face's picture (`render_faces`)."""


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


MIN_DISTANCE = 0.4
"""A fitted camera stands at least this far from what it looks at [m]: a small slide still shows the table round it."""
FIT_MARGIN = 1.08
"""A fitted camera (`fitted_camera`) leaves this much room around what it frames."""
ARROW_WIDTH = 0.008
"""A push's arrow head is this wide at the default camera's distance [m], its shaft half as thick, both thicker as
the camera is further: the shaft about 5 pixels at 640 x 480 however far the camera frames."""


def fitted_camera(points: np.ndarray, fovy_deg: float, aspect: float, like: CameraConfig) -> CameraConfig:
    """`like`'s view direction (azimuth, elevation), its look-at point and distance (at least MIN_DISTANCE) chosen so
    that every one of `points` `(n, 3)` [m] is in the picture, with FIT_MARGIN to spare; `aspect`: width / height."""
    az, el = np.radians(like.azimuth), np.radians(like.elevation)
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])  # MuJoCo's free camera
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_y = np.tan(np.radians(fovy_deg) / 2) / FIT_MARGIN
    tan_x = tan_y * aspect
    # Centre the view on the points' spread across it, then back off until the widest of them fits.
    x, y = points @ right, points @ up
    centre = right * (x.max() + x.min()) / 2 + up * (y.max() + y.min()) / 2
    depth = points @ forward
    centre = centre + forward * (depth.max() + depth.min()) / 2
    rel = points - centre
    x, y, z = rel @ right, rel @ up, rel @ forward
    distance = float(np.max(np.maximum(np.abs(x) / tan_x, np.abs(y) / tan_y) - z))
    return dataclasses.replace(like, distance=max(distance, MIN_DISTANCE), lookat=tuple(float(v) for v in centre))


def scene_points(world: World) -> np.ndarray:
    """`(n, 3)` points that a picture of `world` as it is now must show: the corners of the boxes round every
    geom in sight (the object, the robot's links, obstacles; not the table, nor what the robot keeps out of sight)."""
    import mujoco

    model, data = world.model, world.data
    mujoco.mj_forward(model, data)
    hidden, table = set(world.driver.out_of_sight()), model.geom("table").id
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    points = []
    for g in range(model.ngeom):
        if g == table or model.geom_bodyid[g] in hidden or model.geom_rgba[g][3] == 0 or model.geom_bodyid[g] == 0:
            continue
        points.append(data.geom_xpos[g] + corners * model.geom_rbound[g])
    return np.concatenate(points)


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
        self._arrow = ARROW_WIDTH * camera.distance / CameraConfig.distance
        self._phantom = [] if goal_pose is None else self._phantom_geoms(goal_pose)
        self.mark: PushMark | None = None
        """The push drawn into the next frames (None: none)."""
        self.axes: float = 0.0
        """Draw the object's own x, y and z axes (red, green, blue arrows beside it) this long [m]; 0: not drawn.
        They show which way an object lies where its colours alone cannot (`render_faces`)."""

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
            kind = GEOM_TYPES[geom.type]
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
        if self.axes:
            self._draw_axes()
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

    def _draw_axes(self) -> None:
        """The object's body axes, x red, y green, z blue, turned as the object is, beside it (to the camera's right,
        where the object hides none of them)."""
        mujoco, data = self._mujoco, self.world.data
        body = self.world.model.body("object").id
        az = np.radians(self._camera.azimuth)
        right = np.array([np.sin(az), -np.cos(az), 0.0])
        origin = data.xipos[body] * [1, 1, 0] + right * 1.6 * self.axes + [0, 0, self.axes]
        rot = data.xmat[body].reshape(3, 3)
        for axis, rgba in enumerate(AXIS_RGBA):
            geom = self._add(mujoco.mjtGeom.mjGEOM_ARROW, [0, 0, 0], origin, np.eye(3).flatten(), rgba)
            if geom is not None:
                tip = origin + rot[:, axis] * self.axes
                mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, self.axes / 25, origin, tip)

    def _draw_mark(self, mark: PushMark) -> None:
        """Push `mark`: its whole line thin, the part the finger ran as an arrow (a shaft and a head at where it
        stopped), the first contact as a ball; all as thick in pixels however far the camera is."""
        mujoco = self._mujoco
        sphere, eye, width = mujoco.mjtGeom.mjGEOM_SPHERE, np.eye(3).flatten(), self._arrow
        self._add(sphere, [0.6 * width, 0, 0], mark.start, eye, LINE_RGBA)
        ran = mark.end - mark.start
        head = mark.end - ran * min(1.0, 4 * width / max(float(np.linalg.norm(ran)), 1e-9))
        for kind, thick, start, end, rgba in (
            (mujoco.mjtGeom.mjGEOM_CAPSULE, width / 4, mark.start, mark.line_end, (*LINE_RGBA[:3], 0.45)),
            (mujoco.mjtGeom.mjGEOM_CAPSULE, width / 2, mark.start, head, LINE_RGBA),
            (mujoco.mjtGeom.mjGEOM_ARROW, width, head, mark.end, LINE_RGBA),
        ):
            geom = self._add(kind, [0, 0, 0], start, eye, rgba)
            if geom is not None and np.linalg.norm(end - start) > 1e-6:
                mujoco.mjv_connector(geom, kind, thick, start, end)
        if mark.contact is not None:
            self._add(sphere, [0.8 * width, 0, 0], mark.contact, eye, CONTACT_RGBA)

    def close(self) -> None:
        self._renderer.close()


def plan_camera(plan: Plan, width: int, height: int, like: CameraConfig | None = None) -> CameraConfig:
    """The camera that frames all of `plan`'s replay: the goal and everything in sight (the object, the arm's links,
    the finger while it pushes, obstacles) at the start, every quarter of a simulated second and after every push,
    from `like`'s direction (default: `CameraConfig`'s), no nearer than MIN_DISTANCE. A replay of its own, on a
    fresh World."""
    like = like or CameraConfig()
    cfg = plan.problem.planner
    world = World(plan.problem.scene)
    seen = [world.shape.hull @ quat_to_mat(plan.goal_pose[3:]).T + plan.goal_pose[:3]]
    world.observe_every = max(1, round(0.25 / world.model.opt.timestep))
    world.observer = lambda w: seen.append(scene_points(w))
    world.place_at_rest(plan.problem.start, cfg.settle_time)
    seen.append(scene_points(world))
    for planned in plan.pushes:
        push_ops.execute(world, planned.push, planned.periods, cfg.dt, cfg.settle_time)
        seen.append(scene_points(world))
    fovy = float(world.model.vis.global_.fovy)
    return fitted_camera(np.concatenate(seen), fovy, width / height, like)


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
    """Replay `plan` on a fresh World, writing a video and/or PNG key frames; the files written. Without a `camera`,
    one that frames the whole replay (`plan_camera`).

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
    renderer = Renderer(world, plan.goal_pose, width, height, camera or plan_camera(plan, width, height))
    written: list[Path] = []
    images: list[np.ndarray] = []
    writer = None
    try:
        _make_folders(frames, video)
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
        total, done = sum(p.periods for p in plan.pushes), 0
        for i in range(1, len(plan.pushes) + 1):

            def tick(i: int = i) -> None:
                nonlocal done
                done += 1
                if progress is not None:
                    progress(done, total, i)

            _replay_push(world, renderer, plan, i, tick)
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


def _make_folders(frames: Path | None, video: Path | None) -> None:
    """The folder of the key frames and the video's, or PushplanError saying why one cannot be made."""
    try:
        for folder in [frames, video.parent if video is not None else None]:
            if folder is not None:
                folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise PushplanError(f"cannot write frames or video there: {err}") from None


def _replay_push(world: World, renderer: Renderer, plan: Plan, i: int, tick: Callable[[], None]) -> None:
    """Run push number `i` (1-based) of `plan` on `world` as `push_ops.execute` does, a control period at a time
    (`tick()` after each), drawn by `renderer` with where the finger first touched the object."""
    cfg, planned = plan.problem.planner, plan.pushes[i - 1]
    push, step = planned.push, planned.push.speed * cfg.dt
    unit = (push.end - push.start) / push.length

    def along(distance: float) -> np.ndarray:
        return push.start + min(distance, push.length) * unit

    renderer.mark = PushMark(i, len(plan.pushes), push.start, along(planned.periods * step), push.end, None)
    if push_ops.begin(world, push):
        for period in range(planned.periods):
            push_ops.advance(world, push, period, cfg.dt)
            if renderer.mark.contact is None and world.tip_touches_object():
                renderer.mark = dataclasses.replace(renderer.mark, contact=along((period + 1) * step))
            tick()
        push_ops.finish(world, push, planned.periods, cfg.settle_time)
    else:
        world.driver.park()  # as push_ops.execute does: never leave the finger inside the object


def render_faces(world: World, folder: Path, width: int = 480, height: int = 360) -> list[Path]:
    """A picture of the object resting on each of its stable faces, `face_<index>.png` in `folder`."""
    import imageio.v3 as iio

    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise PushplanError(f"cannot write pictures there: {err}") from None
    camera = CameraConfig(distance=max(0.25, 4 * world.shape.radius), lookat=(0.0, 0.0, world.shape.radius / 2))
    renderer = Renderer(world, None, width, height, camera)
    renderer.axes = 0.7 * world.shape.radius
    written = []
    try:
        faces = world.shape.faces
        for name, (z, quat) in world.rest.items():
            world.place_object(np.concatenate([[0.0, 0.0, z], quat]))
            index = [f.name for f in faces].index(name)
            down = ", ".join(f"{v:.2f}" for v in faces[index].normal)
            path = folder / f"face_{index}.png"
            image = caption(renderer.render(), f"face {index} ({name}): down [{down}]")
            iio.imwrite(path, caption(image, "axes: x red, y green, z blue", bottom=True))
            written.append(path)
    finally:
        renderer.close()
    return written


def caption(image: np.ndarray, text: str, bottom: bool = False) -> np.ndarray:
    """`image` `(h, w, 3)` with `text` written in its top (or bottom) left corner, white on a dark box."""
    from PIL import Image, ImageDraw

    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture, "RGBA")
    font = _font(max(10, image.shape[0] // 18))
    margin = max(3, image.shape[0] // 80)
    at = (2 * margin, 2 * margin)
    if bottom:
        at = (2 * margin, image.shape[0] - 2 * margin - (draw.textbbox((0, 0), text, font=font)[3]))
    left, top, right, low = draw.textbbox(at, text, font=font)
    draw.rectangle((left - margin, top - margin, right + margin, low + margin), fill=(0, 0, 0, 150))
    draw.text(at, text, font=font, fill=(255, 255, 255, 255))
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
