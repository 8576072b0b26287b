"""Build the MuJoCo model (table, object, finger) with `mujoco.MjSpec`."""

from __future__ import annotations

import mujoco
import numpy as np

from pushplan.problem import FINGER_RADIUS, SceneConfig
from pushplan.scene.objects import ObjectShape

FINGER_MASS = 0.05
"""[kg]; gravity-compensated, so only its inertia matters."""
FINGER_KP = 2000.0
"""Servo stiffness of the finger's integrated-velocity actuators [N/m]."""
FINGER_FORCE = 30.0
"""Largest force the finger applies along each axis [N]."""
FINGER_PARK = np.array([0.0, 0.0, 0.8])
"""Where the finger waits between pushes, well above anything on the table [m]."""

# Collision bits: the table touches the object, the finger touches the object, and the
# finger never touches the table (push lines are kept above it by the tip radius).
TABLE_BITS, FINGER_BITS, OBJECT_BITS = 1, 2, 3


def build_model(scene: SceneConfig, shape: ObjectShape) -> mujoco.MjModel:
    """Compile the scene: a table top at z = 0, the free object, and the finger robot."""
    spec = mujoco.MjSpec()
    spec.modelname = f"pushplan_{shape.kind}"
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

    x0, x1, y0, y1 = scene.workspace
    margin = 0.15
    world = spec.worldbody
    world.add_light(name="sun", pos=[0.0, 0.0, 1.5], dir=[0.0, 0.0, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    # MuJoCo combines the friction of two geoms by taking the larger, so the object's own
    # geoms have none: object-table contacts get the table's, finger-object the finger's.
    world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        pos=[(x0 + x1) / 2, (y0 + y1) / 2, 0.0],
        size=[(x1 - x0) / 2 + margin, (y1 - y0) / 2 + margin, 0.01],
        friction=[scene.friction, 0.0, 0.0],
        rgba=[0.72, 0.64, 0.54, 1.0],
        contype=TABLE_BITS,
        conaffinity=TABLE_BITS,
    )

    body = world.add_body(name="object", pos=[0.0, 0.0, 0.5])
    body.add_freejoint(name="object")
    volumes = [_volume(g.type, g.size) for g in shape.geoms]
    density = shape.mass / sum(volumes)
    for geom in shape.geoms:
        body.add_geom(
            name=geom.name,
            type=mujoco.mjtGeom.mjGEOM_BOX if geom.type == "box" else mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=list(geom.size) + [0.0] * (3 - len(geom.size)),
            pos=list(geom.pos),
            rgba=list(geom.rgba),
            density=density,
            friction=[0.0, 0.0, 0.0],
            contype=OBJECT_BITS,
            conaffinity=OBJECT_BITS,
        )

    finger = world.add_body(name="finger", pos=[0.0, 0.0, 0.0], gravcomp=1.0)
    for axis, label in zip(np.eye(3), "xyz", strict=True):
        # Critical damping of the servo: 2 sqrt(kp m).
        finger.add_joint(
            name=f"finger_{label}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=axis,
            damping=2.0 * np.sqrt(FINGER_KP * FINGER_MASS),
        )
    finger.add_geom(
        name="finger_tip",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[FINGER_RADIUS, 0.0, 0.0],
        mass=FINGER_MASS,
        friction=[scene.finger_friction, 0.0, 0.0],
        rgba=[0.25, 0.35, 0.85, 1.0],
        contype=FINGER_BITS,
        conaffinity=FINGER_BITS,
    )
    # The rod of the finger (0.10 m, 0.005 m across), for the eye only.
    finger.add_geom(
        name="finger_rod",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.0025, 0.05, 0.0],
        pos=[0.0, 0.0, FINGER_RADIUS + 0.05],
        mass=1e-4,
        rgba=[0.3, 0.3, 0.3, 1.0],
        contype=0,
        conaffinity=0,
    )
    # A touch sensor around the tip: cheaper to read each control period than the contact list.
    finger.add_site(name="finger_touch", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[FINGER_RADIUS * 1.1, 0, 0], group=4)
    spec.add_sensor(
        name="finger_touch",
        type=mujoco.mjtSensor.mjSENS_TOUCH,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="finger_touch",
    )
    for label in "xyz":
        # The set-point integrates the commanded velocity: a constant control moves the
        # finger along a straight line at constant speed, with position feedback.
        act = spec.add_actuator(name=f"finger_{label}", target=f"finger_{label}")
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_intvelocity(kp=FINGER_KP)
        act.actlimited = True
        act.actrange = [-2.0, 2.0]
        act.ctrllimited = True
        act.ctrlrange = [-2.0, 2.0]
        act.forcelimited = True
        act.forcerange = [-FINGER_FORCE, FINGER_FORCE]
    return spec.compile()


def _volume(kind: str, size: tuple[float, ...]) -> float:
    if kind == "box":
        return 8.0 * size[0] * size[1] * size[2]
    return np.pi * size[0] ** 2 * 2.0 * size[1]
