"""The robots by name: one line per robot. `robot_for(scene)` makes the scene's, once.

Problem validation, RANDOM STATE, the World and plan.json all reach the robot through
here, so nothing outside `pushplan.robots` needs to know which robot it is. A robot's
module (and MuJoCo with it) is imported when a scene first asks for that robot.
"""

from __future__ import annotations

import functools
import importlib
from typing import TYPE_CHECKING, Literal, get_args

from pushplan.errors import InvalidSetting, PushplanError

if TYPE_CHECKING:
    from pushplan.robots.base import Robot, SceneLike

ROBOTS: dict[str, str] = {
    "finger": "pushplan.robots.finger:Finger",
    "katana": "pushplan.robots.katana:katana",
    "panda": "pushplan.robots.panda:panda",
    "mjcf": "pushplan.robots.mjcf:mjcf_arm",
}
"""Each robot's maker, `module:name`: a function from the scene to a `Robot`."""
RobotName = Literal["finger", "katana", "panda", "mjcf"]
assert tuple(ROBOTS) == get_args(RobotName)
KEYS: dict[str, tuple[str, ...]] = {
    "mjcf": ("robot_file", "tip_site", "tip_radius", "base", "joints", "home", "joint_speeds"),
}
"""The scene keys only some robot reads (the others leave them unset)."""


@functools.lru_cache(maxsize=32)
def robot_for(scene: SceneLike) -> Robot:
    """The scene's robot (made on first use; a `PushplanError` for a robot that cannot be made)."""
    if scene.robot not in ROBOTS:
        raise PushplanError(f"unknown robot {scene.robot!r}; choose {', '.join(ROBOTS)}")
    for name, keys in KEYS.items():
        given = [key for key in keys if getattr(scene, key, None) is not None]
        if given and name != scene.robot:
            raise InvalidSetting(f"scene.{given[0]}", f'is a setting of robot = "{name}", not of {scene.robot}')
    module, _, maker = ROBOTS[scene.robot].partition(":")
    return getattr(importlib.import_module(module), maker)(scene)
