"""Path improvement: a plan that reaches the goal made shorter, within a budget, still exactly replayable.

Two kinds of change are tried on the plan, each judged by re-simulating the pushes
exactly as `replay` runs them (open loop, from the settled start):

- **shortcut**: from the object where push i left it, one edge of the local push planner
  (best of N pushes, chained) towards where a later push j left it, or towards the goal;
  the pushes after j then run from wherever the edge left the object;
- **drop**: push k left out, the pushes after it run from where push k - 1 left the object.

Either way the object meets each later push a little off the pose it was planned from:
each is first moved with the object where it rests on the same face, as the closed loop
of `execute` moves a push (`pushes.closed_loop`), and the moved push is what the plan then
keeps (among walls, the pushes as they were rarely still end at the goal from there).

A change is kept only if the plan still ends within the goal tolerance and is shorter:
fewer pushes, or as many and less motion (an arm's joint-motion time, the finger's path;
`cost_key`), so a shortcut's chain may have as many pushes as it replaces. It stops
when it stops paying: once the steps it has simulated since its last gain pass
E x (n - 1) x S (E: `improve_effort`, n - 1: the most pushes the plan of n can still
save, S: the steps the search simulated to its first solution, a yardstick of what a
push costs to find on this problem; a plan of 2 pushes has little left to gain).
It stops too after `improve_tries` tries, after P x n tries in a row that changed nothing
(P: `improve_patience`), after `improve` seconds, or when its `TerminationCondition` says
so (Ctrl-C, the time limit).
Change a draws from its own generator, seeded by (the problem's seed, a), and every count
above is machine-independent, so the same plan, seed and settings give the same improved
plan, byte for byte (stopped by the clock, the result depends on it, as the search's does
under its time limit).

The improved pushes are grafted onto the plan's tree: the pushes before the first
change keep their nodes, every later push gets a node of its own, so that `path` is
still the plan's route through `tree`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

from pushplan.actions import pushes as push_ops
from pushplan.config.planner import PlannerConfig
from pushplan.config.problem import Problem
from pushplan.geometry.poses import GoalRegion, Pose
from pushplan.planning.base import Progress, StopReason, TerminationCondition
from pushplan.planning.local import Chain, LocalPushPlanner
from pushplan.planning.simulate import Outcome
from pushplan.result.plan import Plan, PlannedPush, PlanStats, SimCost, cost_of, obstacle_prediction
from pushplan.sim.world import World

AGREE_M, AGREE_DEG = 1e-6, 1e-4
"""A plan replays as planned within these (`Replay.agrees`); one that does not is left as it is."""
STREAM = 17
"""Change a of an improvement draws from `default_rng([seed, STREAM, a])`: a stream of its own."""
NEAR_M = 0.005
"""A shortcut towards an intermediate pose has got there within this [m] ..."""
NEAR_DEG = 2.5
"""... and this [deg]."""
GOAL_SHARE = 0.85
"""Share of the shortcuts aimed at the goal (the rest at a later pose of the plan)."""
DROP_SHARE = 0.25
"""Share of the changes that drop one push instead of shortcutting."""


@dataclasses.dataclass
class Route:
    """The plan being improved: its pushes, and the simulator state before each push and after the last."""

    pushes: list[PlannedPush]
    states: list[np.ndarray]
    """`len(pushes) + 1` states: `states[k]` is the settled state after push k (`states[0]`: the start)."""


def improve(
    plan: Plan,
    *,
    workers: int = 1,
    budget_s: float | None = None,
    termination: TerminationCondition | None = None,
    progress: Callable[[Progress], None] | None = None,
) -> Plan:
    """`plan` shortened by up to `improve_tries` candidate changes within `budget_s` [s] (default `improve`).

    A plan that does not reach the goal, or with improvement off (`improve` or
    `improve_tries` 0), is returned as it is. `stats` gains `improve_s` (time spent),
    `improve_tries` (changes tried) and `pushes_before_improve`; `sim_steps` and
    `pushes_simulated` include the improvement's. `termination` is polled between
    pushes (its interrupt: the plan as far as it has been improved); `progress` is told
    after every change tried (phase "shortening").
    """
    cfg = plan.problem.planner
    clock = time.perf_counter()
    budget = cfg.improve if budget_s is None else min(budget_s, cfg.improve)
    stats = dataclasses.replace(plan.stats, improve_s=0.0, improve_tries=0, pushes_before_improve=len(plan.pushes))
    if not plan.success or len(plan.pushes) < 2 or cfg.improve_tries == 0 or budget <= 0:
        return dataclasses.replace(plan, stats=stats)
    stop = (lambda: False) if termination is None else (lambda: termination.interrupted)
    world = World(plan.problem.scene, plan.problem.symmetry)
    world.place_at_rest(plan.problem.start, cfg.settle_time)
    start = world.snapshot()
    steps = world.sim_steps
    after = run(world, start, plan.pushes, cfg)
    if after is None or after[-1][1] not in GoalRegion(plan.final_pose, AGREE_M, AGREE_DEG):
        return dataclasses.replace(plan, stats=stats)  # it does not replay as it is: nothing to build on
    route = Route(list(plan.pushes), [start] + [state for state, _, _ in after])
    region = GoalRegion.of(plan.goal_pose, cfg, world.symmetry)
    done = region.__contains__
    # The candidates run on Worlds of their own: `world` re-simulates, and counts only that.
    rng = np.random.default_rng([plan.problem.seed, STREAM])
    with LocalPushPlanner(World(plan.problem.scene, plan.problem.symmetry), cfg, rng, workers, stop) as local:
        shortening = Shortening(plan, world, local, route, done, steps)
        with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C: the plan as far as improved (every kept change is whole)
            shortening.run(clock, budget, termination, progress)
    # The improvement's settle caps are not counted; its times only where the search's are (`PlanStats.adding`).
    cost = SimCost.of(world) + local.spent
    cost = dataclasses.replace(cost, steps=shortening.spent(), caps=0)
    stats = dataclasses.replace(
        stats.adding(cost, local.pushes_simulated),
        improve_s=time.perf_counter() - clock,
        improve_tries=shortening.tries,
        stop_reason=StopReason.INTERRUPTED if stop() else stats.stop_reason,
    )
    return _grafted(plan, shortening.route.pushes, stats)


@dataclasses.dataclass
class Shortening:
    """Improvement under way: the route so far, the changes tried, and what they cost."""

    plan: Plan
    world: World
    """The World that re-simulates the route."""
    local: LocalPushPlanner
    route: Route
    done: Callable[[Pose], bool]
    steps: int
    """`world.sim_steps` before the route was first re-simulated."""
    tries: int = 0
    idle: int = 0
    """Changes tried in a row that did not shorten the route."""
    gained_at: int = 0
    """`spent()` when the route last got shorter."""

    def spent(self) -> int:
        """The physics steps the improvement has simulated."""
        return self.local.spent.steps + self.world.sim_steps - self.steps

    def run(
        self,
        clock: float,
        budget: float,
        termination: TerminationCondition | None,
        progress: Callable[[Progress], None] | None,
    ) -> None:
        """Try changes until one of the limits (module docstring) is reached, keeping those that shorten the route."""
        plan, cfg, local = self.plan, self.plan.problem.planner, self.local
        pay = cfg.improve_effort * (plan.stats.first_solution_sim_steps or plan.stats.sim_steps)
        while self.tries < cfg.improve_tries and len(self.route.pushes) > 1 and not local.stop():
            n = len(self.route.pushes)
            limits = [
                (self.tries, cfg.improve_tries),
                (time.perf_counter() - clock, budget),
                (self.idle, max(5, cfg.improve_patience * n)),
                (self.spent() - self.gained_at, pay * (n - 1) if pay else math.inf),
            ]
            share = max(done_ / limit for done_, limit in limits)
            if progress is not None:
                at = Progress.at(
                    self.route.pushes[-1].pose, plan.goal_pose, self.world, self.tries, plan.stats.nodes, 0.0
                )
                elapsed = termination.elapsed() if termination is not None else time.perf_counter() - clock
                progress(dataclasses.replace(at, elapsed_s=elapsed, phase="shortening", pushes=n, share=min(share, 1)))
            if share >= 1:
                break
            rng = np.random.default_rng([plan.problem.seed, STREAM, self.tries])
            self.tries += 1
            self.idle += 1
            changed = _try_change(self.world, local, self.route, rng, plan.goal_pose, self.done, cfg, local.stop)
            if changed is not None and cost_key(changed.pushes, plan.problem) < cost_key(
                self.route.pushes, plan.problem
            ):
                self.route, self.idle, self.gained_at = changed, 0, self.spent()


def cost_key(pushes: list[PlannedPush], problem: Problem) -> tuple[int, float]:
    """What improvement lowers: pushes, then motion (an arm's joint-motion time [s], else the finger's path [m])."""
    cost = cost_of(pushes, problem)
    motion = cost["finger_path_m"] if cost["arm_motion_s"] is None else cost["arm_motion_s"]
    return cost["pushes"], round(motion, 9)


def run(
    world: World, state: np.ndarray, pushes: list[PlannedPush], cfg: PlannerConfig, anchor: list[Pose] | None = None
) -> list[tuple[np.ndarray, Pose, push_ops.Push]] | None:
    """The pushes executed open loop from `state`, as `replay` does: (state, pose, push run) after each, or None
    if one fails.

    With `anchor`, the pose each push was planned from, each push runs as a closed loop
    would run it (`pushes.closed_loop`: moved with the object to where it is now, if it
    rests on the same face): rerouted, the object meets each later push a little off the
    pose it was planned from.
    A push fails when its finger would start inside the object, the object does not come to rest, or a
    movable obstacle leaves its bounds (as no node of a search may).
    """
    world.restore(state)
    after = []
    for k, planned in enumerate(pushes):
        push = planned.push
        if anchor is not None:
            push = push_ops.closed_loop(world, push, anchor[k], cfg.dt)
        if not push_ops.execute(world, push, planned.periods, cfg.dt, cfg.settle_time):
            return None
        if not world.obstacles_in_bounds():
            return None
        after.append((world.snapshot(), world.object_pose(), push))
    return after


def _try_change(
    world: World,
    local: LocalPushPlanner,
    route: Route,
    rng: np.random.Generator,
    goal: Pose,
    done: Callable[[Pose], bool],
    cfg: PlannerConfig,
    stop: Callable[[], bool],
) -> Route | None:
    """One candidate change drawn from `rng`: a route that still reaches the goal, no longer in pushes, or None
    (None too once `stop()` holds)."""
    n = len(route.pushes)
    if rng.random() < DROP_SHARE:
        k = int(rng.integers(n))  # push k left out
        return _rerouted(world, route, k, [], route.pushes[k + 1 :], done, cfg)
    to_goal = rng.random() < GOAL_SHARE
    if to_goal:
        i, j = int(rng.integers(n - 1)), n  # from the pose after push i, the goal
    else:
        if n < 3:
            return None
        i = int(rng.integers(n - 2))
        j = int(rng.integers(i + 2, n))  # from the pose after push i, the pose after push j < n
    local.rng = rng
    target = goal if to_goal else route.pushes[j - 1].pose
    reached = done if to_goal else GoalRegion(target, NEAR_M, NEAR_DEG).__contains__
    edge = _edge(local, world, route.states[i], target, reached, j - i, stop)
    if edge is None or stop():
        return None
    return _rerouted(world, route, i, edge, route.pushes[j:], done, cfg)


def _edge(
    local: LocalPushPlanner,
    world: World,
    state: np.ndarray,
    target: Pose,
    reached: Callable[[Pose], bool],
    most: int,
    stop: Callable[[], bool],
) -> list[Outcome] | None:
    """At most `most` best-of-N pushes from `state` towards `target`, until `reached`; None if it does not get
    there (or `stop()` holds).

    (Not `LocalPushPlanner.extend`: that stops once rho < epsilon, short of a goal tolerance, and keeps
    a chain that does not get there.)
    """
    world.restore(state)
    chain = Chain(state, world.object_pose())
    local.chain_inplace(
        chain,
        target,
        most=most,
        failures=local.config.max_failures,
        done=lambda o: reached(o.pose),
        halt=lambda c: StopReason.INTERRUPTED if stop() else None,
    )
    return chain.outcomes if chain.reason is StopReason.GOAL else None


def _rerouted(
    world: World,
    route: Route,
    i: int,
    edge: list[Outcome],
    rest: list[PlannedPush],
    done: Callable[[Pose], bool],
    cfg: PlannerConfig,
) -> Route | None:
    """The route's first `i` pushes, then `edge`, then `rest` re-simulated from there, if that ends at the goal."""
    state = edge[-1].state if edge else route.states[i]
    first = len(route.pushes) - len(rest)  # where the rest starts in the route: each push planned from the pose before
    after = run(world, state, rest, cfg, anchor=[p.pose for p in route.pushes[first - 1 : -1]] if rest else None)
    if after is None or not done(world.object_pose()):
        return None
    node = -1  # a new node, numbered when grafted
    pushes = route.pushes[:i] + [
        PlannedPush(o.push, o.periods, o.pose, world.resting_face(o.pose), node, obstacle_prediction(world, o.state))
        for o in edge
    ]
    pushes += [
        dataclasses.replace(
            p, push=push, pose=pose, face=world.resting_face(pose), obstacles=obstacle_prediction(world, state)
        )
        for p, (state, pose, push) in zip(rest, after, strict=True)
    ]
    states = route.states[: i + 1] + [o.state for o in edge] + [s for s, _, _ in after]
    return Route(pushes, states)


def _grafted(plan: Plan, pushes: list[PlannedPush], stats: PlanStats) -> Plan:
    """The plan with `pushes`: its own pushes before the first changed one keep their nodes, up to an edge's end."""
    old = plan.pushes
    keep = next(
        (k for k, (a, b) in enumerate(zip(old, pushes, strict=False)) if a is not b), min(len(old), len(pushes))
    )
    while 0 < keep < len(old) and old[keep - 1].node == old[keep].node:
        keep -= 1  # a push in the middle of an edge: its node is the edge's end, which changed
    if keep == len(old) == len(pushes):
        return dataclasses.replace(plan, stats=stats)
    tree = plan.tree.copy()
    path = list(plan.path[: 1 + len({p.node for p in old[:keep]})])
    grafted = list(pushes[:keep])
    found = stats.wall_time_s + (stats.improve_s or 0.0)
    for p in pushes[keep:]:
        node = tree.add(p.pose, path[-1], stats.iterations, found)
        path.append(node)
        grafted.append(dataclasses.replace(p, node=node))
    stats = dataclasses.replace(stats, nodes=stats.nodes + len(pushes) - keep)
    return dataclasses.replace(plan, pushes=grafted, tree=tree, path=path, stats=stats)
