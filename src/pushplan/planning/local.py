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

import time
from collections.abc import Callable

import numpy as np

from pushplan.config.planner import PlannerConfig
from pushplan.geometry.poses import Pose, rho_to
from pushplan.planning.pool import Bench, CandidatePool
from pushplan.planning.simulate import Outcome
from pushplan.sim.perturb import Perturbation
from pushplan.sim.world import World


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


def greedy_step(
    local: LocalPushPlanner, world: World, state: np.ndarray, pose: Pose, target: Pose, cfg: PlannerConfig
) -> Outcome | None:
    """The best of N pushes from `state` towards `target`, or None when none lowers rho to it: one step of a
    greedy chain (the greedy baseline, and path improvement's shortcuts)."""
    zeta = rho_to(target, world.diameter, world.symmetry, cfg.free_rotation)(pose.tolist())
    best = local.select_action(state, pose, target)
    return None if best is None or best.rho >= zeta else best
