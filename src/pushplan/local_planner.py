"""The local push planner: Algorithms 2-4 of the paper (LOCAL PUSH PLANNER, SELECT ACTION, SIMULATE ACTION).

From a tree node it chains pushes towards a target pose: each iteration samples N
random pushes, simulates each while rho to the target keeps falling, keeps the best
settled outcome, and carries on from there (a randomised depth-first search).
"""

from __future__ import annotations

import queue
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from pushplan import pushes as push_ops
from pushplan.poses import Pose, rho_to, rotation_error_deg, translation_error
from pushplan.problem import PlannerConfig
from pushplan.pushes import Push, sample_pushes_inplace
from pushplan.world import World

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


class LocalPushPlanner:
    """Chains best-of-N pushes from a node towards a target pose.

    With `workers` > 1 the N candidates of an iteration are simulated in parallel
    threads, each on a World of its own (MuJoCo releases the GIL while it steps). Every
    candidate is simulated from the same saved state, so the outcome does not depend on
    which World ran it: the plan is the same for any number of workers.
    """

    def __init__(self, world: World, config: PlannerConfig, rng: np.random.Generator, workers: int = 1) -> None:
        self.world = world
        self.config = config
        self.rng = rng
        self.worlds = [world] + [World(world.scene) for _ in range(workers - 1)]
        self._idle: queue.SimpleQueue[World] = queue.SimpleQueue()
        for w in self.worlds:
            self._idle.put(w)
        self._pool = ThreadPoolExecutor(workers, thread_name_prefix="push") if workers > 1 else None
        self.pushes_simulated = 0

    def close(self) -> None:
        """Stop the worker threads."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    @property
    def sim_steps(self) -> int:
        return sum(w.sim_steps for w in self.worlds)

    @property
    def settle_cap_hits(self) -> int:
        return sum(w.settle_cap_hits for w in self.worlds)

    def extend(
        self, state: np.ndarray, pose: Pose, target: Pose, done: Callable[[Pose], bool] | None = None
    ) -> list[Outcome]:
        """LOCAL PUSH PLANNER: pushes from (`state`, `pose`) towards `target`, in order.

        Stops when rho < epsilon, at `max_pushes_per_edge`, after `max_failures`
        iterations with no improving push, or as soon as `done(pose)` holds.
        """
        cfg = self.config
        zeta = rho_to(target, self.world.diameter)(pose)
        chain: list[Outcome] = []
        failures = 0
        while len(chain) < cfg.max_pushes_per_edge and failures < cfg.max_failures:
            self.world.restore(state)
            candidates = sample_pushes_inplace(
                self.world, pose, self.rng, cfg.pushes, cfg.push_distance, cfg.push_speed
            )
            best = self.select_action(state, candidates, target)
            if best is None or best.rho >= zeta:
                failures += 1
                continue
            chain.append(best)
            state, pose, zeta = best.state, best.pose, best.rho
            if zeta < cfg.epsilon or (done is not None and done(pose)):
                break
        return chain

    def select_action(self, state: np.ndarray, candidates: list[Push], target: Pose) -> Outcome | None:
        """SELECT ACTION: the candidate whose settled outcome is nearest the target (the first, on a tie)."""
        self.pushes_simulated += len(candidates)
        if self._pool is None:
            outcomes = [self.simulate_action(self.world, state, push, target) for push in candidates]
        else:
            outcomes = list(self._pool.map(lambda push: self._simulate_on_idle(state, push, target), candidates))
        best: Outcome | None = None
        for outcome in outcomes:
            if outcome is not None and (best is None or outcome.rho < best.rho):
                best = outcome
        return best

    def _simulate_on_idle(self, state: np.ndarray, push: Push, target: Pose) -> Outcome | None:
        world = self._idle.get()
        try:
            return self.simulate_action(world, state, push, target)
        finally:
            self._idle.put(world)

    def simulate_action(self, world: World, state: np.ndarray, push: Push, target: Pose) -> Outcome | None:
        """SIMULATE ACTION: push while rho to `target` falls, then withdraw and settle.

        Runs on `world` (in place). Returns None for a push that cannot start, leaves the
        table, does not come to rest, or leaves the object where it was.
        """
        cfg = self.config
        world.restore(state)
        start = world.object_pose()
        if not push_ops.begin(world, push):
            return None
        nsteps = world.steps_for(cfg.dt)
        distance = rho_to(target, world.diameter)
        initial = best = distance(start)
        kept, periods, touched, interrupted = state, 0, False, False
        for period in range(push.periods(cfg.dt)):
            world.step(nsteps)
            # Until the finger reaches the object, rho only drifts: keep approaching.
            touched = touched or world.finger_touches_object()
            now = world.object_pose()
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
        if not push_ops.finish(world, cfg.settle_time):
            return None
        pose = world.object_pose()
        if not world.on_table(pose):
            return None
        if translation_error(pose, start) < MOVED_M and rotation_error_deg(pose, start) < MOVED_DEG:
            return None
        return Outcome(push, periods, pose, world.snapshot(), distance(pose))
