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
from dataclasses import dataclass, field

import numpy as np

from pushplan.config.planner import PlannerConfig
from pushplan.geometry.poses import Pose, rho_to
from pushplan.planning.base import StopReason
from pushplan.planning.pool import Bench, CandidatePool
from pushplan.planning.simulate import Outcome
from pushplan.result.plan import SimCost
from pushplan.sim.perturb import Perturbation
from pushplan.sim.world import World


@dataclass
class Chain:
    """A chain of pushes as `LocalPushPlanner.chain_inplace` grows it: where it ends, and how it got there."""

    state: np.ndarray
    """The simulator state at its end (at first: where it starts)."""
    pose: Pose
    """The object's pose at its end, `(7,)`."""
    outcomes: list[Outcome] = field(default_factory=list)
    """The pushes kept, in order."""
    rounds: int = 0
    """Rounds of N candidates begun."""
    reason: StopReason | None = None
    """Why it stopped growing (`chain_inplace`)."""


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
        self.spent = SimCost()
        """What the candidates have cost since this planner was made, on whichever World (summed over the workers)."""
        # The perturbed copies are drawn once; every worker gets copies of the same ones.
        copies = [Perturbation.of_planner(config).draw(rng, len(world.movable)) for _ in range(config.robust)]
        self._pool = CandidatePool(Bench.of(world, copies), config, copies, workers)

    def close(self) -> None:
        """Stop the worker processes."""
        self._pool.close()

    def __enter__(self) -> LocalPushPlanner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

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

        def halt(chain: Chain) -> StopReason | None:
            if deadline is not None and chain.outcomes and time.perf_counter() >= deadline:
                return StopReason.TIME_LIMIT
            return StopReason.INTERRUPTED if self.stop() else None

        chain = Chain(state, pose)
        self.chain_inplace(
            chain,
            target,
            most=cfg.max_pushes_per_edge if most is None else most,
            failures=cfg.max_failures,
            done=lambda o: o.rho < cfg.epsilon or (done is not None and done(o.pose)),
            halt=halt,
        )
        return chain.outcomes

    def chain_inplace(
        self,
        chain: Chain,
        target: Pose,
        *,
        most: int | None = None,
        failures: int | None = None,
        patience: int | None = None,
        done: Callable[[Outcome], bool] = lambda outcome: False,
        halt: Callable[[Chain], StopReason | None] = lambda chain: None,
        told: Callable[[Chain, Outcome | None], None] = lambda chain, best: None,
    ) -> None:
        """The best-of-N chain: grow `chain` towards `target`, round after round taking the best of N pushes from
        its end if it lowers rho to `target`, and telling `told(chain, that push or None)` after each round.

        It stops, its reason in `chain.reason`: GOAL once `done(push)` holds for a push kept, `halt(chain)`'s
        reason (asked before every round), None at `most` pushes, LOCAL_MINIMUM after `failures` rounds in all
        or `patience` rounds in a row that kept no push (a limit left None does not apply). `chain` holds what
        was grown so far whatever stops it, Ctrl-C included.
        """
        zeta = rho_to(target, self.world.diameter, self.world.symmetry, self.config.free_rotation)(chain.pose)
        failed = in_row = 0
        while (reason := halt(chain)) is None:
            if most is not None and len(chain.outcomes) >= most:
                break
            if (failures is not None and failed >= failures) or (patience is not None and in_row >= patience):
                reason = StopReason.LOCAL_MINIMUM
                break
            chain.rounds += 1
            best = self.select_action(chain.state, chain.pose, target)
            if best is None or best.rho >= zeta:
                best, failed, in_row = None, failed + 1, in_row + 1
            else:
                chain.outcomes.append(best)
                chain.state, chain.pose, zeta, in_row = best.state, best.pose, best.rho, 0
            told(chain, best)
            if best is not None and done(best):
                reason = StopReason.GOAL
                break
        chain.reason = reason

    def select_action(self, state: np.ndarray, pose: Pose, target: Pose) -> Outcome | None:
        """SAMPLE RANDOM ACTIONS and SELECT ACTION: the best of N candidates (the first, on a tie)."""
        job = (state, pose, target, int(self.rng.integers(2**63)))
        results = self._pool.run(job, self.config.pushes, self.stop)
        best: Outcome | None = None
        for outcome, spent in results:
            self.spent += spent
            if outcome is not None and (best is None or outcome.score < best.score):
                best = outcome
        self.pushes_simulated += len(results)
        return None if self.stop() else best  # stopped, it may not be the best of N
