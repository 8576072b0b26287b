"""Every planner behind one interface, `plan_with(name, problem, budget) -> Plan`, on the same push action space.

- `two-level`: greedy's chain first (`greedy_start`: where greedy reaches the goal, the first
  solution; not where a fixture crosses the straight way), then the paper's planner
  (`pushplan.rrt`), whose plan replaces the chain; then shortened (`pushplan.improve`), as
  every planner's plan here is unless `improve` is 0.
- `two-level-paper`: the paper's planner as published: no improvement.
- `single-level`: the same RRT with one best-of-N push per edge (the paper's section
  II-B: without the local search the tree clusters near what it has explored).
- `greedy`: no tree; take the best of N pushes towards the goal while rho falls, and
  stop when GREEDY_PATIENCE rounds in a row find no push that lowers it (a local minimum).
- `ompl-rrt`, `ompl-kpiece`, `ompl-est`: OMPL's control-based planners. The OMPL state
  is the object's pose (SE(3)); the simulator state that goes with it is kept beside,
  keyed by the pose, so that a propagation restores it exactly. The control is a
  vector of PUSH_UNIFORMS numbers in [0, 1] that `pushes.push_at_inplace` maps to a
  push line, the same map the two-level planner's sampler draws through; one
  propagation simulates that whole push, then withdraws the finger and settles.

All planners share the World, the settling rule, the goal tolerance and the budget
(`planner.time_limit`, which `budget` overrides), and each is deterministic from the
problem's seed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np

from pushplan import pushes as push_ops
from pushplan._ompl import bounds, quiet
from pushplan.errors import PushplanError, did_you_mean
from pushplan.improve import improve
from pushplan.local_planner import LocalPushPlanner, moved_pose
from pushplan.plan import Plan, PlannedPush, PlanStats, obstacle_prediction
from pushplan.planner_base import Planner, TerminationCondition, Tree
from pushplan.poses import Pose, rho_to, within_tolerance
from pushplan.problem import PlannerConfig, Problem
from pushplan.pushes import PUSH_UNIFORMS, Push
from pushplan.rrt import UNIFORM_HEIGHT, Progress, TwoLevelRRT, default_workers, greedy_step, paper
from pushplan.world import World

GREEDY_PATIENCE = 20
"""Rounds of N pushes in a row with none lowering rho after which greedy is at a local minimum."""


def plan(
    problem: Problem,
    progress: Callable[[Progress], None] | None = None,
    workers: int | None = None,
    *,
    planner: str = "two-level",
    seed: int | None = None,
    **settings: Any,
) -> Plan:
    """Plan pushes for `problem` with `planner` (default `two-level`), `workers` simulating candidates (all cores).

    `seed` replaces the problem's seed, and each of `settings` the `PlannerConfig` setting of its name
    (`pushplan.plan(problem, planner="greedy", time_limit=30, pushes=12, seed=3)`), as the flags of
    `pushplan plan` do.
    """
    names = {f.name for f in dataclasses.fields(PlannerConfig)}
    for key in settings:
        if key not in names:
            raise PushplanError(f"plan() has no setting {key!r}{did_you_mean(key, names)} (settings: PlannerConfig's)")
    config = dataclasses.replace(problem.planner, **settings)
    problem = dataclasses.replace(problem, planner=config, seed=problem.seed if seed is None else seed)
    return plan_with(planner, problem, workers=workers, progress=progress)


def plan_with(
    name: str,
    problem: Problem,
    budget: float | None = None,
    workers: int | None = 1,
    progress: Callable[[Progress], None] | None = None,
    termination: TerminationCondition | None = None,
) -> Plan:
    """Plan `problem` with the planner called `name` within `budget` seconds (default: the problem's time limit).

    `workers` workers (None: all cores) simulate candidate pushes for the planners that
    draw N at a time (the plan does not depend on it); OMPL's planners run on one.
    `progress` is told after every iteration of the two-level planners and every round of
    greedy (`reports_progress`; the default planner tells greedy's start, then the tree). The first
    solution is then improved (`pushplan.improve`) within what is left of the budget,
    except by `two-level-paper`; `stats` has `first_solution_s` (when the first plan that
    reaches the goal was found, `two-level`'s greedy chain where greedy got there; None if
    none was) and `improve_s`, and `wall_time_s` is the search's and the improvement's.
    `termination` (default: the problem's budget) is polled by the search and the improvement alike: its
    `interrupt()` (the command's Ctrl-C) stops either at once, with the best plan so far, and an interrupted
    search is not improved. The last report to `progress` (phase "done") has the plan's own counts.
    """
    workers = default_workers() if workers is None else workers
    if name not in PLANNERS:
        raise PushplanError(
            f"unknown planner {name!r}{did_you_mean(name, PLANNERS)}; choose from {', '.join(PLANNERS)}"
        )
    kind = PLANNERS[name]
    if budget is not None:
        problem = dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, time_limit=budget))
    problem = problem.validated()
    if problem.planner.robust and not kind.draws_n:
        raise PushplanError(f"robust push scoring works with the planners that draw N pushes at a time, not {name}")
    termination = TerminationCondition.of(problem.planner) if termination is None else termination
    planner = kind(problem, progress=progress, workers=workers)
    result = planner.solve(termination)  # interrupted already (Ctrl-C during the setup): the start, at its first poll
    result.problem = problem  # the plan keeps the problem as given; stats.planner says how it was made
    wall, s = result.stats.wall_time_s, result.stats
    found = s.first_solution_s is not None  # a planner that found an earlier solution says when
    result.stats = dataclasses.replace(
        s,
        planner=name,
        first_solution_s=s.first_solution_s if found else wall if result.success else None,
        first_solution_sim_steps=s.first_solution_sim_steps if found else s.sim_steps,
    )
    if kind.improves and s.stop_reason != "interrupted":
        budget_s = problem.planner.time_limit - wall
        result = improve(result, workers=workers, budget_s=budget_s, termination=termination, progress=progress)
        result.stats = dataclasses.replace(result.stats, wall_time_s=wall + (result.stats.improve_s or 0.0))
    if progress is not None:
        progress(Progress.of_plan(result))
    return result


class TwoLevel(TwoLevelRRT):
    """`two-level`, the default: greedy's chain first, then the tree.

    With `greedy_start` P > 0, the greedy planner (patience P) runs first, unless a fixture crosses the straight
    way from start to goal (`World.way_blocked`: on every such trap of the clutter suite greedy pushed the object
    into it and waited out its patience there); where it reaches the goal, its chain
    is the first solution, found as fast as greedy finds it. The tree then searches from the start as
    `greedy_start = 0` would (the same plan, seed for seed), and its plan, which improvement shortens far more
    than a greedy chain (on the default flip 8 pushes against about 20), replaces the chain once found; if the
    budget runs out (or Ctrl-C comes) before it does, the chain is the plan (its stop reason "goal", or
    "interrupted"). Both searches share the time limit; an iteration or node limit applies to each on its own.
    Ctrl-C while greedy runs stops there. `start_pose` and the like are the tree's alone: replanning from an
    observed state (`pushplan.execution`) runs `TwoLevelRRT` itself.
    """

    def solve(self, termination: TerminationCondition) -> Plan:
        patience, world = self.problem.planner.greedy_start, self.world
        if not patience or world.way_blocked(world.placement_pose(self.problem.start, "start"), self.goal):
            return super().solve(termination)
        chain = Greedy(self.problem, self.progress, self.workers, patience).solve(termination)
        if chain.stats.stop_reason == "interrupted":
            return chain  # Ctrl-C while greedy ran: no tree
        report, shift = self.progress, chain.stats.nodes - 1
        end = Progress.at(chain.final_pose, self.goal, world, 0, 0, 0.0)  # greedy's best: where its chain ends
        found = len(chain.pushes) if chain.success else 0

        def after_greedy(p: Progress) -> None:
            """Told after greedy's nodes: the tree's node k > 0 is node k + shift of both, the best the better one."""
            best = p if p.best_rho <= end.best_rho else end
            kept = {k: getattr(best, k) for k in ("best_rho", "best_translation_m", "best_rotation_deg")}
            parent = p.node_parent + shift if p.node_parent > 0 else p.node_parent
            report(dataclasses.replace(p, nodes=p.nodes + shift, node_parent=parent, pushes=p.pushes or found, **kept))

        self.progress = None if report is None else after_greedy
        try:
            tree = super().solve(termination)
        finally:
            self.progress = report
        result = _joined(chain, tree, tree.success or not chain.success)
        counted = {k: getattr(chain.stats, k) + getattr(tree.stats, k) for k in SUMMED}
        wall = termination.elapsed()
        first = {"first_solution_s": chain.stats.wall_time_s, "first_solution_sim_steps": chain.stats.sim_steps}
        result.stats = dataclasses.replace(
            result.stats,  # its iterations and stop reason (the tree's, or the chain's)
            **counted,
            **(first if chain.success else {}),
            nodes=len(result.tree["poses"]),  # as told: both searches' nodes, one start
            stop_reason="interrupted" if tree.stats.stop_reason == "interrupted" else result.stats.stop_reason,
            wall_time_s=wall,
            sim_steps_per_s=counted["sim_steps"] / wall if wall > 0 else 0.0,
            physics_s=tree.stats.physics_s,  # the tree's (greedy does not time its physics)
            ik_s=tree.stats.ik_s,
            ompl_s=tree.stats.ompl_s,
        )
        return result


def _joined(chain: Plan, tree: Plan, trees: bool) -> Plan:
    """The tree's plan (`trees`) or the chain's, its tree both searches' nodes as `progress` told them: the
    chain's, then the tree's after the start, numbered after them."""
    n = len(chain.tree["poses"]) - 1

    def moved(node: int) -> int:
        return node + n if node > 0 else node

    joined = {key: chain.tree[key] + tree.tree[key][1:] for key in chain.tree}
    joined["parents"] = chain.tree["parents"] + [moved(k) for k in tree.tree["parents"][1:]]
    if not trees:
        return dataclasses.replace(chain, tree=joined)
    pushes = [dataclasses.replace(p, node=moved(p.node)) for p in tree.pushes]
    return dataclasses.replace(tree, tree=joined, pushes=pushes, path=[moved(k) for k in tree.path])


SUMMED = ("sim_steps", "pushes_simulated", "settle_cap_hits")
"""What `TwoLevel` counts over both its searches."""


class PaperRRT(TwoLevelRRT):
    """`two-level-paper`: the two-level RRT with the paper's local planner, as published (no improvement)."""

    improves = False

    def __init__(self, problem: Problem, progress: Callable[[Progress], None] | None = None, workers: int = 1) -> None:
        super().__init__(paper(problem), progress, workers)


class SingleLevelRRT(TwoLevelRRT):
    """`single-level`: the same RRT with one best-of-N push per edge (no local search)."""

    reports_progress = False

    def __init__(self, problem: Problem, progress: Callable[[Progress], None] | None = None, workers: int = 1) -> None:
        single = dataclasses.replace(problem.planner, max_pushes_per_edge=1, max_failures=1, max_pushes_to_goal=1)
        super().__init__(dataclasses.replace(problem, planner=single), workers=workers)


class Greedy:
    """`greedy`: best of N pushes towards the goal, again and again, while rho falls; no tree, no backtracking."""

    improves: ClassVar[bool] = True
    draws_n: ClassVar[bool] = True
    reports_progress: ClassVar[bool] = True

    def __init__(
        self,
        problem: Problem,
        progress: Callable[[Progress], None] | None = None,
        workers: int = 1,
        patience: int = GREEDY_PATIENCE,
    ) -> None:
        """`progress` is told after every round, as the tree's is after every iteration: its chain is a tree
        whose node i is the parent of node i + 1 (the start is node 0)."""
        self.problem, self.progress, self.workers, self.patience = problem, progress, workers, patience

    def solve(self, termination: TerminationCondition) -> Plan:
        problem, workers = self.problem, self.workers
        cfg = problem.planner
        world = World(problem.scene, problem.symmetry)
        goal = world.placement_pose(problem.goal, "goal")
        start = world.place_at_rest(problem.start, cfg.settle_time, "start")
        local = LocalPushPlanner(
            world, cfg, np.random.default_rng(problem.seed), workers, stop=lambda: termination.interrupted
        )
        state, pose = world.snapshot(), start
        chain: list[Link] = []
        failures = iterations = 0
        try:
            while True:
                reached = within_tolerance(pose, goal, cfg, problem.symmetry)
                stop_reason = termination.reason(iterations, len(chain) + 1, reached)
                if stop_reason is None and failures >= self.patience:
                    stop_reason = "local_minimum"
                if stop_reason is not None:
                    break
                iterations += 1
                best = greedy_step(local, world, state, pose, goal, cfg)
                if best is None:
                    failures += 1
                else:
                    failures = 0
                    obstacles = obstacle_prediction(world, best.state)
                    chain.append(Link(best.push, best.periods, best.pose, iterations, termination.elapsed(), obstacles))
                    state, pose = best.state, best.pose
                if self.progress is not None:
                    added, now = (pose, len(chain) - 1) if best is not None else (None, -1), termination.elapsed()
                    told = Progress.at(pose, goal, world, iterations, len(chain) + 1, now, *added)
                    there = within_tolerance(pose, goal, cfg, problem.symmetry)
                    self.progress(dataclasses.replace(told, phase="greedy", pushes=len(chain) if there else 0))
        except KeyboardInterrupt:
            stop_reason = "interrupted"
        finally:
            local.close()
        stats = PlanStats(
            iterations=iterations,
            pushes_simulated=local.pushes_simulated,
            sim_steps=local.sim_steps,
            settle_cap_hits=local.settle_cap_hits,
            nodes=len(chain) + 1,
            workers=workers,
        )
        return chain_plan(problem, world, start, goal, chain, stop_reason, termination.elapsed(), stats)


class OmplControl:
    """`ompl-*`: OMPL's control-based planner `algorithm` (RRT, KPIECE1 or EST) over whole pushes.

    OMPL's own loop polls `termination` (as an `ob.PlannerTerminationCondition`, once an iteration): it stops
    on the goal, or where `termination` says, its iterations the propagations and its nodes the poses reached.
    """

    algorithm: ClassVar[str]
    improves: ClassVar[bool] = True
    draws_n: ClassVar[bool] = False
    reports_progress: ClassVar[bool] = False

    def __init__(self, problem: Problem, progress: Callable[[Progress], None] | None = None, workers: int = 1) -> None:
        self.problem = problem

    def solve(self, termination: TerminationCondition) -> Plan:
        from ompl import base as ob
        from ompl import control as oc
        from ompl import util as ou

        problem = self.problem
        cfg = problem.planner
        world = World(problem.scene, problem.symmetry)
        goal = world.placement_pose(problem.goal, "goal")
        start = world.place_at_rest(problem.start, cfg.settle_time, "start")
        steps, caps = world.sim_steps, world.settle_cap_hits  # the start's settling is not the planner's
        with quiet(ou):
            # OMPL draws from one process-wide seed (0 is not allowed): set it again before each plan's
            # planner and samplers are made (OMPL logs, here unheard, that reseeding is unusual).
            ou.RNG.setSeed(problem.seed % (2**31 - 1) + 1)
            x0, x1, y0, y1 = problem.scene.workspace

            space = ob.SE3StateSpace()
            space.setBounds(bounds(ob, [x0, y0, 0.0], [x1, y1, UNIFORM_HEIGHT]))
            controls = oc.RealVectorControlSpace(space, PUSH_UNIFORMS)
            controls.setBounds(bounds(ob, [0.0] * PUSH_UNIFORMS, [1.0] * PUSH_UNIFORMS))
            setup = oc.SimpleSetup(controls)
            si = setup.getSpaceInformation()
            si.setPropagationStepSize(1.0)
            si.setMinMaxControlDuration(1, 1)  # one control = one whole push

            # The simulator state at every pose the tree holds, and the push that led there, by pose.
            known: dict[tuple[float, ...], tuple[np.ndarray, Link | None]] = {_key(start): (world.snapshot(), None)}
            counts = {"propagations": 0}

            def propagate(state: Any, control: Any, duration: float, result: Any) -> None:
                counts["propagations"] += 1
                snapshot = known[_key(_read(state))][0]
                outcome = whole_push(world, problem, snapshot, np.array([control[i] for i in range(PUSH_UNIFORMS)]))
                if outcome is None:
                    _write(result, np.full(7, np.nan))  # invalid: the validity check rejects it
                    return
                push, periods, pose, settled = outcome
                _write(result, pose)
                obstacles = obstacle_prediction(world, settled)
                link = Link(push, periods, pose, counts["propagations"], termination.elapsed(), obstacles)
                known[_key(_read(result))] = (settled, link)

            setup.setStatePropagator(propagate)
            setup.setStateValidityChecker(lambda state: bool(np.all(np.isfinite(_read(state)))))
            first = space.allocState()
            _write(first, start)
            setup.setStartState(first)
            target = _tolerance_goal(ob, si, goal, problem)  # OMPL keeps a raw pointer: hold the Python object
            setup.setGoal(target)
            search = getattr(oc, self.algorithm)(si)
            if hasattr(search, "setGoalBias"):
                search.setGoalBias(cfg.goal_bias)  # RRT: the two-level RRT's goal bias (the bindings expose no other)
            setup.setPlanner(search)

            def reason() -> str | None:
                return termination.reason(counts["propagations"], len(known))

            try:
                status = str(setup.solve(ob.PlannerTerminationCondition(lambda: reason() is not None)))
                # Where the condition did not stop it, OMPL's own verdict (e.g. invalid_start).
                stop_reason = "goal" if setup.haveExactSolutionPath() else reason() or status.lower().replace(" ", "_")
            except KeyboardInterrupt:
                stop_reason = "interrupted"
            chain: list[Link] = []
            if setup.haveSolutionPath():
                path = setup.getSolutionPath()
                chain = [known[_key(_read(path.getState(i)))][1] for i in range(1, path.getStateCount())]
        stats = PlanStats(
            iterations=counts["propagations"],
            pushes_simulated=counts["propagations"],
            sim_steps=world.sim_steps - steps,
            settle_cap_hits=world.settle_cap_hits - caps,
            nodes=len(known),
            workers=1,
        )
        return chain_plan(problem, world, start, goal, chain, stop_reason, termination.elapsed(), stats)


class OmplRRT(OmplControl):
    algorithm = "RRT"


class OmplKPIECE(OmplControl):
    algorithm = "KPIECE1"


class OmplEST(OmplControl):
    algorithm = "EST"


PLANNERS: dict[str, type[Planner]] = {
    "two-level": TwoLevel,
    "two-level-paper": PaperRRT,
    "single-level": SingleLevelRRT,
    "greedy": Greedy,
    "ompl-rrt": OmplRRT,
    "ompl-kpiece": OmplKPIECE,
    "ompl-est": OmplEST,
}
"""Every planner by name: one class with the `Planner` interface each."""
PlannerName = Literal[tuple(PLANNERS)]  # type: ignore[valid-type]


def whole_push(
    world: World, problem: Problem, state: np.ndarray, u: np.ndarray
) -> tuple[Push, int, Pose, np.ndarray] | None:
    """The push `u` picks from `state`, run to the end of its line, then withdrawn and settled.

    (push, control periods, settled pose, settled state), or None if `u` picks no push,
    or the object leaves the table, does not come to rest, or does not move.
    """
    cfg = problem.planner
    world.restore(state)
    before = world.object_pose()
    push = push_ops.push_at_inplace(world, before, u, cfg.push_distance, cfg.push_speed, cfg.dt)
    if push is None:
        return None
    world.restore(state)
    periods = push.periods(cfg.dt)
    if not push_ops.execute(world, push, periods, cfg.dt, cfg.settle_time):
        return None
    pose = moved_pose(world, before)
    return None if pose is None else (push, periods, pose, world.snapshot())


@dataclass(frozen=True)
class Link:
    """One push of a single-chain plan: the push, its control periods, the settled pose, when it was found."""

    push: Push
    periods: int
    pose: Pose
    iteration: int
    time_s: float
    obstacles: np.ndarray | None = None
    """The movable obstacles' settled poses after the push, `(m, 7)`; None when there are none."""


def chain_plan(
    problem: Problem,
    world: World,
    start: Pose,
    goal: Pose,
    chain: list[Link],
    stop_reason: str,
    wall: float,
    stats: PlanStats,
) -> Plan:
    """The Plan of one chain of pushes from `start`; its tree is the chain (`stats.nodes`: what was grown).

    `stats` is what the planner counted; its wall time, steps per second and stop reason are filled in here.
    """
    planned = [
        PlannedPush(k.push, k.periods, k.pose, world.resting_face(k.pose), i + 1, k.obstacles)
        for i, k in enumerate(chain)
    ]
    success = within_tolerance(chain[-1].pose if chain else start, goal, problem.planner, problem.symmetry)
    tree = Tree()
    tree.add(start, -1, 0, 0.0)
    for k in chain:
        tree.add(k.pose, len(tree) - 1, k.iteration, k.time_s)
    stats = dataclasses.replace(
        stats,
        wall_time_s=wall,
        sim_steps_per_s=stats.sim_steps / wall if wall > 0 else 0.0,
        stop_reason="goal" if success else stop_reason,
    )
    return Plan(problem, start, goal, planned, success, tree.to_dict(), list(range(len(chain) + 1)), stats)


def _tolerance_goal(ob: Any, si: Any, goal: Pose, problem: Problem) -> Any:
    """OMPL's goal region for `goal`: distance 0 within the planner's tolerances, else rho.

    Sampleable (it samples the goal pose itself), so that the planners' goal bias works.
    """
    distance = rho_to(goal, problem.scene.diameter, problem.symmetry, problem.planner.free_rotation)

    class ToleranceGoal(ob.GoalSampleableRegion):
        def __init__(self) -> None:
            super().__init__(si)
            self.setThreshold(1e-12)

        def sampleGoal(self, state: Any) -> None:
            _write(state, goal)

        def maxSampleCount(self) -> int:
            return 1

        def distanceGoal(self, state: Any) -> float:
            pose = _read(state)
            if not np.all(np.isfinite(pose)):
                return float("inf")
            return 0.0 if within_tolerance(pose, goal, problem.planner, problem.symmetry) else max(distance(pose), 1e-9)

    return ToleranceGoal()


def _read(state: Any) -> Pose:
    """Our pose `(7,)` [x y z qw qx qy qz] from an OMPL SE(3) state."""
    r = state.rotation()
    return np.array([state.getX(), state.getY(), state.getZ(), r.w, r.x, r.y, r.z])


def _write(state: Any, pose: Pose) -> None:
    state.setXYZ(float(pose[0]), float(pose[1]), float(pose[2]))
    r = state.rotation()
    r.w, r.x, r.y, r.z = (float(v) for v in pose[3:])


def _key(pose: Pose) -> tuple[float, ...]:
    return tuple(float(v) for v in pose)
