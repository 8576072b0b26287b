"""Robot `mjcf`: any arm from the user's MJCF file, and the generic arm built from a `MjSpec` (the Panda's too).

`[scene] robot = "mjcf"` with `robot_file` (relative to the problem file), `tip_site`
(the site at the centre of the finger's tip), `tip_radius` (the sphere added there,
0.015 m by default), `base = [x, y, yaw_deg]` (where the arm stands on the table top;
at yaw 0 it faces +x, so its tip at `home` points along its base's x axis), and
optionally `joints` (default: every hinge joint on the chain from the base to the
tip site), `home` (where it waits; default: the file's keyframe `home`, else its
zero configuration, clipped into the joint ranges) and `joint_speeds` [rad/s]
(default 2.0 each; MJCF has no speed limit).

The arm is the body that holds the tip site, with everything from the top of its
chain down; the rest of the file (floor, lights, other bodies) is left out. What the
file says of the arm is kept (bodies, geoms, joint axes and ranges, inertias,
armature at least MIN_ARMATURE) but its actuators, sensors, tendons, equalities and
keyframes are dropped: the planner drives the arm through servos of its own, one
integrated-velocity position servo per joint, as the Katana's, with a torque limit from
the joint's `actuatorfrcrange` (else the file's actuator's `forcerange`, else
DEFAULT_TORQUE), stiffness SERVO_STIFFNESS times that limit and damping SERVO_LAG times
the stiffness. Other joints on the arm are fixed at their zero position. Every
collision geom of the arm (one with a contype or conaffinity) touches the table, the
object and anything else in the scene, not the arm itself; links are
gravity-compensated.

Where it reaches is found by IK: the horizontal distances from the base at which the
tip gets down to a point REACH_HEIGHT above the table straight ahead; an object's
centre must then be REACH_INSET inside that range, and as far outside the arm's base.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from pushplan.errors import InvalidSetting, short
from pushplan.geometry.poses import yaw_quat
from pushplan.robots.arm import Arm
from pushplan.robots.base import (
    ARM_BITS,
    FINGER_BITS,
    TIP_RADIUS,
    SceneLike,
    add_servo,
    add_tip,
    add_touch_sensor,
)
from pushplan.robots.ik import ArmIK

PREFIX = "arm/"
"""The names of the arm's bodies, joints, geoms and sites in the scene model start with this."""
SERVO_STIFFNESS = 20.0
"""Servo stiffness per N m of the joint's torque limit [1/rad] (87 N m: 1740 N m/rad) ..."""
SERVO_LAG = 0.02
"""... and damping as this fraction of it [s]: every joint lags its set-point by the same time, so the tip stays on
its path."""
DEFAULT_TORQUE = 50.0
"""A joint's torque limit when the file gives none [N m]."""
DEFAULT_SPEED = 2.0
"""A joint's speed limit when the problem gives none [rad/s]."""
MIN_ARMATURE = 0.01
"""Every joint has at least this rotor inertia [kg m^2]: stiff servos on a light link need it to stay stable."""
REACH_HEIGHT = 0.03
"""Reach is probed for the tip this high above the table [m] ..."""
REACH_STEP = 0.025
"""... every this far out from the base [m], up to REACH_MAX [m]."""
REACH_MAX = 1.5
REACH_INSET = 0.10
"""An object's centre keeps this far inside the tip's reach [m] (its near side and the push's run-up need room)."""
BASE_OFFSET = 0.10
"""A built-in arm stands this far outside the workspace's x_min edge, at its middle in y, facing +x [m]."""


NEEDED = {
    "robot_file": "the arm's MJCF file",
    "tip_site": "the site at the centre of the finger tip",
    "base": "[x, y, yaw_deg], where the arm stands on the table",
}
"""The keys robot `mjcf` cannot do without, and what each is."""
DEGREES_SPAN = math.radians(30.0)
"""A file that reads angles in degrees (MJCF's default) and gives every hinge a range narrower than this [rad] most
likely wrote radians: `range="-3 3"` read as degrees is +-0.05 rad."""


def mjcf_arm(scene: Any) -> Arm:
    """The arm of `scene.robot_file` (`robot = "mjcf"`); an `InvalidSetting` naming what is wrong with the input."""
    missing = [key for key in NEEDED if getattr(scene, key) in (None, "")]
    if missing:
        needs = ", ".join(f"scene.{key} ({NEEDED[key]})" for key in missing)
        raise InvalidSetting("scene.robot", f'is "mjcf", which needs {needs}')
    _check_types(scene)
    path = Path(scene.robot_file)
    if not path.is_file():
        raise InvalidSetting("scene.robot_file", f"not found: {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as err:
        raise InvalidSetting("scene.robot_file", f"{path} is not a MuJoCo model: {_one_line(err)}") from None
    # Meshes and textures are found beside the file, wherever the scene is built from.
    spec.meshdir = str((path.parent / spec.meshdir).resolve())
    spec.texturedir = str((path.parent / spec.texturedir).resolve())
    x, y, yaw_deg = scene.base
    try:
        return arm_from_spec(
            "mjcf",
            spec,
            scene,
            tip_site=scene.tip_site,
            tip_radius=TIP_RADIUS if scene.tip_radius is None else scene.tip_radius,
            base=(x, y, math.radians(yaw_deg)),
            joints=scene.joints,
            home=scene.home,
            speeds=scene.joint_speeds,
            source=str(path),
        )
    except InvalidSetting as err:
        trap = _degrees_trap(spec, path) if err.key in ("scene.robot_file", "scene.home") else None  # reach, ranges
        raise err if trap is None else InvalidSetting(err.key, f"{err.text}; {trap}") from None


def _check_types(scene: Any) -> None:
    """Each `mjcf` key of the right kind (`InvalidSetting` naming the first that is not)."""
    for key in ("robot_file", "tip_site"):
        if not isinstance(getattr(scene, key), str):
            raise InvalidSetting(f"scene.{key}", f"must be a string, got {short(getattr(scene, key))}")
    _numbers(scene.base, 3, "scene.base")
    if scene.tip_radius is not None:
        _numbers([scene.tip_radius], 1, "scene.tip_radius")
    joints = scene.joints
    if joints is not None and not (isinstance(joints, (tuple, list)) and all(isinstance(j, str) for j in joints)):
        raise InvalidSetting("scene.joints", f"must be a list of joint names, got {short(joints)}")
    for key in ("home", "joint_speeds"):
        value = getattr(scene, key)
        if value is not None:
            _numbers(value, len(value) if isinstance(value, (tuple, list)) else -1, f"scene.{key}")


def _degrees_trap(spec: mujoco.MjSpec, path: Path) -> str | None:
    """What to tell a user whose file reads angles in degrees but whose ranges look like radians; None if not so."""
    hinges = [j for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE]
    ranged = [j for j in hinges if j.limited != mujoco.mjtLimited.mjLIMITED_FALSE and j.range[1] > j.range[0]]
    if not spec.compiler.degree or not ranged:
        return None
    if all(math.radians(j.range[1] - j.range[0]) < DEGREES_SPAN for j in ranged):
        first = ranged[0]
        lo, hi = first.range
        return (
            f"{path} reads its angles in degrees (MJCF's default), so its joint ranges are tiny "
            f"({first.name or 'the first joint'}: {lo:g} to {hi:g} deg = {math.radians(lo):.3f} to "
            f'{math.radians(hi):.3f} rad); if they are radians, add <compiler angle="radian"/> to the file'
        )
    return None


def arm_from_spec(
    name: str,
    spec: mujoco.MjSpec,
    scene: SceneLike,
    *,
    tip_site: str,
    tip_radius: float,
    base: tuple[float, float, float],
    joints: tuple[str, ...] | None = None,
    home: tuple[float, ...] | None = None,
    speeds: tuple[float, ...] | None = None,
    source: str = "the arm's model",
) -> Arm:
    """The arm in `spec` (a model of the arm, as a file would give it), standing at `base` = (x, y, yaw [rad])."""
    if not (isinstance(tip_radius, (int, float)) and 0.002 <= tip_radius <= 0.05):
        raise InvalidSetting("scene.tip_radius", f"must be a number from 0.002 to 0.05 m, got {tip_radius!r}")
    try:
        model = spec.compile()
    except Exception as err:
        raise InvalidSetting("scene.robot_file", f"{source} does not compile: {_one_line(err)}") from None
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, tip_site)
    if site < 0:
        sites = ", ".join(model.site(i).name for i in range(model.nsite)) or "none"
        raise InvalidSetting("scene.tip_site", f"{tip_site!r}: {source} has no such site (its sites: {sites})")
    chain = _chain(model, int(model.site_bodyid[site]))
    chosen = _chosen_joints(model, chain, joints, source, tip_site)
    ids = [model.joint(j).id for j in chosen]
    limits = np.array([model.jnt_range[j] if model.jnt_limited[j] else [-math.pi, math.pi] for j in ids], dtype=float)
    speeds_ = np.array(speeds if speeds is not None else [DEFAULT_SPEED] * len(ids), dtype=float)
    if speeds_.shape != (len(ids),) or not np.all(np.isfinite(speeds_)) or np.any(speeds_ <= 0):
        raise InvalidSetting("scene.joint_speeds", f"must be {len(ids)} positive numbers [rad/s], got {speeds}")
    home_ = _home(model, ids, limits, home)
    root = model.body(chain[0]).name
    x, y, yaw = base
    build = _ArmBuilder(
        spec,
        root,
        tuple(chosen),
        tuple(_torque(spec, model, j) for j in ids),
        limits,
        speeds_,
        base,
        model.body(int(model.site_bodyid[site])).name,
        model.site_pos[site].tolist(),
        tip_radius,
        scene.finger_friction,
    )
    arm = Arm(
        name=name,
        joints=tuple(PREFIX + j for j in chosen),
        limits=limits,
        speeds=speeds_,
        home=home_,
        ready=home_,
        pan=None,
        base=np.array([x, y, 0.0]),
        yaw=yaw,
        tip_site=PREFIX + tip_site,
        tip_radius=float(tip_radius),
        shoulder=np.array([x, y, 0.0]),
        length=np.inf,
        min_reach=0.0,
        max_reach=np.inf,
        build=build,
        base_body=PREFIX + root,
    )
    return _measured(arm, source)


def _chosen_joints(
    model: mujoco.MjModel, chain: list[int], joints: tuple[str, ...] | None, source: str, tip_site: str
) -> list[str]:
    """The arm's joints: `joints`, each a hinge on `chain` (the bodies from the base to the tip site), or every
    hinge on it; InvalidSetting naming the first that is not one, or where there are none."""
    hinges = [
        j
        for b in chain
        for j in range(model.njnt)
        if model.jnt_bodyid[j] == b and model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
    ]
    names = [model.joint(j).name for j in hinges]
    if joints is None:
        chosen = names
    else:
        chosen = list(joints)
        wrong = [j for j in chosen if j not in names]
        if wrong:
            raise InvalidSetting(
                "scene.joints",
                f"{wrong[0]!r} is not a hinge joint between the base and the tip site in {source} "
                f"(those are: {', '.join(names) or 'none'})",
            )
    if not chosen:
        raise InvalidSetting(
            "scene.robot_file", f"{source} has no hinge joints between the base of the arm and tip site {tip_site!r}"
        )
    if len(set(chosen)) != len(chosen) or any(not n for n in chosen):
        raise InvalidSetting("scene.joints", f"must name distinct, named hinge joints, got {chosen}")
    return chosen


@dataclasses.dataclass(frozen=True, eq=False)
class _ArmBuilder:
    """`Arm.build` of an arm from a spec: adds the arm, its tip and (colliding) its servos to a scene's spec."""

    spec: mujoco.MjSpec
    """The arm's own model."""
    root: str
    """The top body of its chain."""
    joints: tuple[str, ...]
    torques: tuple[float, ...]
    """Each joint's torque limit [N m]."""
    limits: np.ndarray
    speeds: np.ndarray
    base: tuple[float, float, float]
    """Where it stands: x, y [m], yaw [rad]."""
    tip_body: str
    tip_pos: list[float]
    tip_radius: float
    finger_friction: float

    def __call__(self, target: mujoco.MjSpec, collide: bool) -> None:
        arm = self.spec.copy()
        for element in [*arm.actuators, *arm.sensors, *arm.tendons, *arm.equalities, *arm.keys, *arm.excludes]:
            arm.delete(element)
        top = arm.body(self.root)
        kept = set(self.joints)
        for joint in top.find_all(mujoco.mjtObj.mjOBJ_JOINT):
            if joint.name not in kept:
                arm.delete(joint)
        for joint, torque in zip(self.joints, self.torques, strict=True):
            j = arm.joint(joint)
            j.damping = [SERVO_LAG * SERVO_STIFFNESS * torque, 0.0, 0.0]
            j.armature = max(j.armature, MIN_ARMATURE)
        for body in [top, *top.find_all(mujoco.mjtObj.mjOBJ_BODY)]:
            body.gravcomp = 1.0
        for geom in top.find_all(mujoco.mjtObj.mjOBJ_GEOM):
            if geom.contype or geom.conaffinity:
                geom.contype, geom.conaffinity = (ARM_BITS if collide else 0), 0
        x, y, yaw = self.base
        frame = target.worldbody.add_frame(pos=[x, y, 0.0], quat=yaw_quat(yaw))
        frame.attach_body(top, PREFIX, "")
        holder = target.body(PREFIX + self.tip_body)
        bits = (FINGER_BITS | ARM_BITS) if collide else 0
        add_tip(holder, self.finger_friction, bits, self.tip_pos, 1e-3, self.tip_radius)
        if not collide:
            return
        add_touch_sensor(target)
        for joint, torque, (lo, hi), speed in zip(self.joints, self.torques, self.limits, self.speeds, strict=True):
            add_servo(target, PREFIX + joint, SERVO_STIFFNESS * torque, torque, (float(lo), float(hi)), float(speed))


def _measured(arm: Arm, source: str) -> Arm:
    """`arm` with its pan joint, facing, shoulder and length from its kinematics, and its reach from IK."""
    model = arm.kinematic_model()
    data = mujoco.MjData(model)
    qpos = [model.joint(j).qposadr[0] for j in arm.joints]
    data.qpos[qpos] = arm.home
    mujoco.mj_kinematics(model, data)
    jids = [model.joint(j).id for j in arm.joints]
    anchors = np.array([data.xanchor[j] for j in jids])
    axes = np.array([data.xaxis[j] for j in jids])
    tip = data.site(arm.tip_site).xpos.copy()
    vertical = abs(axes[0][2]) > 1 - 1e-6
    pan, sign = (0, float(np.sign(axes[0][2]))) if vertical else (None, 1.0)
    shoulder_joint = 1 if vertical and len(jids) > 1 else 0
    points = [*anchors[shoulder_joint:], tip]
    length = float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(points)))
    facing = arm.yaw  # the base's yaw: where the arm faces, and where its reach is probed
    offset = tip[:2] - arm.base[:2]
    # The direction the tip points at home, which the pan joint's zero turns the arm to (the base's, if straight up).
    yaw = math.atan2(offset[1], offset[0]) if np.linalg.norm(offset) > 0.01 else facing
    arm = dataclasses.replace(
        arm, pan=pan, pan_sign=sign, yaw=yaw, shoulder=anchors[shoulder_joint].copy(), length=length
    )
    ik = ArmIK(arm)
    direction = np.array([math.cos(facing), math.sin(facing), 0.0])
    radii = np.arange(REACH_STEP, REACH_MAX + 1e-9, REACH_STEP)
    height = np.array([0.0, 0.0, REACH_HEIGHT])
    reached = [float(r) for r in radii if ik.solve(arm.base + height + r * direction) is not None]
    if not reached:
        raise InvalidSetting(
            "scene.robot_file", f"{source}: the arm's tip cannot reach the table: at the given base, no point on it"
        )
    low, high = round(max(min(reached), _footprint(model, arm)) + REACH_INSET, 3), round(max(reached) - REACH_INSET, 3)
    if low >= high:
        raise InvalidSetting(
            "scene.robot_file",
            f"{source}: the arm's tip cannot reach the table far enough: it reaches it only from "
            f"{min(reached):.2f} to {max(reached):.2f} m from its base",
        )
    return dataclasses.replace(arm, min_reach=low, max_reach=high)


def _footprint(model: mujoco.MjModel, arm: Arm) -> float:
    """How far the arm's fixed parts (its base) reach out from where it stands, horizontally [m]."""
    first = min(model.jnt_bodyid[model.joint(j).id] for j in arm.joints)
    fixed = [b for b in range(1, model.nbody) if first not in _chain(model, b)]  # none of the joints moves them
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    reach = [
        float(np.linalg.norm(data.geom_xpos[g][:2] - arm.base[:2]) + model.geom_rbound[g])
        for g in range(model.ngeom)
        if model.geom_bodyid[g] in fixed
    ]
    return max(reach, default=0.0)


def _chain(model: mujoco.MjModel, body: int) -> list[int]:
    """The bodies from the top of `body`'s chain (a child of the world) down to `body`."""
    chain = [body]
    while model.body_parentid[chain[0]] != 0:
        chain.insert(0, int(model.body_parentid[chain[0]]))
    return chain


def _torque(spec: mujoco.MjSpec, model: mujoco.MjModel, joint: int) -> float:
    if model.jnt_actfrclimited[joint]:
        return float(max(abs(model.jnt_actfrcrange[joint][0]), abs(model.jnt_actfrcrange[joint][1])))
    for act in range(model.nu):
        on_joint = model.actuator_trntype[act] == mujoco.mjtTrn.mjTRN_JOINT and model.actuator_trnid[act][0] == joint
        if on_joint and model.actuator_forcelimited[act]:
            return float(max(abs(model.actuator_forcerange[act][0]), abs(model.actuator_forcerange[act][1])))
    return DEFAULT_TORQUE


def _home(model: mujoco.MjModel, joints: list[int], limits: np.ndarray, home: Any) -> np.ndarray:
    if home is not None:
        q = np.array(home, dtype=float)
        if q.shape != (len(joints),) or not np.all(np.isfinite(q)):
            raise InvalidSetting("scene.home", f"must be {len(joints)} joint angles [rad], got {list(home)}")
        if np.any(q < limits[:, 0]) or np.any(q > limits[:, 1]):
            raise InvalidSetting("scene.home", f"{list(home)} is outside the joint ranges {limits.tolist()}")
        return q
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    qpos = model.key_qpos[key] if key >= 0 else model.qpos0
    q = np.array([qpos[model.jnt_qposadr[j]] for j in joints], dtype=float)
    return np.clip(q, limits[:, 0], limits[:, 1])


def _numbers(value: Any, n: int, name: str) -> list[float]:
    ok = isinstance(value, (list, tuple)) and len(value) == n
    if not ok or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        raise InvalidSetting(name, f"must be {'a list of' if n < 0 else n} finite numbers, got {short(value)}")
    return [float(v) for v in value]


def _one_line(err: Exception) -> str:
    """MuJoCo's message on one line: its first line alone can be a bare heading ("XML parse error 6:")."""
    return " ".join(line.strip() for line in str(err).splitlines() if line.strip()) or type(err).__name__
