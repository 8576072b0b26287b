"""The local push planner: Algorithms 2-4 of the paper (LOCAL PUSH PLANNER, SELECT ACTION, SIMULATE ACTION).

From a tree node it chains pushes towards a target pose: each iteration samples N
random pushes, simulates each while rho to the target keeps falling, keeps the best
settled outcome, and carries on from there (a randomised depth-first search).

Candidate i of an iteration draws its push from its own generator, seeded by (a number
the iteration draws from the planner's generator, i): the N candidates are independent,
so they can be sampled and simulated in any order, by any number of worker processes,
and the plan stays the same.
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing
import os
import signal
import sys
import time
import traceback
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

import numpy as np

from pushplan import pushes as push_ops
from pushplan.errors import PushplanError
from pushplan.perturbation import Perturbation, displaced, real_world
from pushplan.poses import Pose, rho_to, rotation_error_deg, translation_error
from pushplan.problem import PlannerConfig, SceneConfig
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

    The candidates of an iteration are sampled and simulated by `workers` workers: the
    calling thread, on `world`, and `workers - 1` processes, each on a World of its own
    (processes, not threads: the planner's Python between MuJoCo calls would serialise
    threads on the GIL).
    """

    def __init__(
        self,
        world: World,
        config: PlannerConfig,
        rng: np.random.Generator,
        workers: int = 1,
        stop: Callable[[], bool] | None = None,
    ) -> None:
        """`stop()` (default: never) is asked before every candidate this thread takes: once it holds, the
        iteration ends with the candidates in flight and finds no push (its caller then stops too)."""
        self.world = world
        self.stop = stop or (lambda: False)
        self.config = config
        self.rng = rng
        self.pushes_simulated = 0
        self.sim_steps = 0
        """Physics steps taken for the candidates, on whichever World."""
        self.settle_cap_hits = 0
        self._times = {"physics": 0.0, "ik": 0.0, "ompl": 0.0}
        # The perturbed copies are drawn once; every worker gets copies of the same ones.
        copies = [Perturbation.of_planner(config).draw(rng, len(world.movable)) for _ in range(config.robust)]
        self._pool = CandidatePool(Bench.of(world, copies), config, copies, workers)

    def times(self) -> dict[str, float]:
        """Time spent so far [s] in `physics` (MuJoCo stepping), and with the arm in `ik` and `ompl`.

        Summed over the workers, since this planner was made.
        """
        return dict(self._times)

    def close(self) -> None:
        """Stop the worker processes."""
        self._pool.close()

    def extend(
        self,
        state: np.ndarray,
        pose: Pose,
        target: Pose,
        done: Callable[[Pose], bool] | None = None,
        deadline: float | None = None,
        most: int | None = None,
    ) -> list[Outcome]:
        """LOCAL PUSH PLANNER: pushes from (`state`, `pose`) towards `target`, in order.

        Stops when rho < epsilon, at `most` pushes (default `max_pushes_per_edge`), after `max_failures`
        iterations with no improving push, as soon as `done(pose)` holds, or once the
        `time.perf_counter()` `deadline` has passed or `stop()` holds (between iterations: the chain so far).
        """
        cfg = self.config
        zeta = rho_to(target, self.world.diameter, self.world.symmetry, cfg.free_rotation)(pose)
        chain: list[Outcome] = []
        failures = 0
        while len(chain) < (cfg.max_pushes_per_edge if most is None else most) and failures < cfg.max_failures:
            if deadline is not None and chain and time.perf_counter() >= deadline:
                break
            if self.stop():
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
        job = (state, pose, target, int(self.rng.integers(2**63)))
        results = self._pool.run(job, self.config.pushes, self.stop)
        best: Outcome | None = None
        for outcome, spent in results:
            self.sim_steps += spent.pop("steps")
            self.settle_cap_hits += spent.pop("caps")
            for key, seconds in spent.items():
                self._times[key] += seconds
            if outcome is not None and (best is None or outcome.score < best.score):
                best = outcome
        self.pushes_simulated += len(results)
        return None if self.stop() else best  # stopped, it may not be the best of N


@dataclass
class Bench:
    """What one worker simulates on: the model, and its perturbed copies with their factors."""

    world: World
    copies: list[tuple[World, dict]]

    @staticmethod
    def of(world: World, copies: list[dict]) -> Bench:
        """`world` and a perturbed World per drawn set of factors in `copies`."""
        return Bench(world, [(real_world(world.scene, f), f) for f in copies])

    def totals(self) -> dict[str, float]:
        """Steps, settle caps hit, and seconds in physics, IK and OMPL, summed over the Worlds so far."""
        worlds = [self.world] + [w for w, _ in self.copies]
        robots = [w.driver.times() for w in worlds]
        return {
            "steps": sum(w.sim_steps for w in worlds),
            "caps": sum(w.settle_cap_hits for w in worlds),
            "physics": sum(w.physics_s for w in worlds),
            "ik": sum(r["ik"] for r in robots),
            "ompl": sum(r["ompl"] for r in robots),
        }


def try_candidate(
    bench: Bench, cfg: PlannerConfig, state: np.ndarray, pose: Pose, target: Pose, seed: int, index: int
) -> tuple[Outcome | None, dict[str, float]]:
    """Candidate `index` of an iteration: draw its push, simulate it; (outcome, what it cost: `Bench.totals` keys)."""
    world = bench.world
    before = bench.totals()
    rng = np.random.default_rng([seed, index])
    world.restore(state)
    pushes = sample_pushes_inplace(world, pose, rng, 1, cfg.push_distance, cfg.push_speed, cfg.dt)
    outcome = simulate_action(world, cfg, state, pushes[0], target) if pushes else None
    if outcome is not None and bench.copies:
        outcome = dataclasses.replace(outcome, score=robust_score(bench, cfg, state, outcome, target))
    return outcome, {key: value - before[key] for key, value in bench.totals().items()}


class CandidatePool:
    """Runs the candidates of an iteration: in the calling thread and in `workers - 1` processes.

    Each worker (the caller included) has a `Bench` of its own and takes candidate
    indices from a shared counter until none are left; the processes send each result
    as they have it. A free worker never waits for another, and an iteration lasts as
    long as its slowest share. The processes are forked where the platform allows it
    (no start-up cost), spawned elsewhere (a script that plans then needs the
    `if __name__ == "__main__":` guard). A daemonic process (a `multiprocessing.Pool`
    worker) may not start any: there the caller runs every candidate, the plan the same.
    """

    def __init__(self, bench: Bench, config: PlannerConfig, copies: list[dict], workers: int) -> None:
        self.bench = bench
        self.config = config
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods and sys.platform != "darwin" else "spawn")
        self._next = context.Value("q", 0)
        self._conns: list[Connection] = []
        self._processes: list[Any] = []
        processes = 0 if multiprocessing.current_process().daemon else workers - 1
        try:
            for _ in range(processes):
                ours, theirs = context.Pipe()
                args = (theirs, self._next, bench.world.scene, bench.world.symmetry, config, copies)
                process = context.Process(target=_serve, args=args, daemon=True)
                with warnings.catch_warnings():
                    # Python 3.12+ warns against forking a process with threads (a progress
                    # display's, say): the child runs only `_serve`, which takes no lock
                    # such a thread could hold, and leaves by os._exit.
                    warnings.filterwarnings("ignore", "This process .* is multi-threaded", DeprecationWarning)
                    process.start()
                theirs.close()
                self._conns.append(ours)
                self._processes.append(process)
        except BaseException:
            self.close()
            raise

    def run(
        self, job: tuple, count: int, stop: Callable[[], bool] = lambda: False
    ) -> list[tuple[Outcome | None, dict[str, float]]]:
        """`try_candidate(..., *job, i)` for i in range(`count`), in that order; once `stop()` holds, no more
        are taken (by any worker) and those not run are missing from the list."""
        results: list = [None] * count
        self._next.value = 0
        try:
            for conn in self._conns:
                try:
                    conn.send((job, count))
                except OSError:
                    raise PushplanError(DIED) from None
            working = list(self._conns)
            while (index := _take(self._next, count)) is not None:
                if stop():
                    with self._next.get_lock():
                        self._next.value = count  # the processes take no more either
                    break
                results[index] = try_candidate(self.bench, self.config, *job, index)
                _collect(working, results, 0.0)
            while working:
                _collect(working, results, None)
        except BaseException:
            self.close()  # candidates still running would answer the next iteration
            raise
        return [r for r in results if r is not None]

    def close(self) -> None:
        """Stop the worker processes: each finishes the candidate it is on, if any, and exits."""
        with self._next.get_lock():
            self._next.value = 2**62  # no candidate left to take
        for conn in self._conns:
            with contextlib.suppress(OSError):
                conn.send(None)
        deadline = time.perf_counter() + STOP_WAIT_S
        for process in self._processes:
            process.join(max(0.0, deadline - time.perf_counter()))
            if process.is_alive():
                process.kill()
                process.join()
        for conn in self._conns:
            conn.close()
        self._conns, self._processes = [], []


DIED = "a candidate worker process died (out of memory?)"
STOP_WAIT_S = 5.0
"""How long closing waits for the worker processes to finish their candidates [s]; then they are killed."""


def _take(counter: Any, count: int) -> int | None:
    """The next candidate index of the iteration, or None once all `count` are taken."""
    with counter.get_lock():
        index = counter.value
        counter.value += 1
    return index if index < count else None


def _collect(working: list[Connection], results: list, timeout: float | None) -> None:
    """Store the results the worker processes in `working` have sent (waiting up to `timeout` [s] for one).

    A process that says it has no more candidates leaves `working`. A failure in a
    process is raised here: a PushplanError as itself, anything else (a bug) as a
    RuntimeError carrying the process's traceback.
    """
    for conn in wait(working, timeout):
        try:
            message = conn.recv()
        except (EOFError, OSError):
            raise PushplanError(DIED) from None
        if message is None:
            working.remove(conn)
        elif isinstance(message[0], BaseException):
            error, trace = message
            if isinstance(error, PushplanError):
                raise error
            raise RuntimeError(f"a candidate worker process failed:\n{trace}")
        else:
            index, result = message
            results[index] = result


def _serve(
    conn: Connection, counter: Any, scene: SceneConfig, symmetry: str, config: PlannerConfig, copies: list[dict]
) -> None:
    """A candidate worker process: for each job, `(index, result)` per candidate it takes, then None.

    A failure is sent as `(exception, traceback text)` instead; None as the job stops the worker.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the planner's to handle
    bench = Bench.of(World(scene, symmetry), copies)
    while (message := conn.recv()) is not None:
        job, count = message
        while (index := _take(counter, count)) is not None:
            try:
                conn.send((index, try_candidate(bench, config, *job, index)))
            except Exception as error:
                conn.send((error, traceback.format_exc()))
                break
        conn.send(None)
    conn.close()
    os._exit(0)  # no interpreter shutdown: nothing a thread of the parent held at the fork is needed


def robust_score(bench: Bench, cfg: PlannerConfig, state: np.ndarray, outcome: Outcome, target: Pose) -> float:
    """The candidate's score over the model and its perturbed copies: rho to the target plus spread, mean or max.

    Each copy runs the push as an execution would: the object displaced as drawn, the
    finger along the same line for the model's control periods (`pushes.run_planned`),
    then withdrawn and settled. A copy adds its rho to `target` and its rho to the
    model's settled pose (how far the outcome lands from the plan's prediction, which is
    what a closed loop compares against); the model adds its rho and no spread.
    """
    distance = rho_to(target, bench.world.diameter, bench.world.symmetry, cfg.free_rotation)
    # The spread is the whole of rho, whatever the goal leaves free: a closed loop checks the turn too.
    spread = rho_to(outcome.pose, bench.world.diameter, bench.world.symmetry)
    rhos, spreads = [outcome.rho], [0.0]
    for copy, factors in bench.copies:
        copy.restore(state)
        copy.place_object(displaced(copy.object_pose(), factors))
        push_ops.run_planned(copy, outcome.push, outcome.periods, cfg.dt, cfg.settle_time)
        pose = copy.object_pose().tolist()
        rhos.append(distance(pose))
        spreads.append(spread(pose))
    pick = np.mean if cfg.robust_mode == "expected" else np.max
    return float(pick(rhos) + pick(spreads))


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
