"""Build the MuJoCo model (table, object, robot, obstacles) with `mujoco.MjSpec`."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from pushplan.config.scene import SceneConfig
from pushplan.robots.base import ARM_BITS, OBJECT_AFFINITY, OBJECT_BITS, TABLE_AFFINITY, TABLE_BITS, Robot
from pushplan.sim.objects import PINK, ObjectShape
from pushplan.sim.obstacles import MOVABLE_RGBA, STATIC_RGBA, Obstacle, ObstacleShape

GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}
"""MuJoCo's geom type of each kind of an object's geom (`objects.Geom.type`)."""


def build_model(scene: SceneConfig, shape: ObjectShape, robot: Robot) -> mujoco.MjModel:
    """Compile the scene: a table top at z = 0, the free object (joint `object`), the robot, obstacles."""
    spec = _new_spec(scene, shape)
    _add_table(spec, scene, shape, robot.table_margin)
    _add_object(spec, scene, shape)
    robot.add_to(spec)
    # Last: the object's and the robot's addresses stay as they are without them.
    add_obstacles(spec, scene.obstacles, scene.friction)
    model = spec.compile()
    if scene.com_offset is not None:
        move_com_inplace(model, scene.com_offset)
    return model


def _new_spec(scene: SceneConfig, shape: ObjectShape) -> mujoco.MjSpec:
    """An empty spec with the scene's physics options, a sky and the light."""
    spec = mujoco.MjSpec()
    spec.modelname = f"pushplan_{shape.kind}"
    spec.compiler.degree = False  # joint ranges in radians
    spec.option.timestep = scene.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080
    # Looks only: a sky, softer shadows and ambient light so that faces turned from the light stay readable.
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.75, 0.82, 0.92],
        rgb2=[0.25, 0.30, 0.38],
        width=256,
        height=256,
    )
    return spec


def _add_table(spec: mujoco.MjSpec, scene: SceneConfig, shape: ObjectShape, margin: float) -> None:
    """The sun and the table top over the workspace, `margin` [m] wider each side (an arm stands on it too)."""
    x0, x1, y0, y1 = scene.workspace
    world = spec.worldbody
    world.add_light(name="sun", pos=[0.0, 0.0, 1.5], dir=[0.0, 0.0, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    # MuJoCo combines the friction of two geoms by taking the larger, so the object's own
    # geoms have none: object-table contacts get the table's, finger-object the finger's.
    table = world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        pos=[(x0 + x1) / 2, (y0 + y1) / 2, 0.0],
        size=[(x1 - x0) / 2 + margin, (y1 - y0) / 2 + margin, 0.01],
        friction=[scene.friction, 0.0, 0.0],
        rgba=[0.72, 0.64, 0.54, 1.0],
        contype=TABLE_BITS,
        conaffinity=TABLE_AFFINITY,
    )
    rolling = rolling_friction(scene, shape)
    if rolling > 0:
        # Contacts take the larger condim and friction of their two geoms: the table's condim 6
        # gives object-table contacts torsional and rolling resistance, and finger contacts none.
        table.condim = 6
        table.friction = [scene.friction, rolling, rolling]


def _add_object(spec: mujoco.MjSpec, scene: SceneConfig, shape: ObjectShape) -> None:
    """The free object: its body and mass, its collision geoms, its support plates and its visual mesh."""
    body = spec.worldbody.add_body(name="object", pos=[0.0, 0.0, 0.5])
    if scene.com_offset is not None:
        # MuJoCo's compiler makes a body whose centre of mass and principal axes are its frame's
        # (a box, a cylinder) "simple": its mass matrix diagonal, its sparsity so compiled. A centre
        # of mass that moves (`move_com_inplace`) needs the full one. Only with the key: the full one
        # is the same physics only to rounding, and plans on scenes without it stay bit for bit.
        body.simple = False
    body.add_freejoint(name="object")
    if shape.inertia is None:
        density = shape.mass / sum(_volume(g.type, g.size) for g in shape.geoms)
    else:  # the body's own mass and inertia about its origin, the centre of mass; the geoms add none
        body.explicitinertial = True
        body.mass = shape.mass
        body.ipos = [0.0, 0.0, 0.0]
        i = shape.inertia
        body.fullinertia = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
        density = 0.0
    for geom in shape.geoms:
        extra = {}
        if geom.type == "mesh":  # a convex part, hidden (group 3): the looks are the visual mesh's
            spec.add_mesh(name=geom.name, uservert=geom.vertices.flatten().tolist())
            extra = {"meshname": geom.name, "group": 3}
        body.add_geom(
            name=geom.name,
            type=GEOM_TYPES[geom.type],
            size=list(geom.size) + [0.0] * (3 - len(geom.size)),
            pos=list(geom.pos),
            rgba=list(geom.rgba),
            density=density,
            friction=[0.0, 0.0, 0.0],
            contype=OBJECT_BITS,
            conaffinity=OBJECT_AFFINITY,
            **extra,
        )
    if scene.support is not None:
        add_support(body, shape, scene.support)
    if shape.visual is not None:
        vertices, faces = shape.visual
        mesh = spec.add_mesh(name="visual", uservert=vertices.flatten().tolist(), userface=faces.flatten().tolist())
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # a mesh as given need not be closed
        body.add_geom(
            name="visual",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname="visual",
            rgba=list(PINK),
            density=0.0,
            contype=0,
            conaffinity=0,
        )


def move_com_inplace(model: mujoco.MjModel, shift: np.ndarray | tuple[float, float, float]) -> None:
    """Move the object's centre of mass by `shift` `(3,)` [m] in its body frame; its mass and its inertia about
    the centre of mass stay.

    The one place that moves it: the scene's `com_offset` (`build_model`), perturbed worlds
    and calibration come here. The model must have been built from a scene with a
    `com_offset` (`[0, 0, 0]` will do), whose object MuJoCo does not compile as a simple body.
    The compiled constants derived from the inertia at the reference pose (`dof_invweight0`,
    the constraints' scale of softness) stay those of the centre of mass as compiled.
    """
    shift = np.asarray(shift, dtype=float)
    if shift.shape != (3,):
        raise ValueError(f"a centre-of-mass shift is (3,) [m], got shape {shift.shape}")
    if not shift.any():
        return  # the model as compiled, to the bit
    body = model.body("object").id
    if model.body_simple[body]:
        raise ValueError("the object is compiled as a simple body: build its scene with a com_offset to move it")
    model.body_ipos[body] += shift
    # mjSAMEFRAME_NONE: the inertial frame is computed from ipos, not taken for the body's.
    model.body_sameframe[body] = 0


SUPPORT_BITS, SUPPORT_AFFINITY = TABLE_AFFINITY & ~ARM_BITS, TABLE_BITS
"""The support's geoms touch the table (and the obstacles, as the object's faces do), never the finger."""
OBJECT_ABOVE_BITS, OBJECT_ABOVE_AFFINITY = OBJECT_BITS & ~TABLE_AFFINITY, OBJECT_AFFINITY & ~TABLE_BITS
"""With a support, the object's own geoms touch everything they touch without one but the table."""
PLATE_HALF = 0.0005
"""Half the thickness of a support plate [m]: it lies inside the box, flush with its face."""
EDGE_INSET = 0.001
"""The support's copy of a box, for the table alone, is this much smaller on every side [m]: it meets the table
only once the box tilts onto an edge (so that it tips about its own edges), never while a face lies flat."""


def add_support(body: mujoco.MjsBody, shape: ObjectShape, support: float) -> None:
    """Make the object's boxes bear on the table through plates: their faces shrunk by `support` about the centre.

    MuJoCo gives a box lying on a plane its four corners as contacts: its friction then
    resists a turn as if all the weight stood on the corners, the most a face can. Here every
    box geom of the object stops touching the table; instead, for the table, each of its six
    faces gets a plate of its own (massless, hidden), flush with the face, `support` times its
    size about the face's centre, so a face lying flat bears on the plate's corners; and a copy
    of the box EDGE_INSET smaller bears once it tilts onto an edge. Cylinders and mesh parts keep
    their own contacts. `set_support_inplace` resizes the plates (calibration).
    """
    for geom in shape.geoms:
        if geom.type != "box":
            continue
        found = next(g for g in body.geoms if g.name == geom.name)
        found.contype, found.conaffinity = OBJECT_ABOVE_BITS, OBJECT_ABOVE_AFFINITY
        half = np.array(geom.size)
        table_only = {"density": 0.0, "friction": [0.0, 0.0, 0.0], "group": 3}
        table_only.update(contype=SUPPORT_BITS, conaffinity=SUPPORT_AFFINITY)
        body.add_geom(
            name=f"{geom.name}_edges",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=half - EDGE_INSET,
            pos=geom.pos,
            **table_only,
        )
        for (axis, sign), size in zip(_plates(), _plate_sizes(half, support), strict=True):
            pos = np.array(geom.pos, dtype=float)
            pos[axis] += sign * (half[axis] - PLATE_HALF)
            body.add_geom(
                name=_plate_name(geom.name, axis, sign),
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=size,
                pos=pos,
                **table_only,
            )


def set_support_inplace(model: mujoco.MjModel, shape: ObjectShape, support: float) -> None:
    """Resize the support plates of a model built with a `support` (`add_support`) to `support` (in place)."""
    for geom in shape.geoms:
        if geom.type != "box":
            continue
        for (axis, sign), size in zip(_plates(), _plate_sizes(np.array(geom.size), support), strict=True):
            plate = model.geom(_plate_name(geom.name, axis, sign)).id
            model.geom_size[plate] = size
            # The broad and mid phases' bounds of the resized box.
            model.geom_rbound[plate] = float(np.linalg.norm(size))
            model.geom_aabb[plate, 3:] = size


def _plates() -> list[tuple[int, int]]:
    """Each face of a box: (axis of its normal, sign)."""
    return [(axis, sign) for axis in range(3) for sign in (-1, 1)]


def _plate_name(geom: str, axis: int, sign: int) -> str:
    return f"{geom}_plate{axis}{'+' if sign > 0 else '-'}"


def _plate_sizes(half: np.ndarray, support: float) -> list[np.ndarray]:
    """The half-extents of each of `_plates()`' plates of a box of half-extents `half`."""
    sizes = []
    for axis, _ in _plates():
        size = half * support
        size[axis] = PLATE_HALF
        sizes.append(size)
    return sizes


ROLLING_FRICTION = 0.002
"""Rolling and torsional friction of an object that rolls, where the scene gives none [m]: a 4 cm
lying cylinder pushed at 0.1 m/s stops within about 1.5 cm (deceleration 2 mu g / (3 r))."""


def rolling_friction(scene: SceneConfig, shape: ObjectShape) -> float:
    """The object-table contacts' rolling (and torsional) friction [m]: the scene's, else ROLLING_FRICTION
    for an object that rolls, else 0 (the model as it always was)."""
    if scene.rolling_friction is not None:
        return float(scene.rolling_friction)
    return ROLLING_FRICTION if shape.rolls else 0.0


def _volume(kind: str, size: tuple[float, ...]) -> float:
    if kind == "box":
        return 8.0 * size[0] * size[1] * size[2]
    return np.pi * size[0] ** 2 * 2.0 * size[1]


def add_obstacles(spec: mujoco.MjSpec, obstacles: tuple[Obstacle, ...], friction: float) -> None:
    """Add a scene's obstacles to `spec`: fixtures as world geoms, movable ones as free bodies.

    Obstacle `i` (from 0) is the geom (and, if movable, the body and free joint) `obstacle{i}`.
    Its geom has contact priority over the others, so that its own friction is the one of
    every contact it makes; it collides with the object, the robot, the table and the other
    obstacles. Obstacles come after the object and the robot (bodies, joints, geoms), so that
    the object's pose stays `qpos[:7]` and the robot's joints keep their addresses; with no
    obstacles the model is exactly the one without them.
    """
    for i, ob in enumerate(obstacles):
        own = friction if ob.friction is None else ob.friction
        kind, size, volume = _obstacle_geom(ob.shape, ob.extents)
        pos = [float(ob.x), float(ob.y), ob.extents[2] / 2]
        if ob.movable:
            parent = spec.worldbody.add_body(name=f"obstacle{i}", pos=pos, quat=ob.quat())
            parent.add_freejoint(name=f"obstacle{i}")
            placement: dict = {"pos": [0.0, 0.0, 0.0], "density": ob.mass / volume, "rgba": list(MOVABLE_RGBA)}
        else:
            parent = spec.worldbody
            placement = {"pos": pos, "quat": ob.quat(), "rgba": list(STATIC_RGBA)}
        parent.add_geom(
            name=f"obstacle{i}",
            type=kind,
            size=size,
            friction=[own, 0.0, 0.0],
            priority=1,
            contype=OBJECT_BITS,
            conaffinity=OBJECT_AFFINITY,
            **placement,
        )


def _obstacle_geom(
    shape: ObstacleShape, extents: tuple[float, float, float]
) -> tuple[mujoco.mjtGeom, list[float], float]:
    """The MuJoCo geom type and size of an obstacle of this kind and full `extents` [m], and its volume [m^3]."""
    sx, sy, sz = extents
    if shape.round:
        return mujoco.mjtGeom.mjGEOM_CYLINDER, [sx / 2, sz / 2, 0.0], math.pi * (sx / 2) ** 2 * sz
    return mujoco.mjtGeom.mjGEOM_BOX, [sx / 2, sy / 2, sz / 2], sx * sy * sz
