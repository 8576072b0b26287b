"""The candidates of an iteration simulated in parallel: in the calling thread and in worker processes.

Candidate i of an iteration draws its push from its own generator, seeded by (a number the iteration draws from
the planner's generator, i): the N candidates are independent, so they can be sampled and simulated in any order,
by any number of worker processes, and the plan stays the same. With robust scoring each is also run on perturbed
copies of the model (`robust_score`)."""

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

from pushplan.actions import pushes as push_ops
from pushplan.actions.pushes import sample_pushes_inplace
from pushplan.config.planner import PlannerConfig
from pushplan.config.scene import SceneConfig
from pushplan.errors import PushplanError
from pushplan.geometry.poses import Pose, rho_to
from pushplan.planning.simulate import Outcome, simulate_action
from pushplan.result.plan import SimCost
from pushplan.sim.perturb import displaced, real_world
from pushplan.sim.world import World


@dataclass
class Bench:
    """What one worker simulates on: the model, and its perturbed copies with their factors."""

    world: World
    copies: list[tuple[World, dict]]

    @staticmethod
    def of(world: World, copies: list[dict]) -> Bench:
        """`world` and a perturbed World per drawn set of factors in `copies`."""
        return Bench(world, [(real_world(world.scene, f), f) for f in copies])

    def cost(self) -> SimCost:
        """What its Worlds have simulated so far, summed."""
        return sum((SimCost.of(w) for w in [self.world] + [w for w, _ in self.copies]), SimCost())


def try_candidate(
    bench: Bench, cfg: PlannerConfig, state: np.ndarray, pose: Pose, target: Pose, seed: int, index: int
) -> tuple[Outcome | None, SimCost]:
    """Candidate `index` of an iteration: draw its push, simulate it; (outcome, what it cost)."""
    world = bench.world
    before = bench.cost()
    rng = np.random.default_rng([seed, index])
    world.restore(state)
    pushes = sample_pushes_inplace(world, pose, rng, 1, cfg.push_distance, cfg.push_speed, cfg.dt)
    outcome = simulate_action(world, cfg, state, pushes[0], target) if pushes else None
    if outcome is not None and bench.copies:
        outcome = dataclasses.replace(outcome, score=robust_score(bench, cfg, state, outcome, target))
    return outcome, bench.cost() - before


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
    ) -> list[tuple[Outcome | None, SimCost]]:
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

    def __enter__(self) -> CandidatePool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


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
