"""The MuJoCo model as viser scene nodes, and a plan's replay recorded as body poses.

Everything drawn comes from the compiled `MjModel`: one scene frame per body, posed from
`MjData`'s `xpos`/`xquat`, and under it one node per visible geom (box, sphere, capsule,
cylinder, ellipsoid, mesh, plane) with its size, colour and pose in the body. So the
table, the object, either robot and any other body in the model (an obstacle, say) appear
without this module knowing what they are.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import mujoco
import numpy as np

from pushplan.actions import pushes as push_ops
from pushplan.geometry.poses import Pose, rotate
from pushplan.result.plan import Plan
from pushplan.sim.world import World

OBJECT_BODY = "object"
"""The pushed object's body in the model (its free joint is qpos[:7])."""
FINGER_TIP = "finger_tip"
"""The robot's tip geom: where it first touches the object is a push's contact point."""
HIDDEN_GROUPS = 3
"""Geoms in this group or above are not drawn (MuJoCo's own viewer hides them by default)."""
PLANE_EXTENT = 2.0
"""A plane MuJoCo draws as infinite is drawn this wide [m]."""
PLANE_THICKNESS = 0.002
"""A plane is drawn as a slab this thick, just under its surface [m]."""
GOAL_RGB = (38, 217, 77)
GOAL_OPACITY = 0.35
"""The goal phantom: translucent green, as in the rendered videos."""


def geom_rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    """The colour MuJoCo draws geom `geom` with, `(4,)` in [0, 1]: its material's, if it has one."""
    mat = model.geom_matid[geom]
    return model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[geom]


def add_geom(scene, name: str, model: mujoco.MjModel, geom: int, rgb=None, opacity: float | None = None):
    """Add geom `geom` as node `name`, posed in its body; its handle, or None for a type not drawn (height field, SDF).

    `rgb` (0-255) and `opacity` replace the model's colour when given.
    """
    rgba = geom_rgba(model, geom)
    if rgb is None:
        rgb = tuple(round(255 * c) for c in rgba[:3])
        opacity = None if rgba[3] >= 1.0 else float(rgba[3])
    size, kind = model.geom_size[geom], model.geom_type[geom]
    pose = {"position": model.geom_pos[geom].copy(), "wxyz": model.geom_quat[geom].copy()}
    look = {"color": rgb, "opacity": opacity}
    t = mujoco.mjtGeom
    if kind == t.mjGEOM_BOX:
        return scene.add_box(name, dimensions=2 * size, **look, **pose)
    elif kind == t.mjGEOM_SPHERE:
        return scene.add_icosphere(name, radius=float(size[0]), subdivisions=3, **look, **pose)
    elif kind == t.mjGEOM_ELLIPSOID:
        return scene.add_icosphere(name, radius=1.0, scale=tuple(size.tolist()), subdivisions=3, **look, **pose)
    elif kind == t.mjGEOM_CYLINDER:  # viser's cylinder, like MuJoCo's, stands along its z axis
        return scene.add_cylinder(name, radius=float(size[0]), height=2 * float(size[1]), **look, **pose)
    elif kind == t.mjGEOM_CAPSULE:
        import trimesh  # viser's own dependency

        mesh = trimesh.creation.capsule(height=2 * float(size[1]), radius=float(size[0]), count=[16, 16])
        return scene.add_mesh_simple(name, mesh.vertices, mesh.faces, **look, **pose)
    elif kind == t.mjGEOM_MESH:
        mesh = model.geom_dataid[geom]
        v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        return scene.add_mesh_simple(name, model.mesh_vert[v0 : v0 + nv], model.mesh_face[f0 : f0 + nf], **look, **pose)
    elif kind == t.mjGEOM_PLANE:
        sx, sy = (float(s) if s > 0 else PLANE_EXTENT / 2 for s in size[:2])
        slab = pose["position"] + rotate(pose["wxyz"], np.array([0.0, 0.0, -PLANE_THICKNESS / 2]))
        return scene.add_box(
            name, dimensions=(2 * sx, 2 * sy, PLANE_THICKNESS), **look, position=slab, wxyz=pose["wxyz"]
        )
    return None


def drawn_geoms(model: mujoco.MjModel, body: int | None = None) -> list[int]:
    """The geoms drawn (of `body`, or of all bodies): visible group, not fully transparent."""
    return [
        g
        for g in range(model.ngeom)
        if (body is None or model.geom_bodyid[g] == body)
        and model.geom_group[g] < HIDDEN_GROUPS
        and geom_rgba(model, g)[3] > 0.0
    ]


class SceneNodes:
    """Every body of a model as a viser frame (`frames[body]`) with its geoms (`geoms[geom]`); `show` moves bodies."""

    def __init__(self, server, model: mujoco.MjModel, poses: np.ndarray, root: str = "/world") -> None:
        """`poses` `(nbody, 7)`: the bodies' world poses [x y z qw qx qy qz] to start from."""
        self.frames = []
        self.geoms = {}
        for body in range(model.nbody):
            frame = server.scene.add_frame(
                f"{root}/body{body}", show_axes=False, position=poses[body, :3], wxyz=poses[body, 3:]
            )
            self.frames.append(frame)
            for geom in drawn_geoms(model, body):
                handle = add_geom(server.scene, f"{root}/body{body}/geom{geom}", model, geom)
                if handle is not None:
                    self.geoms[geom] = handle
        self.shown = poses.copy()

    def show(self, poses: np.ndarray, bodies: np.ndarray | None = None) -> None:
        """Move `bodies` (default: all) to `poses` `(nbody, 7)`; bodies already there get no message."""
        for body in range(len(self.frames)) if bodies is None else bodies:
            if not np.array_equal(self.shown[body], poses[body]):
                self.frames[body].position = poses[body, :3]
                self.frames[body].wxyz = poses[body, 3:]
                self.shown[body] = poses[body]


def add_phantom(server, model: mujoco.MjModel, pose: Pose, name: str = "/goal") -> None:
    """The object's geoms at `pose` `(7,)`, translucent green: the goal."""
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
    server.scene.add_frame(name, show_axes=False, position=pose[:3], wxyz=pose[3:])
    for geom in drawn_geoms(model, body):
        add_geom(server.scene, f"{name}/geom{geom}", model, geom, rgb=GOAL_RGB, opacity=GOAL_OPACITY)


def body_poses(world: World) -> np.ndarray:
    """Every body's world pose now, `(nbody, 7)` [x y z qw qx qy qz]."""
    return np.concatenate([world.data.xpos, world.data.xquat], axis=1)


@dataclass(frozen=True)
class Recording:
    """A plan replayed on a fresh World: body poses at a fixed frame rate, and where each push met the object."""

    fps: float
    """Frames per simulated second."""
    frames: np.ndarray
    """`(n_frames, nbody, 7)` body poses."""
    keys: list[int]
    """Frame of the state before push 1 (the settled start), then after each push (settled): `n_pushes + 1`."""
    contacts: list[np.ndarray | None]
    """Where the tip first touched the object during each push `(3,)` [m], or None if it never did."""
    moving: np.ndarray
    """Bodies that move at some frame."""

    def push_at(self, frame: int) -> int:
        """The push (1-based) that frame `frame` belongs to; 0 at the start."""
        return min(bisect.bisect_left(self.keys, frame), len(self.keys) - 1)


def record(plan: Plan, fps: float = 30.0) -> tuple[World, Recording]:
    """Replay `plan` open loop on a fresh World (as `replay` does), recording every body's pose `fps` times a second."""
    cfg = plan.problem.planner
    world = World(plan.problem.scene)
    model = world.model
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FINGER_TIP)
    obj = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
    every = max(1, round(1.0 / (fps * model.opt.timestep)))
    frames: list[np.ndarray] = []
    contact: list[np.ndarray | None] = [None]

    def look(w: World) -> None:
        # Called after every physics step: the contact is found at the step it happens; a frame every `every` steps.
        if contact[-1] is None and tip >= 0 and w.data.ncon:
            geoms = w.data.contact.geom
            hit = np.flatnonzero((geoms == tip).any(axis=1) & (model.geom_bodyid[geoms] == obj).any(axis=1))
            if len(hit):
                contact[-1] = w.data.contact.pos[hit[0]].copy()
        if w.sim_steps % every == 0:
            frames.append(body_poses(w))

    # Poses are read after physics steps (at the last one's start): a settled scene is where it was one step before.
    world.place_at_rest(plan.problem.start, cfg.settle_time)
    keys = [len(frames)]
    frames.append(body_poses(world))
    world.observer, world.observe_every = look, 1
    contacts = []
    for planned in plan.pushes:
        contact[-1] = None
        push_ops.execute(world, planned.push, planned.periods, cfg.dt, cfg.settle_time)
        contacts.append(contact[-1])
        keys.append(len(frames))
        frames.append(body_poses(world))
    world.observer = None
    stacked = np.array(frames)
    moving = np.flatnonzero(np.ptp(stacked, axis=0).max(axis=1) > 0.0)
    return world, Recording(1.0 / (every * model.opt.timestep), stacked, keys, contacts, moving)
