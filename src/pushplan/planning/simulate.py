"""SIMULATE ACTION (the paper's Algorithm 4): one push simulated while rho to the target falls, then the finger
withdrawn and the object settled; the outcome a candidate is judged by."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pushplan.actions import pushes as push_ops
from pushplan.actions.pushes import Push
from pushplan.config.planner import PlannerConfig
from pushplan.geometry.poses import Pose, rho_to, rotation_error_deg, translation_error
from pushplan.sim.world import World

RHO_FALL = 1e-4
"""rho has started falling once it is this far below its value before the push."""
RHO_RISE = 1e-6
"""Once rho has been falling, a rise by more than this interrupts the push."""
RHO_WORSE = 1e-3
"""A push that raises rho this far above its start before it ever falls is abandoned."""
MOVED_M = 1e-3
"""A push that moves the object less than this [m] ..."""
MOVED_DEG = 0.5
"""... and turns it less than this [deg] left it where it was, and is discarded."""


@dataclass(frozen=True)
class Outcome:
    """A simulated push and the settled pose it leads to."""

    push: Push
    periods: int
    """Control periods of dt the finger moved before the push was interrupted."""
    pose: Pose
    """The settled object pose after the push, `(7,)`."""
    state: np.ndarray
    """The simulator state at that settled pose."""
    rho: float
    """rho from the settled pose to the target."""
    score: float
    """What SELECT ACTION minimises: rho, or with robust scoring its mean or maximum over perturbed copies."""


def simulate_action(world: World, cfg: PlannerConfig, state: np.ndarray, push: Push, target: Pose) -> Outcome | None:
    """SIMULATE ACTION: push while rho to `target` falls, then withdraw and settle.

    Runs on `world` (in place). Returns None for a push that cannot start, leaves the
    table, does not come to rest, or leaves the object where it was.
    """
    world.restore(state)
    start = world.object_pose()
    if not push_ops.begin(world, push):
        return None
    distance = rho_to(target, world.diameter, world.symmetry, cfg.free_rotation)
    initial = best = distance(start)
    kept, periods, touched, interrupted = state, 0, False, False
    for period in range(push.periods(cfg.dt)):
        push_ops.advance(world, push, period, cfg.dt)
        # Until the finger reaches the object, rho only drifts: keep approaching.
        touched = touched or world.tip_touches_object()
        now = world.object_pose().tolist()  # plain floats: the cheapest form for one rho
        zeta = distance(now)
        if not world.on_table(now):
            interrupted = True
            break
        if best < initial - RHO_FALL:
            # rho has been falling: the first rise interrupts the push (the paper's closed loop).
            if zeta > best + RHO_RISE:
                interrupted = True
                break
        elif touched and zeta > initial + RHO_WORSE:
            return None  # it only makes matters worse
        best = min(best, zeta)
        kept, periods = world.snapshot(), period + 1
    if periods == 0:
        return None
    if interrupted:
        world.restore(kept)
    if not push_ops.finish(world, push, periods, cfg.settle_time):
        return None
    pose = moved_pose(world, start)
    if pose is None:
        return None
    zeta = distance(pose)
    return Outcome(push, periods, pose, world.snapshot(), zeta, zeta)


def moved_pose(world: World, start: Pose) -> Pose | None:
    """The object's pose after a push from `start`, or None if it left the table or was not moved.

    None too if the push took a movable obstacle off the table, out of the workspace or
    further than its max_displacement: every node of a search keeps the obstacles in bounds.
    """
    pose = world.object_pose()
    if not world.on_table(pose) or not world.obstacles_in_bounds():
        return None
    if translation_error(pose, start) < MOVED_M and rotation_error_deg(pose, start) < MOVED_DEG:
        return None
    return pose
