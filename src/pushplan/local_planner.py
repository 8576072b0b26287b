"""The local push planner: Algorithms 2-4 of the paper (LOCAL PUSH PLANNER, SELECT ACTION, SIMULATE ACTION).

From a tree node it chains pushes towards a target pose: each iteration samples N
random pushes, simulates each while rho to the target keeps falling, keeps the best
settled outcome, and carries on from there (a randomised depth-first search).

Candidate i of an iteration draws its push from its own generator, seeded by (a number
the iteration draws from the planner's generator, i): the N candidates are independent,
so they can be sampled and simulated in any order, by any number of worker threads,
and the plan stays the same.
"""

from __future__ import annotations

import dataclasses
import queue
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from pushplan import pushes as push_ops
from pushplan.perturbation import Perturbation, displaced, real_world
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
    score: float
    """What SELECT ACTION minimises: rho, or with robust scoring its mean or maximum over perturbed copies."""


class LocalPushPlanner:
    """Chains best-of-N pushes from a node towards a target pose.

    With `workers` > 1 the candidates of an iteration are sampled and simulated by a pool
    of threads, each on a World of its own (MuJoCo releases the GIL while it steps);
    with 1, in the calling thread on `world`.
    """

    def __init__(self, world: World, config: PlannerConfig, rng: np.random.Generator, workers: int = 1) -> None:
        self.world = world
        self.config = config
        self.rng = rng
        self.pushes_simulated = 0
        self.sim_steps = 0
        """Physics steps taken for the candidates, on whichever World."""
        self.settle_cap_hits = 0
        # The perturbed copies are drawn once; every worker gets copies of the same ones.
        copies = [Perturbation.of_planner(config).draw(rng) for _ in range(config.robust)]
        benches = [
            Bench(w, [(real_world(world.scene, f), f) for f in copies])
            for w in [world] + [World(world.scene) for _ in range(workers - 1)]
        ]
        self._bench = benches[0]
        self._worlds = [w for bench in benches for w in [bench.world] + [c for c, _ in bench.copies]]
        self._times_before = self._time_totals()
        self._idle: queue.SimpleQueue[Bench] = queue.SimpleQueue()
        for bench in benches:
            self._idle.put(bench)
        self._pool = ThreadPoolExecutor(workers, thread_name_prefix="push") if workers > 1 else None

    def times(self) -> dict[str, float]:
        """Thread time spent so far [s] in `physics` (MuJoCo stepping), and with the arm in `ik` and `ompl`.

        Summed over the worker threads' Worlds, since this planner was made.
        """
        return {k: v - self._times_before[k] for k, v in self._time_totals().items()}

    def _time_totals(self) -> dict[str, float]:
        arms = [w.arm for w in self._worlds if "arm" in vars(w)]  # made on first use: the copies never plan
        return {
            "physics": sum(w.physics_s for w in self._worlds),
            "ik": sum(a.ik_s for a in arms),
            "ompl": sum(a.ompl_s for a in arms),
        }

    def close(self) -> None:
        """Stop the worker threads."""
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None

    def extend(
        self,
        state: np.ndarray,
        pose: Pose,
        target: Pose,
        done: Callable[[Pose], bool] | None = None,
        deadline: float | None = None,
    ) -> list[Outcome]:
        """LOCAL PUSH PLANNER: pushes from (`state`, `pose`) towards `target`, in order.

        Stops when rho < epsilon, at `max_pushes_per_edge`, after `max_failures`
        iterations with no improving push, as soon as `done(pose)` holds, or once the
        `time.perf_counter()` `deadline` has passed (between iterations: the chain so far).
        """
        cfg = self.config
        zeta = rho_to(target, self.world.diameter)(pose)
        chain: list[Outcome] = []
        failures = 0
        while len(chain) < cfg.max_pushes_per_edge and failures < cfg.max_failures:
            if deadline is not None and chain and time.perf_counter() >= deadline:
                break
            best = self.select_action(state, pose, target)
            if best is None or best.rho >= zeta:
                failures += 1
                continue
            chain.append(best)
            state, pose, zeta = best.state, best.pose, best.rho
            if zeta < cfg.epsilon or (done is not None and done(pose)):
                break
        return chain

    def select_action(self, state: np.ndarray, pose: Pose, target: Pose) -> Outcome | None:
        """SAMPLE RANDOM ACTIONS and SELECT ACTION: the best of N candidates (the first, on a tie)."""
        seed = int(self.rng.integers(2**63))
        jobs = [(state, pose, target, seed, i) for i in range(self.config.pushes)]
        if self._pool is None:
            results = [try_candidate(self._bench, self.config, *job) for job in jobs]
        else:
            results = list(self._pool.map(self._try_on_idle_world, jobs))
        best: Outcome | None = None
        for outcome, steps, cap_hits in results:
            self.sim_steps += steps
            self.settle_cap_hits += cap_hits
            if outcome is not None and (best is None or outcome.score < best.score):
                best = outcome
        self.pushes_simulated += len(results)
        return best

    def _try_on_idle_world(self, job: tuple) -> tuple[Outcome | None, int, int]:
        bench = self._idle.get()
        try:
            return try_candidate(bench, self.config, *job)
        finally:
            self._idle.put(bench)


@dataclass
class Bench:
    """What one worker simulates on: the model, and its perturbed copies with their factors."""

    world: World
    copies: list[tuple[World, dict]]

    def counts(self) -> tuple[int, int]:
        worlds = [self.world] + [w for w, _ in self.copies]
        return sum(w.sim_steps for w in worlds), sum(w.settle_cap_hits for w in worlds)


def try_candidate(
    bench: Bench, cfg: PlannerConfig, state: np.ndarray, pose: Pose, target: Pose, seed: int, index: int
) -> tuple[Outcome | None, int, int]:
    """Candidate `index` of an iteration: draw its push, simulate it; (outcome, steps taken, settle caps hit)."""
    world = bench.world
    steps, caps = bench.counts()
    rng = np.random.default_rng([seed, index])
    world.restore(state)
    pushes = sample_pushes_inplace(world, pose, rng, 1, cfg.push_distance, cfg.push_speed, cfg.dt)
    outcome = simulate_action(world, cfg, state, pushes[0], target) if pushes else None
    if outcome is not None and bench.copies:
        outcome = dataclasses.replace(outcome, score=robust_score(bench, cfg, state, outcome, target))
    now_steps, now_caps = bench.counts()
    return outcome, now_steps - steps, now_caps - caps


def robust_score(bench: Bench, cfg: PlannerConfig, state: np.ndarray, outcome: Outcome, target: Pose) -> float:
    """The candidate's rho on the model and on each perturbed copy (object displaced as drawn), mean or max.

    On a copy where the push fails, the object stays where it was, and so does its rho.
    """
    scores = [outcome.rho]
    distance = rho_to(target, bench.world.diameter)
    for copy, factors in bench.copies:
        copy.restore(state)
        copy.place_object(displaced(copy.object_pose(), factors))
        unmoved = distance(copy.object_pose())
        result = simulate_action(copy, cfg, copy.snapshot(), outcome.push, target)
        scores.append(result.rho if result is not None else unmoved)
    return float(np.mean(scores)) if cfg.robust_mode == "expected" else float(np.max(scores))


def simulate_action(world: World, cfg: PlannerConfig, state: np.ndarray, push: Push, target: Pose) -> Outcome | None:
    """SIMULATE ACTION: push while rho to `target` falls, then withdraw and settle.

    Runs on `world` (in place). Returns None for a push that cannot start, leaves the
    table, does not come to rest, or leaves the object where it was.
    """
    world.restore(state)
    start = world.object_pose()
    if not push_ops.begin(world, push):
        return None
    distance = rho_to(target, world.diameter)
    initial = best = distance(start)
    kept, periods, touched, interrupted = state, 0, False, False
    for period in range(push.periods(cfg.dt)):
        push_ops.advance(world, push, period, cfg.dt)
        # Until the finger reaches the object, rho only drifts: keep approaching.
        touched = touched or world.finger_touches_object()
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
    """The object's pose after a push from `start`, or None if it left the table or was not moved."""
    pose = world.object_pose()
    if not world.on_table(pose):
        return None
    if translation_error(pose, start) < MOVED_M and rotation_error_deg(pose, start) < MOVED_DEG:
        return None
    return pose
