"""Robot `katana`: a 5-axis arm modelled after the Neuronics Katana 300, with one rigid finger.

The arm follows the published numbers of a 5-axis Neuronics Katana 300 (its manual and a
public URDF): a pan joint, three pitch joints in the vertical plane the pan picks, and a
wrist roll, with a rigid finger (rod 0.10 m long, 0.005 m across, ending in a sphere of
radius 0.015 m) fixed at the tool flange.

Joint convention: all zeros is the arm pointing straight up; J2, J3 and J4 turn the
arm forward and down, so that with q2' = q2 - pi/2 the authors' closed form for the
wrist holds:
  x = -s1 (c2' L1 + c2'3 L2),  y = c1 (c2' L1 + c2'3 L2),  z = L0 - s2' L1 - s2'3 L2
in the arm's base frame, whose +y (the direction of the arm at q1 = 0) points along
the world's +x, into the workspace. The joint limits are the URDF's, for which J2's
zero is upright.
"""

from __future__ import annotations

import mujoco
import numpy as np

from pushplan.geometry.poses import yaw_quat
from pushplan.robots.arm import Arm
from pushplan.robots.base import (
    ARM_BITS,
    FINGER_BITS,
    FINGER_ROD,
    SELF_BITS,
    TIP_RADIUS,
    SceneLike,
    add_servo,
    add_tip,
    add_touch_sensor,
)

# The Katana 300: link lengths of the paper's set-up; joint ranges, speeds and link masses of its URDF.
KATANA_L0 = 0.2015
"""Base height: table top to J2's axis [m]."""
KATANA_L1 = 0.190
"""Upper arm, J2 to J3 [m]."""
KATANA_L2 = 0.139
"""Forearm, J3 to J4 [m]."""
KATANA_L3 = 0.1523
"""Wrist, J4 to J5 and the tool flange [m]."""
KATANA_TIP = KATANA_L3 + FINGER_ROD
"""J4 to the centre of the finger's tip sphere [m]."""
KATANA_JOINTS = ("katana_j1", "katana_j2", "katana_j3", "katana_j4", "katana_j5")
KATANA_LIMITS = np.array(
    [[-3.0255, 2.8911], [-0.1352, 2.1686], [-2.2218, 2.0542], [-2.0333, 1.8761], [-2.9932, 2.8710]]
)
"""Joint ranges [rad], `(5, 2)`."""
KATANA_SPEEDS = np.array([2.21, 1.19, 1.19, 2.21, 2.21])
"""Joint speed limits [rad/s]."""
KATANA_MASSES = (1.405, 0.748, 0.802, 0.792, 0.691, 0.256)
"""Base, then the link each joint moves [kg]."""
KATANA_HOME = np.array([0.0, 0.0, 0.8, 1.0, 0.0])
"""Where the arm waits at the start: raised, the finger 0.43 m above the table [rad]."""
KATANA_READY = np.array([0.0, 0.6, 1.7, 0.2, 0.0])
"""Where IK starts from, and what the posture task leans towards: the tip 6 cm above the table at the
workspace centre line, the finger 54 degrees below the horizontal [rad]."""
KATANA_BASE_OFFSET = 0.10
"""The arm stands on the table this far outside the workspace's x_min edge, at its middle in y [m]."""
KATANA_REACH = 0.45
"""The object's centre must stay within this horizontal distance of the arm's base [m]: the arm's
full reach at table height is about 0.55 m, so it can still push most of an object's near and
side faces there (pushes from its far side, towards the base, need more)."""
KATANA_MIN_REACH = 0.20
"""... and at least this far from it, clear of the base and its column [m]."""
# Servo stiffness [N m/rad], damping [N m s/rad] and torque limit [N m] per joint: stiff
# enough that the tip stays within a millimetre or two of its line while it pushes (the
# links are gravity-compensated, as the Katana's controller does). Damping is the same
# fraction of the stiffness everywhere, so that every joint lags its set-point by the
# same time and the tip stays on the path instead of cutting its corners.
KATANA_KP = np.array([600.0, 600.0, 400.0, 250.0, 50.0])
KATANA_LAG = 0.02
"""[s]"""
KATANA_DAMPING = KATANA_LAG * KATANA_KP
KATANA_TORQUE = np.array([30.0, 30.0, 20.0, 10.0, 5.0])
KATANA_LINK_RADIUS = (0.045, 0.035, 0.03, 0.028)
"""Collision capsules of the pan column, upper arm, forearm and wrist [m]."""


def katana(scene: SceneLike) -> Arm:
    """The Katana standing at `katana_base(scene)`, facing +x."""
    base = katana_base(scene)
    return Arm(
        name="katana",
        joints=KATANA_JOINTS,
        limits=KATANA_LIMITS,
        speeds=KATANA_SPEEDS,
        home=KATANA_HOME,
        ready=KATANA_READY,
        pan=0,
        base=base,
        yaw=0.0,
        tip_site="fingertip",
        tip_radius=TIP_RADIUS,
        shoulder=base + np.array([0.0, 0.0, KATANA_L0]),
        length=KATANA_L1 + KATANA_L2 + KATANA_TIP,
        min_reach=KATANA_MIN_REACH,
        max_reach=KATANA_REACH,
        build=lambda spec, collide: add_katana(spec, scene, collide),
        base_body="katana_base",
    )


def katana_base(scene: SceneLike) -> np.ndarray:
    """Where the arm's base stands on the table, `(3,)` [m]."""
    x0, _, y0, y1 = scene.workspace
    return np.array([x0 - KATANA_BASE_OFFSET, (y0 + y1) / 2, 0.0])


def add_katana(spec: mujoco.MjSpec, scene: SceneLike, collide: bool = True) -> None:
    """The Katana-like arm with its finger, standing at `katana_base(scene)`.

    Every link has collision capsules (unless `collide` is False: the kinematic model of
    `pushplan.robots.ik`); each joint is driven by a position servo whose set-point
    integrates the commanded joint velocity, so a constant control for a control period
    moves the joint linearly from one trajectory waypoint to the next.
    """
    link_bits = ARM_BITS if collide else 0
    grey, dark = [0.62, 0.64, 0.68, 1.0], [0.25, 0.26, 0.3, 1.0]
    base = spec.worldbody.add_body(name="katana_base", pos=katana_base(scene).tolist(), quat=yaw_quat(-np.pi / 2))
    base.add_geom(
        name="katana_base",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.07, 0.03, 0.0],
        pos=[0.0, 0.0, 0.03],
        mass=KATANA_MASSES[0],
        rgba=dark,
        contype=link_bits,  # an object pushed into the base stops there (the table it stands on is never checked)
        conaffinity=SELF_BITS if collide else 0,
    )
    pan = base.add_body(name="katana_link1", pos=[0.0, 0.0, 0.0], gravcomp=1.0)
    _add_joint(pan, 0, [0.0, 0.0, 1.0])
    pan.add_geom(
        name="katana_link1",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0.0, 0.0, 0.1, 0.0, 0.0, KATANA_L0],
        size=[KATANA_LINK_RADIUS[0], 0.0, 0.0],
        mass=KATANA_MASSES[1],
        rgba=grey,
        contype=link_bits,
        conaffinity=SELF_BITS if collide else 0,
    )
    parent = pan
    pitch = [0.0, 0.0, KATANA_L0]
    for i, (length, radius) in enumerate(
        zip((KATANA_L1, KATANA_L2, KATANA_L3), KATANA_LINK_RADIUS[1:], strict=True), start=2
    ):
        link = parent.add_body(name=f"katana_link{i}", pos=pitch, gravcomp=1.0)
        _add_joint(link, i - 1, [-1.0, 0.0, 0.0])
        link.add_geom(
            name=f"katana_link{i}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            # The capsule stops short of the next joint's: neighbours may overlap, but a
            # link must not reach into the finger.
            fromto=[0.0, 0.0, 0.0, 0.0, 0.0, length - (0.03 if i == 4 else 0.0)],
            size=[radius, 0.0, 0.0],
            mass=KATANA_MASSES[i],
            rgba=grey if i != 4 else dark,
            contype=link_bits | (SELF_BITS if collide and i > 2 else 0),  # the upper arm sits on the column
            conaffinity=0,
        )
        parent, pitch = link, [0.0, 0.0, length]
    flange = parent.add_body(name="katana_link5", pos=pitch, gravcomp=1.0)
    _add_joint(flange, 4, [0.0, 0.0, 1.0])
    flange.add_geom(
        name="katana_rod",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0.0, 0.0, 0.0, 0.0, 0.0, FINGER_ROD - TIP_RADIUS],
        size=[0.0025, 0.0, 0.0],
        mass=KATANA_MASSES[5],
        rgba=[0.3, 0.3, 0.3, 1.0],
        contype=link_bits | (SELF_BITS if collide else 0),
        conaffinity=0,
    )
    bits = (FINGER_BITS | ARM_BITS | SELF_BITS) if collide else 0
    add_tip(flange, scene.finger_friction, bits, [0.0, 0.0, FINGER_ROD], 1e-3, TIP_RADIUS)
    flange.add_site(name="fingertip", pos=[0.0, 0.0, FINGER_ROD], size=[0.005, 0.0, 0.0], group=4)
    if not collide:
        return
    add_touch_sensor(spec)
    for joint, kp, torque, (lo, hi), speed in zip(
        KATANA_JOINTS, KATANA_KP, KATANA_TORQUE, KATANA_LIMITS, KATANA_SPEEDS, strict=True
    ):
        add_servo(spec, joint, float(kp), float(torque), (float(lo), float(hi)), float(speed))


def _add_joint(body: mujoco.MjsBody, i: int, axis: list[float]) -> None:
    lo, hi = KATANA_LIMITS[i]
    body.add_joint(
        name=KATANA_JOINTS[i],
        axis=axis,
        range=[float(lo), float(hi)],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        damping=float(KATANA_DAMPING[i]),
        armature=0.01,
    )
