"""The viewer's page: a plan with its timeline, push lines and tree (`PlanPage`), or planning live (`LivePage`)."""

from __future__ import annotations

import contextlib
import io
import math
import threading
import time

import numpy as np
import viser

from pushplan.config.problem import Problem
from pushplan.geometry.poses import Pose, rho, rotation_error_deg, translation_error
from pushplan.planning.base import Progress
from pushplan.render.frames import CameraConfig, fitted_camera, scene_points
from pushplan.result.plan import Plan
from pushplan.sim.world import World
from pushplan.viewer.scene import OBJECT_BODY, Recording, SceneNodes, add_phantom, body_poses, record

TREE_LIFT = 0.2
"""The tree is drawn this far above its nodes' object positions [m], clear of the objects."""
NODE_SIZE = 0.012
"""[m]"""
EDGE_RGB = (150, 150, 150)
PATH_RGB = (220, 30, 30)
"""The solution path's edges."""
PUSH_RGB = (255, 140, 0)
"""The current push's line; the others are grey."""
CONTACT_RGB = (150, 0, 0)
"""Where the current push meets the object."""
CAMERA_ZOOM = 0.6
"""The page's first camera stands this fraction of the videos' camera distance from the point it looks at."""
SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")
LIVE_PERIOD = 0.25
"""The live page is redrawn at most this often [s], away from the planner's thread."""


def start_server(host: str, port: int) -> viser.ViserServer:
    """A viser server on `host`:`port` (0: any free port; a busy one: the next free one), looking at the workspace."""
    with contextlib.redirect_stdout(io.StringIO()):  # viser's own banner: the caller prints the URL
        server = viser.ViserServer(host=host, port=port, label="pushplan", verbose=False)
    server.scene.set_up_direction("+z")
    # Plain lights, no shadows, no environment map: the page draws quickly even where WebGL runs on the CPU.
    server.scene.configure_environment_map(None)
    server.scene.configure_default_lights(enabled=True, cast_shadow=False)
    server.scene.add_light_hemisphere("/sky", sky_color=(255, 255, 255), ground_color=(120, 110, 100), intensity=1.5)
    camera = CameraConfig()  # the rendered videos' camera, a little closer
    az, el = math.radians(camera.azimuth), math.radians(camera.elevation)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    server.initial_camera.position = np.array(camera.lookat) - CAMERA_ZOOM * camera.distance * forward
    server.initial_camera.look_at = camera.lookat
    server.initial_camera.up = (0.0, 0.0, 1.0)
    # Docked to the right, the panel is clear of the notices viser shows at the top left (software WebGL ...).
    server.gui.main_panel.dock_right()
    return server


PAGE_ASPECT = 4 / 3
"""The page's first camera frames what it must for a browser window this wide for its height (or wider)."""


def frame_camera(server: viser.ViserServer, world: World, points: np.ndarray) -> None:
    """Point the page's first camera, from the videos' direction, so that it frames the workspace, everything in
    sight in `world` (the object, the arm, obstacles) and `points` `(n, 3)` (the tree's nodes) [m]."""
    x0, x1, y0, y1 = world.scene.workspace
    corners = np.array([[x0, y0, 0.0], [x0, y1, 0.0], [x1, y0, 0.0], [x1, y1, 0.0]])
    seen = np.concatenate([corners, scene_points(world), np.asarray(points, float).reshape(-1, 3)])
    fovy = math.degrees(server.initial_camera.fov)
    camera = fitted_camera(seen, fovy, PAGE_ASPECT, CameraConfig())
    az, el = math.radians(camera.azimuth), math.radians(camera.elevation)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    server.initial_camera.position = np.array(camera.lookat) - camera.distance * forward
    server.initial_camera.look_at = camera.lookat


def stop_server(server: viser.ViserServer) -> None:
    with contextlib.redirect_stdout(io.StringIO()):  # viser says it stopped
        server.stop()


def url(server: viser.ViserServer) -> str:
    return f"http://{server.get_host()}:{server.get_port()}"


def rho_colours(values: np.ndarray) -> np.ndarray:
    """Viridis colours `(n, 3)` uint8 for rho values: yellow near the goal, purple far from it."""
    from matplotlib import colormaps

    top = float(values.max()) if len(values) and values.max() > 0 else 1.0
    return (255 * colormaps["viridis"](1.0 - values / top)[:, :3]).astype(np.uint8)


def draw_tree(
    server: viser.ViserServer,
    poses: np.ndarray,
    parents: list[int],
    goal: Pose,
    diameter: float,
    path=(),
    symmetry: str = "none",
):
    """The tree's nodes (coloured by rho to the goal, up to the goal's `symmetry`) and edges above the table, the
    edges of `path` emphasised; the nodes' handle."""
    points = poses[:, :3] + np.array([0.0, 0.0, TREE_LIFT])
    colours = rho_colours(rho(poses, goal, diameter, symmetry))
    nodes = server.scene.add_point_cloud(
        "/tree/nodes", points, colours, point_size=NODE_SIZE, point_shape="circle", precision="float32"
    )
    children = [i for i, p in enumerate(parents) if p >= 0]
    if children:
        segments = np.stack([points[[parents[i] for i in children]], points[children]], axis=1)
        server.scene.add_line_segments("/tree/edges", segments, EDGE_RGB, thickness=0.002)
    if len(path) > 1:
        along = np.stack([points[list(path[:-1])], points[list(path[1:])]], axis=1)
        server.scene.add_line_segments("/tree/path", along, PATH_RGB, thickness=0.005)
    return nodes


def screenshot_button(server: viser.ViserServer) -> None:
    """A button that renders the client's view and sends it to the browser as a PNG download."""
    button = server.gui.add_button("screenshot", icon=viser.Icon.CAMERA, hint="Download the view as a PNG")

    @button.on_click
    def _(event: viser.GuiEvent) -> None:
        import imageio.v3 as iio

        client = event.client
        if client is None:
            return
        height, width = client.camera.image_height or 720, client.camera.image_width or 1280
        image = client.get_render(height=height, width=width, transport_format="png", timeout=30.0)
        buffer = io.BytesIO()
        iio.imwrite(buffer, image, extension=".png")
        client.send_file_download("pushplan-view.png", buffer.getvalue(), save_immediately=True)


class PlanPage:
    """A plan on the page: the replayed scene, a timeline over its pushes, the current push, the tree."""

    def __init__(self, server: viser.ViserServer, plan: Plan, world: World, recording: Recording) -> None:
        self.server, self.plan, self.rec = server, plan, recording
        self.diameter = plan.problem.scene.diameter
        self.n = len(plan.pushes)
        self.scene = SceneNodes(server, world.model, recording.frames[0])
        add_phantom(server, world.model, plan.goal_pose)
        self._draw_tree()
        tree = np.asarray(plan.tree.poses, dtype=float).reshape(-1, 7)[:, :3] + [0.0, 0.0, TREE_LIFT]
        frame_camera(server, world, np.concatenate([tree, [plan.start_pose[:3], plan.goal_pose[:3]]]))
        self._lock = threading.RLock()
        self._playing = threading.Event()
        self._closed = threading.Event()
        self.push, self.after, self.frame = 0, False, 0  # no push shown yet
        self._summary()
        if self.n == 0:
            server.gui.add_markdown("The plan has no pushes: the object starts within the goal tolerance.")
            return
        lines = np.array([[p.push.start, p.push.end] for p in plan.pushes])
        self.all_pushes = server.scene.add_line_segments("/pushes/all", lines, (110, 110, 110), thickness=0.002)

        with server.gui.add_folder("timeline"):
            # A slider needs two ends: a plan of one push gets one that stays put.
            self.slider = server.gui.add_slider(
                "push", min=1, max=max(self.n, 2), step=1, initial_value=1, disabled=self.n < 2
            )
            self.after_box = server.gui.add_checkbox("after the push", False)
            self.steps = server.gui.add_button_group("step", ("first", "prev", "next", "last"))
            self.play_button = server.gui.add_button("play", icon=viser.Icon.PLAYER_PLAY)
            self.speed = server.gui.add_dropdown("speed", SPEEDS, initial_value="1x")
            self.panel = server.gui.add_markdown("")
        with server.gui.add_folder("show"):
            self.tree_box = server.gui.add_checkbox("tree", True)
            self.pushes_box = server.gui.add_checkbox("all pushes", True)
            screenshot_button(server)

        self.slider.on_update(self._slid)
        self.after_box.on_update(self._slid)
        self.steps.on_click(lambda e: self.step(e.target.value))
        self.play_button.on_click(lambda _: self.toggle_play())
        self.tree_box.on_update(lambda _: setattr(self.tree, "visible", self.tree_box.value))
        self.pushes_box.on_update(lambda _: setattr(self.all_pushes, "visible", self.pushes_box.value))
        self.show_push(1, False)
        self._thread = threading.Thread(target=self._run, name="pushplan-view-player", daemon=True)
        self._thread.start()

    # --- the timeline ------------------------------------------------------------------------
    def step(self, which: str) -> None:
        """first / prev / next / last push, as the step buttons do."""
        with self._lock:  # clicks are handled on several threads: one step at a time
            if which == "first":
                self.show_push(1, False)
            elif which == "last":
                self.show_push(self.n, True)
            else:
                self.show_push(min(max(self.push + (1 if which == "next" else -1), 1), self.n), self.after)

    def _slid(self, event: viser.GuiEvent) -> None:
        if event.client is not None:  # moved by a user, not by the page itself
            self.show_push(min(int(self.slider.value), self.n), self.after_box.value)

    def show_push(self, push: int, after: bool) -> None:
        """The scene at rest before (or after) push `push` (1-based), that push highlighted."""
        with self._lock:
            self.pause()
            self.after = bool(after)
            self._show_frame(self.rec.keys[push] if after else self.rec.keys[push - 1], push)
            self.after_box.value = self.after

    def toggle_play(self) -> None:
        """Play from the frame shown (from the start, when that is the end), or pause."""
        with self._lock:
            if self._playing.is_set():
                self.pause()
                return
            self._from = 0 if self.frame >= self.rec.keys[-1] else self.frame
            self._clock = time.perf_counter()
            self.play_button.label, self.play_button.icon = "pause", viser.Icon.PLAYER_PAUSE
            self._playing.set()

    def pause(self) -> None:
        with self._lock:
            if self._playing.is_set():
                self._playing.clear()
                self.play_button.label, self.play_button.icon = "play", viser.Icon.PLAYER_PLAY

    def close(self) -> None:
        self._playing.clear()
        self._closed.set()

    def _run(self) -> None:
        """Playback: the recorded frames in simulated time (times the speed), while playing."""
        last = self.rec.keys[-1]
        while not self._closed.is_set():
            if not self._playing.wait(timeout=0.5):
                continue
            with self._lock:
                if not self._playing.is_set():  # paused while this thread waited for the lock
                    continue
                speed = float(self.speed.value.rstrip("x"))
                frame = min(self._from + int((time.perf_counter() - self._clock) * self.rec.fps * speed), last)
                self._show_frame(frame, max(1, self.rec.push_at(frame)))
                if frame >= last:
                    self.after = True
                    self.after_box.value = True
                    self.pause()
            time.sleep(0.5 / self.rec.fps)

    def _show_frame(self, frame: int, push: int) -> None:
        self.frame = frame
        with self.server.atomic():
            self.scene.show(self.rec.frames[frame], self.rec.moving)
            if push != self.push:
                self.push = push
                self.slider.value = push
                self._draw_push(push)

    def _draw_push(self, push: int) -> None:
        planned, scene = self.plan.pushes[push - 1], self.server.scene
        start, end = planned.push.start, planned.push.end
        scene.add_line_segments("/pushes/current/line", np.array([[start, end]]), PUSH_RGB, thickness=0.006)
        scene.add_icosphere("/pushes/current/start", radius=0.008, color=PUSH_RGB, position=start)
        scene.add_icosphere("/pushes/current/end", radius=0.005, color=(90, 60, 0), position=end)
        contact = self.rec.contacts[push - 1]
        scene.add_icosphere(
            "/pushes/current/contact",
            radius=0.007,
            color=CONTACT_RGB,
            position=contact if contact is not None else start,
            visible=contact is not None,
        )
        goal, pose, symmetry = self.plan.goal_pose, planned.pose, self.plan.problem.symmetry
        where = f"{contact[0]:.3f}, {contact[1]:.3f}, {contact[2]:.3f} m" if contact is not None else "none"
        resting = f"resting on face {planned.resting_face}" if planned.resting_face else "resting on no face"
        self.panel.content = (
            f"**push {push} of {self.n}** (tree node {planned.node})  \n"
            f"after it: rho to the goal {float(rho(pose, goal, self.diameter, symmetry)):.4f}, "
            f"{float(translation_error(pose, goal)) * 100:.2f} cm and "
            f"{float(rotation_error_deg(pose, goal, symmetry)):.1f} deg "
            f"from it, {resting}  \n"
            f"duration {planned.periods * self.plan.problem.planner.dt:.2f} s at {planned.push.speed:.2f} m/s; "
            f"contact at {where}"
        )

    # --- the rest ----------------------------------------------------------------------------
    def _draw_tree(self) -> None:
        tree = self.plan.tree
        poses = np.asarray(tree.poses, dtype=float).reshape(-1, 7)
        self.tree = self.server.scene.add_frame("/tree", show_axes=False)
        self.nodes = None
        if len(poses):
            self.nodes = draw_tree(
                self.server,
                poses,
                list(tree.parents),
                self.plan.goal_pose,
                self.diameter,
                self.plan.path,
                self.plan.problem.symmetry,
            )

    def _summary(self) -> None:
        p, s = self.plan, self.plan.stats
        word = "reached the goal" if p.success else f"did not reach the goal ({s.stop_reason or '?'})"
        self.server.gui.add_markdown(
            f"**{word}**: {p.translation_error_m * 100:.2f} cm and {p.rotation_error_deg:.1f} deg from it "
            f"(rho {p.goal_distance:.4f}); {self.n} pushes, {s.nodes or len(p.tree)} nodes, "
            f"{p.problem.scene.robot}, {p.problem.scene.object}, seed {p.problem.seed}.  \n"
            "Tree: node colour is rho to the goal (yellow near, purple far); red: the solution path."
        )


class LivePage:
    """The scene of a problem and its tree as the planner grows it; `progress` is the planner's callback."""

    def __init__(self, server: viser.ViserServer, problem: Problem, period: float = LIVE_PERIOD) -> None:
        """`period`: the page is redrawn at most this often [s]."""
        self.server, self.problem, self.period = server, problem, period
        world = World(problem.scene)
        self.world = world
        start = world.placement_pose(problem.start, "start")
        world.place_object(start)
        self.goal = world.placement_pose(problem.goal, "goal")
        self.scene = SceneNodes(server, world.model, body_poses(world))
        self._object = world.model.body(OBJECT_BODY).id
        add_phantom(server, world.model, self.goal)
        server.scene.add_frame("/tree", show_axes=False)
        self.nodes = None
        """The tree's nodes on the page, once drawn."""
        self.panel = server.gui.add_markdown("planning ...")
        self._poses, self._parents = [start], [-1]
        self._latest: Progress | None = None
        self._drawn = 0
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pushplan-view-live", daemon=True)
        self._thread.start()

    def progress(self, p: Progress) -> None:
        """The planner's progress callback: keep the news, draw it later on the page's own thread."""
        with self._lock:
            if p.node_pose is not None:
                self._poses.append(p.node_pose)
                self._parents.append(p.node_parent)
            self._latest = p

    def finish(self, plan: Plan) -> PlanPage:
        """Planning is over: the page shows `plan` instead (replayed, with its timeline)."""
        self.close()
        world, recording = record(plan)
        self.server.scene.reset()
        self.server.gui.reset()
        return PlanPage(self.server, plan, world, recording)

    def close(self) -> None:
        """Stop drawing."""
        self._done.set()
        self._thread.join()

    def _run(self) -> None:
        while not self._done.wait(self.period):
            with self._lock:
                latest, poses, parents = self._latest, np.array(self._poses), list(self._parents)
            if latest is None:
                continue
            with self.server.atomic():
                if len(poses) != self._drawn:
                    diameter, symmetry = self.problem.scene.diameter, self.problem.symmetry
                    self.nodes = draw_tree(self.server, poses, parents, self.goal, diameter, symmetry=symmetry)
                    best = poses[int(np.argmin(rho(poses, self.goal, diameter, symmetry)))]
                    shown = self.scene.shown.copy()
                    shown[self._object] = best  # the object's body pose is its free joint's pose
                    self.scene.show(shown, [self._object])
                    self._drawn = len(poses)
                self.panel.content = (
                    f"**{latest.news()}**, {latest.elapsed_s:.0f} s  \n"
                    f"best: rho {latest.best_rho:.4f}, {latest.best_translation_m * 100:.1f} cm and "
                    f"{latest.best_rotation_deg:.1f} deg from the goal (the object is shown there)"
                )
