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

    def draw(self, rng: np.random.Generator, movable: int = 0) -> Factors:
        """One random real world within the ranges, for a scene with `movable` movable obstacles.

        A movable obstacle is another object, of a material as uncertain as the pushed one's: each
        gets factors of its own (`Factors.obstacles`, in the scene's order), from a generator spawned
        off `rng` (`Generator.spawn`), which does not advance it: the object's factors, and every later
        draw from `rng` (a robust planner's next copy, its next target), are the same with or without them.
        """
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        angle = rng.uniform(0.0, 2 * np.pi)
        friction = float(rng.uniform(1 - self.friction, 1 + self.friction))
        finger_friction = float(rng.uniform(1 - self.friction, 1 + self.friction))
        mass = float(rng.uniform(1 - self.mass, 1 + self.mass))
        com_shift = (direction * self.com * rng.random() ** (1 / 3)).tolist()
        start_shift = (self.pose * math.sqrt(rng.random()) * np.array([math.cos(angle), math.sin(angle)])).tolist()
        start_yaw = float(rng.uniform(-self.pose, self.pose))
        obstacles = ()
        if movable:
            own = rng.spawn(1)[0]
            obstacles = tuple(
                ObstacleFactors(
                    float(own.uniform(1 - self.friction, 1 + self.friction)),
                    float(own.uniform(1 - self.mass, 1 + self.mass)),
                )
                for _ in range(movable)
            )
        return Factors(friction, finger_friction, mass, tuple(com_shift), tuple(start_shift), start_yaw, obstacles)


@dataclass(frozen=True)
class ObstacleFactors:
    """One movable obstacle's drawn factors: its friction's and its mass's, relative to the model's."""

    friction: float
    mass: float


@dataclass(frozen=True)
class Factors:
    """One drawn real world (`Perturbation.draw`): how it differs from the model (`Factors()`: not at all)."""

    friction: float = 1.0
    """The table's friction under the object, as a factor of the model's."""
    finger_friction: float = 1.0
    """The finger's friction, as a factor of the model's."""
    mass: float = 1.0
    """The object's mass, as a factor of the model's."""
    com_shift: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """How far the centre of mass moves [m]."""
    start_shift: tuple[float, float] = (0.0, 0.0)
    """How far the start moves in the plane [m] ..."""
    start_yaw: float = 0.0
    """... and turns about the vertical [rad]."""
    obstacles: tuple[ObstacleFactors, ...] = ()
    """Each movable obstacle's own factors, in the scene's order."""

    def to_dict(self) -> dict[str, Any]:
        """The factors as records and reports hold them (the key `obstacles` left out where there are none)."""
        out = {
            "friction": self.friction,
            "finger_friction": self.finger_friction,
            "mass": self.mass,
            "com_shift": list(self.com_shift),
            "start_shift": list(self.start_shift),
            "start_yaw": self.start_yaw,
        }
        if self.obstacles:
            out["obstacles"] = [dataclasses.asdict(o) for o in self.obstacles]
        return out

    def text(self) -> str:
        """The factors for people: `friction x0.735, finger friction x1.052, ...`."""
        com = ", ".join(f"{v * 1000:+.1f}" for v in self.com_shift)
        shift = ", ".join(f"{v * 1000:+.1f}" for v in self.start_shift)
        return (
            f"friction x{self.friction:.3f}, finger friction x{self.finger_friction:.3f}, "
            f"mass x{self.mass:.3f}, centre of mass moved ({com}) mm, start moved ({shift}) mm and turned "
            f"{math.degrees(self.start_yaw):+.2f} deg"
        )


def movable_com(scene: SceneConfig) -> SceneConfig:
    """`scene`, with a centre of mass that `World.perturb_inplace` can move (`com_offset` [0, 0, 0] if it has none)."""
    return scene if scene.com_offset is not None else dataclasses.replace(scene, com_offset=(0.0, 0.0, 0.0))


def real_world(scene: SceneConfig, factors: Factors) -> World:
    """A World whose physics is perturbed by `factors` (from `Perturbation.draw`)."""
    world = World(movable_com(scene) if np.any(factors.com_shift) else scene)  # no shift: the model itself
    world.perturb_inplace(
        factors.friction,
        factors.finger_friction,
        factors.mass,
        np.array(factors.com_shift),
        obstacle_friction=[f.friction for f in factors.obstacles],
        obstacle_mass=[f.mass for f in factors.obstacles],
    )
    return world


def displaced(pose: Pose, factors: Factors) -> Pose:
    """`pose` moved by the drawn start shift and turned by the drawn yaw about the vertical."""
    out = np.array(pose, dtype=float)
    out[:2] += factors.start_shift
    out[3:] = quat_mul(yaw_quat(factors.start_yaw), out[3:])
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


def drawn_world(problem: Problem, perturbation: Perturbation, seed: int, trial: int) -> tuple[World, Factors]:
    """Trial `trial`'s "real" world for `problem` (seed `seed`): perturbed, the object settled at its displaced start.

    The draw is made from `numpy.random.default_rng([seed, trial])`: `execute` and
    `robot-sim` with the same seed make the same worlds.
    """
    world, start, factors = drawn_model(problem, perturbation, seed, trial)
    world.settle_at(start, problem.planner.settle_time)
    return world, factors


def drawn_model(problem: Problem, perturbation: Perturbation, seed: int, trial: int) -> tuple[World, Pose, Factors]:
    """`drawn_world`'s draw before settling: the perturbed World, the displaced start pose `(7,)`, the factors.

    Another engine's table (`pushplan.execution.tables.pybullet`) builds its scene from this World's model
    and settles the object at that pose itself.
    """
    movable = sum(o.movable for o in problem.scene.obstacles)
    factors = perturbation.draw(np.random.default_rng([seed, trial]), movable)
    world = real_world(problem.scene, factors)
    return world, displaced(world.placement_pose(problem.start), factors), factors
