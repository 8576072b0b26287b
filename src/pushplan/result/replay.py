"""`replay`: a plan's pushes executed again on a fresh forward model, beside what the plan says."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from pushplan.geometry.poses import (
    Pose,
    rho,
    rotation_error_deg,
    translation_error,
)
from pushplan.result.plan import Outcome, Plan
from pushplan.sim.forward import forward_model


@dataclass(frozen=True)
class Replay:
    """What a replay on a fresh World produced, beside what the plan says (`Plan.claimed`: its file's values)."""

    poses: list[Pose]
    """Settled object pose after every push."""
    final_pose: Pose
    translation_diff_m: float
    """Distance from the plan's final pose [m]."""
    rotation_diff_deg: float
    """Angle from the plan's final pose [deg]."""
    obstacle_poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    """The movable obstacles' final poses, `(m, 7)`."""
    obstacle_diff_m: float = 0.0
    """Largest distance of a movable obstacle from its predicted final pose [m] ..."""
    obstacle_diff_deg: float = 0.0
    """... and largest angle [deg] (both 0 where the plan predicts none)."""
    planned: Outcome | None = None
    """Where the plan says it ends (`Plan.claimed`)."""
    success: bool = False
    """Does the replay end within the goal tolerances?"""
    goal_distance: float = 0.0
    """rho from the replay's final pose to the goal."""

    @property
    def disagreements(self) -> list[str]:
        """How the replay differs from the plan, one phrase each; empty when it agrees: the object and every movable
        obstacle within 1e-6 m and 1e-4 degrees of the prediction, `success` and `goal_distance` (to 1e-6) as the
        plan says."""
        said = []
        if self.translation_diff_m > 1e-6 or self.rotation_diff_deg > 1e-4:
            diff = f"{self.translation_diff_m * 100:.3f} cm and {self.rotation_diff_deg:.3f} deg"
            said.append(f"it ends {diff} from the plan's final_pose")
        if self.obstacle_diff_m > 1e-6 or self.obstacle_diff_deg > 1e-4:
            said.append(f"a movable obstacle ends {self.obstacle_diff_m * 100:.3f} cm from its predicted pose")
        if self.planned is not None and self.success != self.planned.success:
            planned, replayed = json.dumps(self.planned.success), json.dumps(self.success)
            said.append(f"the plan says success {planned}, the replay's is {replayed}")
        if self.planned is not None and abs(self.goal_distance - self.planned.goal_distance) > 1e-6:
            planned, replayed = self.planned.goal_distance, self.goal_distance
            said.append(f"the plan says goal_distance {planned:.6f}, the replay's is {replayed:.6f}")
        return said

    @property
    def agrees(self) -> bool:
        """Does the replay end as the plan says (no `disagreements`)?"""
        return not self.disagreements


def replay(plan: Plan) -> Replay:
    """Execute the plan's pushes open loop on a fresh forward model built from the plan alone (its problem's:
    MuJoCo's World, or the planar model); compare with `plan.claimed`."""
    model = forward_model(plan.problem)
    pose, poses = model.pose(), []
    for planned in plan.pushes:
        model.push(planned.push, planned.periods)
        pose = model.pose()
        poses.append(pose)
    claimed = plan.claimed
    obstacles, expected = model.obstacle_poses(), plan.final_obstacle_poses
    if expected is None or not len(expected):
        expected = obstacles
    return Replay(
        poses=poses,
        final_pose=pose,
        translation_diff_m=float(translation_error(pose, claimed.final_pose)),
        rotation_diff_deg=float(rotation_error_deg(pose, claimed.final_pose)),
        obstacle_poses=obstacles,
        obstacle_diff_m=float(np.max(translation_error(obstacles, expected), initial=0.0)),
        obstacle_diff_deg=float(np.max(rotation_error_deg(obstacles, expected), initial=0.0)),
        planned=claimed,
        success=model.reached(),
        goal_distance=float(rho(pose, plan.goal_pose, plan.problem.scene.diameter, plan.problem.symmetry)),
    )
