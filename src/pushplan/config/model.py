"""The forward model a plan is made with: what predicts a push (`[model]` in a problem file)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pushplan.config.checks import _number, _positive
from pushplan.errors import InvalidSetting

ModelKind = Literal["mujoco", "planar"]


@dataclass(frozen=True)
class ModelConfig:
    """Which model predicts what a push does, and the planar model's numbers.

    - `mujoco` (the default): the scene simulated in 3D ([scene]: friction, masses, the robot's links), tipping
      and toppling included; every planner but `planar` plans with it.
    - `planar`: a world where nothing lifts (gym-pusht's Push-T, a pusher on a gantry): the object slides on the
      face it lies on as modelled (its body frame's z up), a disc of `radius` pushes it along horizontal lines
      and travels round it in the plane between pushes. The push is predicted quasi-statically (Lynch and
      Mason's limit surface in Lee and Cutkosky's ellipsoidal form, Coulomb `friction` at the disc), thousands
      of times cheaper than a simulation; its footprint is the object's convex parts seen from above, its
      centre of mass the object's (`scene.com_offset` moves it). The `planar` planner plans with it.
    """

    kind: ModelKind = "mujoco"
    radius: float = 0.015
    """planar: the disc's radius [m] (gym-pusht's agent: 15 mm)."""
    disc: tuple[float, float] | None = None
    """planar: where the disc's centre starts, x, y [m]; None: 3 cm clear of the object, on its -y side."""
    arena: tuple[float, float, float, float] | None = None
    """planar: the walls' inner faces x0, y0, x1, y1 [m] (the disc and the object stay inside); None: the
    scene's workspace."""
    friction: float = 0.0
    """planar: the disc-object friction coefficient (0: frictionless, as gym-pusht's contacts)."""
    gyration: float | None = None
    """planar: the object's radius of gyration about its centre of mass [m], the limit surface's c; None: a
    uniform solid's (gym-pusht's T: 54.8 mm, sqrt of its moment 3000 mm^2 per unit mass)."""


def validate_model(model: ModelConfig) -> None:
    """Check the plain values; raise InvalidSetting naming the bad one."""
    if model.kind not in ("mujoco", "planar"):
        raise InvalidSetting("model.kind", f"must be mujoco or planar, got {model.kind!r}")
    _positive("model.radius", model.radius, upper=0.5)
    _positive("model.friction", model.friction, upper=5.0, allow_zero=True)
    if model.gyration is not None:
        _positive("model.gyration", model.gyration, upper=1.0)
    for key, n in (("disc", 2), ("arena", 4)):
        value = getattr(model, key)
        if value is not None and not (isinstance(value, tuple) and len(value) == n and all(map(_number, value))):
            raise InvalidSetting(f"model.{key}", f"must be {n} finite numbers [m], got {value!r}")
    if model.arena is not None and not (model.arena[0] < model.arena[2] and model.arena[1] < model.arena[3]):
        raise InvalidSetting("model.arena", f"must be x0, y0, x1, y1 with x0 < x1 and y0 < y1, got {model.arena!r}")
