"""The robots by name: one line per robot. `robot_for(scene)` makes the scene's, once.

Problem validation, RANDOM STATE, the World and plan.json all reach the robot through
here, so nothing outside `pushplan.robots` needs to know which robot it is.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Literal

from pushplan.robots.base import Robot, SceneLike
from pushplan.robots.finger import Finger
from pushplan.robots.katana import katana
from pushplan.robots.mjcf import mjcf_arm
from pushplan.robots.panda import panda

ROBOTS: dict[str, Callable[[SceneLike], Robot]] = {
    "finger": Finger,
    "katana": katana,
    "panda": panda,
    "mjcf": mjcf_arm,
}
RobotName = Literal["finger", "katana", "panda", "mjcf"]


@functools.lru_cache(maxsize=32)
def robot_for(scene: SceneLike) -> Robot:
    """The scene's robot (made on first use; a `PushplanError` for a robot that cannot be made)."""
    return ROBOTS[scene.robot](scene)
