"""Robot `panda`: a Franka Emika Panda (7 joints) with the same finger, built from its published kinematics.

Kinematics: Franka's modified (Craig) Denavit-Hartenberg parameters; frame i follows
from frame i-1 by rotating alpha about x, translating a along x, translating d along
z, then rotating q_i about z:

| joint  | a [m]   | d [m] | alpha [rad] |
|--------|---------|-------|-------------|
| 1      | 0       | 0.333 | 0           |
| 2      | 0       | 0     | -pi/2       |
| 3      | 0       | 0.316 | pi/2        |
| 4      | 0.0825  | 0     | pi/2        |
| 5      | -0.0825 | 0.384 | -pi/2       |
| 6      | 0       | 0     | pi/2        |
| 7      | 0.088   | 0     | pi/2        |
| flange | 0       | 0.107 | 0           |

Joint limits [rad] and speed limits [rad/s] are Franka's (PANDA_LIMITS, PANDA_SPEEDS);
joint 4's range is all negative, so the elbow is always bent. Torque limits 87 N m
(joints 1-4) and 12 N m (5-7); link masses as estimated in Corke's Robotics Toolbox
model. The finger (rod 0.10 m, tip sphere of radius 0.015 m) is fixed at the flange on
joint 7's axis.

The model is written the way an MJCF file of the arm would be (`panda_spec`): every
body is placed at its joint in the all-zeros configuration (the arm straight up, the
flange pointing down), turned as the base is, with the joint axes along the base's
axes, and collision capsules along those axes too. It is then added to the scene like
any arm from a file (`pushplan.robots.mjcf.arm_from_spec`): so the Panda written out
with `MjSpec.to_xml` (every number in it has six significant digits or fewer) and
loaded back as `robot = "mjcf"` is the same model, and plans the same.

It stands on the table BASE_OFFSET outside the workspace's x_min edge, at its middle in
y, facing +x, as the Katana does, and waits at Franka's usual ready configuration
(PANDA_HOME: the flange 0.59 m up in front of the base, pointing down). Its 7 joints
make IK redundant in four degrees of freedom (the finger is a sphere: only the tip's
position is a task): the posture task leans towards PANDA_HOME turned to face the
point, which keeps the elbow up and in the vertical plane through the base and the
tip (joints 3 and 5 near zero), and the finger pointing down.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from pushplan.robots.arm import Arm
from pushplan.robots.base import FINGER_ROD, TIP_RADIUS, SceneLike
from pushplan.robots.mjcf import BASE_OFFSET, arm_from_spec

PANDA_DH = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
)
"""(a [m], d [m], alpha [rad]) of joints 1-7, modified DH ..."""
PANDA_FLANGE = 0.107
"""... and the flange, d [m] along joint 7's axis."""
PANDA_JOINTS = tuple(f"panda_j{i}" for i in range(1, 8))
PANDA_LIMITS = np.array(
    [
        [-2.8973, 2.8973],
        [-1.7628, 1.7628],
        [-2.8973, 2.8973],
        [-3.0718, -0.0698],
        [-2.8973, 2.8973],
        [-0.0175, 3.7525],
        [-2.8973, 2.8973],
    ]
)
"""Joint ranges [rad], `(7, 2)`."""
PANDA_SPEEDS = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
"""Joint speed limits [rad/s]."""
PANDA_TORQUES = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
"""Joint torque limits [N m]."""
PANDA_MASSES = (4.97, 0.647, 3.23, 3.59, 1.23, 1.67, 0.736)
"""Links 1-7 [kg]."""
PANDA_HOME = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
"""Franka's ready configuration: where the arm waits, and what IK leans towards [rad]."""
LINK_RADIUS = 0.06
"""Collision capsules of the shoulder, upper arm and elbow [m]; the forearm's and wrist's are smaller."""


def panda(scene: SceneLike) -> Arm:
    """The Panda standing BASE_OFFSET outside the workspace's x_min edge, facing +x."""
    x0, _, y0, y1 = scene.workspace
    return arm_from_spec(
        "panda",
        panda_spec(),
        scene,
        tip_site="fingertip",
        tip_radius=TIP_RADIUS,
        base=(x0 - BASE_OFFSET, (y0 + y1) / 2, 0.0),
        home=tuple(PANDA_HOME),
        speeds=tuple(PANDA_SPEEDS),
        source="the Panda",
    )


def dh_frames(q: np.ndarray) -> list[np.ndarray]:
    """The 4x4 transforms of frames 1-7 and the flange in the base frame at joint angles `q` `(7,)` (modified DH)."""
    frames, transform = [], np.eye(4)
    for (a, d, alpha), angle in zip((*PANDA_DH, (0.0, PANDA_FLANGE, 0.0)), (*q, 0.0), strict=True):
        ca, sa, cq, sq = math.cos(alpha), math.sin(alpha), math.cos(angle), math.sin(angle)
        step = np.array(
            [
                [cq, -sq, 0.0, a],
                [sq * ca, cq * ca, -sa, -d * sa],
                [sq * sa, cq * sa, ca, d * ca],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        transform = transform @ step
        frames.append(transform)
    return frames


def panda_spec() -> mujoco.MjSpec:
    """The Panda alone, its base at the origin, as an MJCF file of it would be: bodies, joints, capsules, tip site."""
    spec = mujoco.MjSpec()
    spec.modelname = "panda"
    spec.compiler.degree = False
    frames = dh_frames(np.zeros(7))
    # At q = 0 every frame's axes are along the base's: round away the last bits of cos(pi/2).
    origins = [np.round(f[:3, 3], 9) for f in frames]
    axes = [np.round(f[:3, 2]) for f in frames]
    grey, dark = [0.9, 0.9, 0.92, 1.0], [0.25, 0.26, 0.3, 1.0]
    root = spec.worldbody.add_body(name="panda_link0")
    root.add_geom(name="panda_link0", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.09, 0.07, 0.0], pos=[0, 0, 0.07])
    # Capsules of each link, in its body's frame (the base's axes at q = 0): (centre, half length along z, radius),
    # or spheres (half length 0), covering the link up to the next joint.
    shapes = {
        1: [((0.0, 0.0, -0.1), 0.08, LINK_RADIUS)],
        2: [((0.0, 0.0, 0.158), 0.1, LINK_RADIUS)],
        3: [((0.0825, 0.0, 0.0), 0.0, LINK_RADIUS)],
        4: [((0.0, 0.0, 0.0), 0.0, 0.055), ((-0.0825, 0.0, 0.192), 0.12, 0.05)],
        5: [((0.0, 0.0, 0.0), 0.0, 0.05)],
        6: [((0.088, 0.0, 0.0), 0.0, 0.05)],
        7: [((0.0, 0.0, -0.03), 0.03, 0.04)],
    }
    parent, previous = root, np.zeros(3)
    for i in range(7):
        body = parent.add_body(name=f"panda_link{i + 1}", pos=np.round(origins[i] - previous, 9).tolist())
        lo, hi = PANDA_LIMITS[i]
        torque = PANDA_TORQUES[i]
        body.add_joint(
            name=PANDA_JOINTS[i],
            axis=axes[i].tolist(),
            range=[float(lo), float(hi)],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            actfrclimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            actfrcrange=[-torque, torque],
            armature=0.01,
        )
        centre = shapes[i + 1][0][0]
        body.mass = PANDA_MASSES[i]
        body.ipos = list(centre)
        body.inertia = [round(PANDA_MASSES[i] * 0.005, 6)] * 3  # about a 0.1 m radius of gyration
        body.explicitinertial = True
        for k, (pos, half, radius) in enumerate(shapes[i + 1]):
            body.add_geom(
                name=f"panda_link{i + 1}_{k}",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE if half else mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[radius, half, 0.0],
                pos=list(pos),
                rgba=dark if i == 6 else grey,
            )
        parent, previous = body, origins[i]
    # The finger on joint 7's axis (which points down at q = 0): a rod from the flange to the tip sphere's centre.
    down = axes[6]
    flange = origins[7] - origins[6]
    rod = round((FINGER_ROD - TIP_RADIUS) / 2, 9)
    parent.add_geom(
        name="finger_rod",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[0.0025, rod, 0.0],
        pos=np.round(flange + down * rod, 9).tolist(),
        rgba=[0.3, 0.3, 0.3, 1.0],
    )
    parent.add_site(name="fingertip", pos=np.round(flange + down * FINGER_ROD, 9).tolist(), size=[0.005, 0.0, 0.0])
    return spec
