"""The robots by name: one line per robot. `robot_for(scene)` makes the scene's, once.

Problem validation, RANDOM STATE, the World and plan.json all reach the robot through
here, so nothing outside `pushplan.robots` needs to know which robot it is.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Literal

from pushplan.errors import InvalidSetting, PushplanError
from pushplan.robots.base import Robot, SceneLike
from pushplan.robots.finger import Finger
from pushplan.robots.katana import katana
from pushplan.robots.mjcf import MJCF_KEYS, mjcf_arm
from pushplan.robots.panda import panda

ROBOTS: dict[str, Callable[[SceneLike], Robot]] = {
    "finger": Finger,
    "katana": katana,
    "panda": panda,
    "mjcf": mjcf_arm,
}
RobotName = Literal["finger", "katana", "panda", "mjcf"]
KEYS: dict[str, tuple[str, ...]] = {"mjcf": MJCF_KEYS}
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
    return ROBOTS[scene.robot](scene)
