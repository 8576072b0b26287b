"""Push-T (gym-pusht 0.1.8, the benchmark of Chi et al.'s Diffusion Policy) as a planar table.

The facts pushplan uses, as gym-pusht builds its world (pixels, 1 px = 1 mm; pushplan's table frame puts the
arena's (256, 256) px at the origin, in metres, x right and y up as pymunk's physics sees them):
- the T (`add_tee`, scale 30): two polygons in its body frame, the bar (-60, 0) (60, 0) (60, 30) (-60, 30) and
  the stem (-15, 30) (15, 30) (15, 120) (-15, 120) [mm]; mass 1, moment 3000 [g mm^2 in its units] (the bar's
  moment about the frame's origin counted twice, as gym-pusht sums it), so the radius of gyration is
  sqrt(3000) = 54.8 mm; its centre of gravity is set to the mean of the two polygons' centroids, (0, 45) mm (the
  area's centroid is (0, 40.7)). The observation's block x, y is the body frame's origin, its angle the frame's.
- the agent: a kinematic disc of radius 15 mm driven towards the action (a target point) by PD control,
  k_p = 100, k_v = 20, in 10 substeps of 0.01 s per `step` (10 Hz); no lifting.
- physics: gravity 0 and space damping 0 (a body keeps no velocity from one step to the next, so the T moves
  only while it is pushed); every shape keeps pymunk's friction 0 (contact is frictionless).
- the arena: walls at 5 and 506 px; the goal pose (256, 256, pi/4); success (`is_success`): the T covers more
  than 95% of the goal's area. `reset(seed=k)` draws the agent in [50, 450)^2 px, the T's position in
  [100, 400)^2 px and its angle in [-pi, pi). Evaluations stop at 300 steps.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from pushplan.planar import require_pusht
from pushplan.planar.model import PlanarModel, PlanarParams
from pushplan.planar.planner import PlanarConfig, PlanarPlanner, Stroke
from pushplan.planar.shape import Footprint, pose2d, pose3d
from pushplan.planar.travel import Travel

MM = 1e-3
ORIGIN_PX = 256.0
"""The arena's point at pushplan's table origin [px]."""
BAR_MM = ((-60, 0), (60, 0), (60, 30), (-60, 30))
STEM_MM = ((-15, 30), (15, 30), (15, 120), (-15, 120))
COG_MM = (0.0, 45.0)
MOMENT = 3000.0
"""The T's moment of inertia over its mass [mm^2], as gym-pusht gives its body."""
AGENT_RADIUS_M = 0.015
ARENA_M = ((7 - ORIGIN_PX) * MM, (7 - ORIGIN_PX) * MM, (504 - ORIGIN_PX) * MM, (504 - ORIGIN_PX) * MM)
"""The walls' inner faces, (x0, y0, x1, y1) [m]: segments from 5 to 506 px, of radius 2 px."""
GOAL = np.array([0.0, 0.0, math.pi / 4])
"""gym-pusht's goal pose (256, 256, pi/4) in the table frame."""
SUCCESS_COVERAGE = 0.95
MAX_STEPS = 300
CONTROL_DT = 0.1
"""One env step [s]."""
TRAVEL_SPEED = 0.3
"""How fast the disc's target moves along a travel [m/s] ..."""
PUSH_SPEED = 0.15
"""... and along a push's line."""
SETTLE_M = 3e-4
"""The disc has arrived once within this of its target [m] ..."""
SETTLE_STEPS = 6
"""... or after this many steps of waiting for it."""
CORNER_M = 0.02
"""At a corner of its travel the agent need only come this near [m] before it goes on."""


def t_footprint() -> Footprint:
    """The T as gym-pusht's physics has it: its polygons, its centre of gravity and its moment."""
    polygons = tuple(np.asarray(p, dtype=float) * MM for p in (BAR_MM, STEM_MM))
    return Footprint(polygons, np.asarray(COG_MM) * MM, math.sqrt(MOMENT) * MM)


def uniform_t_footprint() -> Footprint:
    """The T as a uniform solid would be: turning about its area's centroid, its own radius of gyration."""
    from pushplan.planar.shape import polygons_footprint

    return polygons_footprint([[list(v) for v in np.asarray(p) * MM] for p in (BAR_MM, STEM_MM)])


def to_table(pixels: Any) -> np.ndarray:
    """gym-pusht pixel coordinates `(..., 2)` as table metres."""
    return (np.asarray(pixels, dtype=float) - ORIGIN_PX) * MM


def to_pixels(metres: Any) -> np.ndarray:
    return np.asarray(metres, dtype=float) / MM + ORIGIN_PX


def make_env() -> Any:
    """gym-pusht's env (state observations), or one line saying how to install it."""
    require_pusht()
    import gymnasium as gym

    return gym.make("gym_pusht/PushT-v0", obs_type="state").unwrapped


def planner_for(footprint: Footprint | None = None, params: PlanarParams | None = None, **config: Any) -> PlanarPlanner:
    """A planner for Push-T's goal on the planar model of `footprint` (default: gym-pusht's T)."""
    fp = footprint or t_footprint()
    model = PlanarModel(fp, AGENT_RADIUS_M, params)
    return PlanarPlanner(model, Travel(fp, AGENT_RADIUS_M, ARENA_M), GOAL.copy(), PlanarConfig(**config))


class PushTTable:
    """gym-pusht's env as a planar table: observe its T and agent, perform strokes by stepping its agent.

    The agent's target moves along the stroke's travel at `TRAVEL_SPEED` and along its line at `PUSH_SPEED`, one
    point per env step; at the line's start and end it waits for the agent to arrive (the PD controller lags its
    target), so the disc's centre follows the planned line. It stops at the env's success or at `max_steps`.
    """

    def __init__(self, env: Any, *, max_steps: int = MAX_STEPS, record: list | None = None) -> None:
        self.env = env
        self.max_steps = max_steps
        self.steps = 0
        self.succeeded = False
        self.coverage = 0.0
        self.max_coverage = 0.0
        self.record = record
        """If a list, each stroke's row is appended to it: the T's pose before and after, the agent's path (its
        centre after each env step) and the stroke's line."""

    @classmethod
    def reset(cls, seed: int, **kwargs: Any) -> PushTTable:
        env = make_env()
        env.reset(seed=seed)
        table = cls(env, **kwargs)
        table.coverage = table.max_coverage = float(env._get_coverage())
        table.succeeded = table.coverage > SUCCESS_COVERAGE
        return table

    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        """The T's planar pose and the agent's centre, the pose as its 3D form gives it back (`shape.pose2d`):
        in process as through the protocol, whose messages carry the 3D form, the same numbers."""
        pose, agent = self.observe3d()
        return pose2d(pose), agent

    def observe3d(self) -> tuple[np.ndarray, np.ndarray]:
        """The T's pose lying flat, `(7,)`, and the agent's centre `(2,)`."""
        block, agent = self.env.block, self.env.agent
        pose = np.array([*to_table(tuple(block.position)), float(block.angle)])
        return pose3d(pose, 0.0), to_table(tuple(agent.position))

    @property
    def time(self) -> float:
        """The env's clock [s]: its steps so far at 10 Hz."""
        return self.steps * CONTROL_DT

    @property
    def done(self) -> bool:
        return self.succeeded or self.steps >= self.max_steps

    def perform(self, stroke: Stroke) -> None:
        before, _ = self.observe()
        path = [self.observe()[1]]
        for a, b in itertools.pairwise(stroke.travel):
            # The agent lags its target (6 cm at the travel's speed): it would cut the corners round the T.
            self._follow(a, b, TRAVEL_SPEED, path)
            self._arrive(b, path, within=CORNER_M)
        self._arrive(stroke.start, path)
        self._follow(stroke.start, stroke.end, PUSH_SPEED, path)
        self._arrive(stroke.end, path)
        if self.record is not None:
            after, _ = self.observe()
            line = {"start": stroke.start.tolist(), "end": stroke.end.tolist()}
            self.record.append(
                {"before": before.tolist(), "path": np.asarray(path).tolist(), **line, "after": after.tolist()}
            )

    def _follow(self, a: np.ndarray, b: np.ndarray, speed: float, path: list) -> None:
        """The agent's target from `a` to `b` at `speed` [m/s], a point per env step."""
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / (speed * CONTROL_DT)))
        for i in range(1, n + 1):
            if not self._step(a + (b - a) * (i / n), path):
                return

    def _arrive(self, point: np.ndarray, path: list, within: float = SETTLE_M) -> None:
        """The target held at `point` until the agent is `within` [m] of it and nearly still (a few steps)."""
        for _ in range(SETTLE_STEPS):
            agent = to_table(tuple(self.env.agent.position))
            speed = float(np.linalg.norm(tuple(self.env.agent.velocity))) * MM
            if np.linalg.norm(agent - point) < within and speed < max(0.01, 10 * within):
                return
            if not self._step(point, path):
                return

    def _step(self, target: np.ndarray, path: list) -> bool:
        if self.done:
            return False
        _, _, terminated, _, info = self.env.step(to_pixels(target))
        self.steps += 1
        self.coverage = float(info["coverage"])
        self.max_coverage = max(self.max_coverage, self.coverage)
        self.succeeded = bool(info["is_success"]) or terminated
        path.append(to_table(tuple(self.env.agent.position)))
        return not self.done
