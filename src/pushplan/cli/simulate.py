"""`pushplan simulate`: one straight finger push, and what it did to the object."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import numpy as np
import tyro

from pushplan.cli.common import naming, pose_text, validated
from pushplan.config.planner import PlannerConfig
from pushplan.config.problem import Placement, Problem
from pushplan.config.scene import SceneConfig
from pushplan.errors import PushplanError
from pushplan.sim.kinds import ObjectKind

if TYPE_CHECKING:
    from pushplan.actions.pushes import PushedOnce

SIMULATE_FLAGS = {
    "planner.push_speed": "--speed",
    "scene.friction": "--friction",
    "scene.size": "--size",
    "scene.object": "--object",
    "scene.mesh": "--mesh",
    "scene.scale": "--scale",
    "start.face": "--face",
    "goal.face": "--face",
}
"""The problem settings `simulate` takes, by the flags that set them."""


def simulate(
    push: Annotated[str, tyro.conf.arg(metavar="X0,Y0,Z0:X1,Y1,Z1")],
    object: Annotated[
        ObjectKind | None, tyro.conf.arg(help_behavior_hint="(default: polyflap; mesh with --mesh)")
    ] = None,
    mesh: Path | None = None,
    scale: Annotated[float | None, tyro.conf.arg(help_behavior_hint="(default: 1)")] = None,
    size: Annotated[str | None, tyro.conf.arg(metavar="SX,SY,SZ", help_behavior_hint="(default: the object's)")] = None,
    friction: float = SceneConfig.friction,
    face: Annotated[str | None, tyro.conf.arg(help_behavior_hint="(default: the object's first stable face)")] = None,
    speed: float = PlannerConfig.push_speed,
    problem: Path | None = None,
    json_output: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> int:
    """Simulate one straight finger push on an object at rest at the origin, and print what it did.

    With --problem, the object is the problem's, at rest at its start among its obstacles
    (--object, --mesh, --scale, --size, --friction and --face do not apply).

    Args:
        push: The finger centre's line, from X0,Y0,Z0 to X1,Y1,Z1 (world frame, metres; table top at z = 0).
        object: The object, at rest with its centre above x = y = 0, yaw 0.
        mesh: A mesh object's OBJ or STL file (object mesh; its mass: density 500 kg/m^3 times its volume).
        scale: The mesh's scale: file units times this are metres.
        size: Full extents [m] (polyflap: flange length, width, thickness; cylinder: diameter, diameter, height).
        friction: Object-table friction coefficient.
        face: The face it rests on.
        speed: Finger speed [m/s].
        problem: A TOML problem file: its scene (obstacles too) and start placement, pushed by the finger.
        json_output: Print the outcome as one JSON object (full precision) instead of a summary.
    """
    from pushplan.actions.pushes import Push, push_once

    if problem is not None:
        prob = _fingered(Problem.load(problem), speed)
    else:
        scene = SceneConfig(
            object=object or ("mesh" if mesh is not None else "polyflap"),
            size=tuple(_numbers(size, 3, "--size").tolist()) if size else None,
            friction=friction,
            mesh=None if mesh is None else str(mesh),
            scale=scale,
        )
        at_origin = Placement(0.0, 0.0, 0.0, face)
        planner = dataclasses.replace(PlannerConfig(), push_speed=speed)
        prob = validated(Problem(scene=scene, planner=planner, start=at_origin, goal=at_origin), SIMULATE_FLAGS)
    ends = push.split(":")
    if len(ends) != 2:
        raise PushplanError(f"--push must be X0,Y0,Z0:X1,Y1,Z1, got {push!r}")
    line = Push(_numbers(ends[0], 3, "--push start"), _numbers(ends[1], 3, "--push end"), speed)
    with naming({}, problem):  # an obstacle over the start is found once the model is built
        pushed = push_once(prob, line)
    print(_said(prob.scene.object, pushed, json_output))
    return 0


def _said(object: str, pushed: PushedOnce, json_output: bool) -> str:
    """What the push did to `object`: one JSON object (full precision), or one line for people."""
    from pushplan.geometry.poses import rotation_error_deg, translation_error

    moved_m = float(translation_error(pushed.after, pushed.before))
    turned_deg = float(rotation_error_deg(pushed.after, pushed.before))
    where = pose_text(pushed.after, pushed.resting_face)
    if json_output:
        obstacles = {} if pushed.obstacle_poses is None else {"obstacle_poses": pushed.obstacle_poses.tolist()}
        return json.dumps(
            {
                "pose": pushed.after.tolist(),
                "translation_m": moved_m,
                "rotation_deg": turned_deg,
                "resting_face": pushed.resting_face,
                "at_rest": pushed.at_rest,
                "touched": pushed.touched,
                **obstacles,
            }
        )
    if not pushed.touched:
        return f"the push never touched the {object} (its line passes it by): it rests where it was, {where}"
    rest = "at rest" if pushed.at_rest else "still moving after the settle time"
    return f"the {object} moved {moved_m * 100:.2f} cm and turned {turned_deg:.1f} deg; it ends {where}, {rest}"


def _fingered(loaded: Problem, speed: float) -> Problem:
    """`loaded` pushed by the finger at `speed` (the arm's own keys, e.g. mjcf's robot_file, set aside), checked."""
    from pushplan.robots.registry import KEYS

    arm_keys = {key: None for keys in KEYS.values() for key in keys}
    scene = dataclasses.replace(loaded.scene, robot="finger", **arm_keys)
    planner = dataclasses.replace(loaded.planner, push_speed=speed)
    return dataclasses.replace(loaded, scene=scene, planner=planner).validated()


def _numbers(text: str, n: int, name: str) -> np.ndarray:
    """`n` finite comma-separated numbers; PushplanError naming the flag `name` if `text` is not that."""
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise PushplanError(f"{name} must be {n} comma-separated numbers, got {text!r}") from None
    if values.shape != (n,) or not np.all(np.isfinite(values)):
        raise PushplanError(f"{name} must be {n} finite comma-separated numbers, got {text!r}")
    return values
