"""Perturbations: how a real world differs from the planner's model, and worlds that differ so."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pushplan.config.problem import Problem
from pushplan.config.scene import SceneConfig
from pushplan.errors import PushplanError
from pushplan.geometry.poses import Pose, quat_mul, yaw_quat
from pushplan.sim.world import World


@dataclass(frozen=True)
class Perturbation:
    """How far a real world may differ from the model: relative ranges and radii."""

    friction: float = 0.0
    """Friction coefficients are scaled by factors drawn from [1 - friction, 1 + friction]: the table's under
    the object, the finger's, and each movable obstacle's own."""
    mass: float = 0.0
    """The object's mass is scaled by a factor drawn from [1 - mass, 1 + mass], each movable obstacle's by one
    of its own."""
    com: float = 0.0
    """The centre of mass moves by up to this [m], in a direction drawn at random."""
    pose: float = 0.0
    """The start position moves by up to this [m], and the start yaw by up to this [rad]."""

    @classmethod
    def parse(cls, text: str) -> Perturbation:
        """Parse `friction=0.3,mass=0.2,com=0.01,pose=0.005` (any subset)."""
        values: dict[str, float] = {}
        names = [f.name for f in dataclasses.fields(cls)]
        for item in filter(None, (part.strip() for part in text.split(","))):
            name, sep, value = item.partition("=")
            if not sep or name.strip() not in names:
                raise PushplanError(
                    f"--perturb takes NAME=VALUE items with NAME one of {', '.join(names)}, got {item!r}"
                )
            try:
                values[name.strip()] = float(value)
            except ValueError:
                raise PushplanError(f"--perturb {name.strip()} must be a number, got {value!r}") from None
        return cls(**values).validated()

    @classmethod
    def of_planner(cls, cfg: Any) -> Perturbation:
        """The ranges of a PlannerConfig's robust scoring."""
        return cls(cfg.robust_friction, cfg.robust_mass, cfg.robust_com, cfg.robust_pose)

    def validated(self) -> Perturbation:
        limits = {"friction": 0.9, "mass": 0.9, "com": 0.05, "pose": 0.05}
        for name, upper in limits.items():
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and 0.0 <= value <= upper):
                raise PushplanError(f"perturbation {name} must be a number from 0 to {upper}, got {value!r}")
        return self

    def draw(self, rng: np.random.Generator, movable: int = 0) -> dict[str, Any]:
        """One random real world within the ranges, for a scene with `movable` movable obstacles.

        A movable obstacle is another object, of a material as uncertain as the pushed one's: each
        gets factors of its own (`obstacles`: one {friction, mass} per movable obstacle, in the scene's
        order; the key left out where there are none), from a generator spawned off `rng`
        (`Generator.spawn`), which does not advance it: the object's factors, and every later draw
        from `rng` (a robust planner's next copy, its next target), are the same with or without them.
        """
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        angle = rng.uniform(0.0, 2 * np.pi)
        factors = {
            "friction": float(rng.uniform(1 - self.friction, 1 + self.friction)),
            "finger_friction": float(rng.uniform(1 - self.friction, 1 + self.friction)),
            "mass": float(rng.uniform(1 - self.mass, 1 + self.mass)),
            "com_shift": (direction * self.com * rng.random() ** (1 / 3)).tolist(),
            "start_shift": (
                self.pose * math.sqrt(rng.random()) * np.array([math.cos(angle), math.sin(angle)])
            ).tolist(),
            "start_yaw": float(rng.uniform(-self.pose, self.pose)),
        }
        if movable:
            own = rng.spawn(1)[0]
            factors["obstacles"] = [
                {
                    "friction": float(own.uniform(1 - self.friction, 1 + self.friction)),
                    "mass": float(own.uniform(1 - self.mass, 1 + self.mass)),
                }
                for _ in range(movable)
            ]
        return factors


def movable_com(scene: SceneConfig) -> SceneConfig:
    """`scene`, with a centre of mass that `World.perturb_inplace` can move (`com_offset` [0, 0, 0] if it has none)."""
    return scene if scene.com_offset is not None else dataclasses.replace(scene, com_offset=(0.0, 0.0, 0.0))


def real_world(scene: SceneConfig, factors: dict[str, Any]) -> World:
    """A World whose physics is perturbed by `factors` (from `Perturbation.draw`)."""
    world = World(movable_com(scene) if np.any(factors["com_shift"]) else scene)  # no shift: the model itself
    obstacles = factors.get("obstacles", [])
    world.perturb_inplace(
        factors["friction"],
        factors["finger_friction"],
        factors["mass"],
        np.array(factors["com_shift"]),
        obstacle_friction=[f["friction"] for f in obstacles],
        obstacle_mass=[f["mass"] for f in obstacles],
    )
    return world


def displaced(pose: Pose, factors: dict[str, Any]) -> Pose:
    """`pose` moved by the drawn start shift and turned by the drawn yaw about the vertical."""
    out = np.array(pose, dtype=float)
    out[:2] += factors["start_shift"]
    out[3:] = quat_mul(yaw_quat(factors["start_yaw"]), out[3:])
    return out


def world_name(perturbation: Perturbation, seed: int, trial: int) -> str:
    """Which physics trial `trial`'s world (`drawn_world`) has, as records name it (`execute --record`): the model's
    own when neither friction, mass nor the centre of mass is perturbed (a moved start changes no physics), else
    one of its own, named by the ranges, the seed and the trial."""
    physics = {"friction": perturbation.friction, "mass": perturbation.mass, "com": perturbation.com}
    if not any(physics.values()):
        return "the model"
    ranges = ",".join(f"{name}={value:g}" for name, value in physics.items() if value)
    return f"perturbed {ranges} seed {seed} trial {trial}"


def factors_text(factors: dict[str, Any]) -> str:
    """A drawn world's factors (`Perturbation.draw`) for people: `friction x0.735, finger friction x1.052, ...`."""
    com = ", ".join(f"{v * 1000:+.1f}" for v in factors["com_shift"])
    shift = ", ".join(f"{v * 1000:+.1f}" for v in factors["start_shift"])
    return (
        f"friction x{factors['friction']:.3f}, finger friction x{factors['finger_friction']:.3f}, "
        f"mass x{factors['mass']:.3f}, centre of mass moved ({com}) mm, start moved ({shift}) mm and turned "
        f"{math.degrees(factors['start_yaw']):+.2f} deg"
    )


def drawn_world(problem: Problem, perturbation: Perturbation, seed: int, trial: int) -> tuple[World, dict[str, Any]]:
    """Trial `trial`'s "real" world for `problem` (seed `seed`): perturbed, the object settled at its displaced start.

    The draw is made from `numpy.random.default_rng([seed, trial])`: `execute` and
    `robot-sim` with the same seed make the same worlds.
    """
    world, start, factors = drawn_model(problem, perturbation, seed, trial)
    world.settle_at(start, problem.planner.settle_time)
    return world, factors


def drawn_model(
    problem: Problem, perturbation: Perturbation, seed: int, trial: int
) -> tuple[World, Pose, dict[str, Any]]:
    """`drawn_world`'s draw before settling: the perturbed World, the displaced start pose `(7,)`, the factors.

    Another engine's table (`pushplan.execution.tables.pybullet`) builds its scene from this World's model
    and settles the object at that pose itself.
    """
    movable = sum(o.movable for o in problem.scene.obstacles)
    factors = perturbation.draw(np.random.default_rng([seed, trial]), movable)
    world = real_world(problem.scene, factors)
    return world, displaced(world.placement_pose(problem.start), factors), factors
