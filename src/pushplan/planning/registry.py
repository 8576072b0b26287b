"""Every planner behind one interface, `plan_with(name, problem, budget) -> Plan`, on the same push action space.

- `two-level`: greedy's chain first (`greedy_start`: where greedy reaches the goal, the first
  solution; not where a fixture crosses the straight way), then the paper's planner
  (`pushplan.planning.two_level`), whose plan replaces the chain; then shortened (`pushplan.planning.improve`), as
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
from typing import Any, Literal

from pushplan.config.planner import PlannerConfig
from pushplan.config.problem import Problem
from pushplan.errors import PushplanError, did_you_mean
from pushplan.planar.plans import PlanarPushPlanner
from pushplan.planning.base import Planner, Progress, StopReason, TerminationCondition, default_workers
from pushplan.planning.greedy import Greedy
from pushplan.planning.improve import improve
from pushplan.planning.ompl import OmplEST, OmplKPIECE, OmplRRT
from pushplan.planning.two_level import PaperRRT, SingleLevelRRT, TwoLevel
from pushplan.result.plan import Plan


def plan(
    problem: Problem,
    progress: Callable[[Progress], None] | None = None,
    workers: int | None = None,
    *,
    planner: str | None = None,
    seed: int | None = None,
    **settings: Any,
) -> Plan:
    """Plan pushes for `problem` with `planner` (default: its model's, `two-level` on MuJoCo), `workers` simulating
    candidates (all cores).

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
    name: str | None,
    problem: Problem,
    budget: float | None = None,
    workers: int | None = 1,
    progress: Callable[[Progress], None] | None = None,
    termination: TerminationCondition | None = None,
) -> Plan:
    """Plan `problem` with the planner called `name` (None: its model's, `DEFAULT_PLANNERS`) within `budget` seconds
    (default: the problem's time limit).

    `workers` workers (None: all cores) simulate candidate pushes for the planners that
    draw N at a time (the plan does not depend on it); OMPL's planners run on one.
    `progress` is told after every iteration of the two-level planners and every round of
    greedy (`reports_progress`; the default planner tells greedy's start, then the tree). The first
    solution is then improved (`pushplan.planning.improve`) within what is left of the budget,
    except by `two-level-paper`; `stats` has `first_solution_s` (when the first plan that
    reaches the goal was found, `two-level`'s greedy chain where greedy got there; None if
    none was) and `improve_s`, and `wall_time_s` is the search's and the improvement's.
    `termination` (default: the problem's budget) is polled by the search and the improvement alike: its
    `interrupt()` (the command's Ctrl-C) stops either at once, with the best plan so far, and an interrupted
    search is not improved. The last report to `progress` (phase "done") has the plan's own counts.
    """
    workers = default_workers() if workers is None else workers
    name = DEFAULT_PLANNERS[problem.model.kind] if name is None else name
    if name not in PLANNERS:
        raise PushplanError(
            f"unknown planner {name!r}{did_you_mean(name, PLANNERS)}; choose from {', '.join(PLANNERS)}"
        )
    kind = PLANNERS[name]
    if kind.model != problem.model.kind:
        raise PushplanError(
            f"the {name} planner plans with the {kind.model} model, this problem's is {problem.model.kind} "
            f"([model] kind): plan it with --planner {DEFAULT_PLANNERS[problem.model.kind]}"
        )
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
    if kind.improves and s.stop_reason != StopReason.INTERRUPTED:
        budget_s = problem.planner.time_limit - wall
        result = improve(result, workers=workers, budget_s=budget_s, termination=termination, progress=progress)
        result.stats = dataclasses.replace(result.stats, wall_time_s=wall + (result.stats.improve_s or 0.0))
    if progress is not None:
        progress(Progress.of_plan(result))
    return result


PLANNERS: dict[str, type[Planner]] = {
    "two-level": TwoLevel,
    "two-level-paper": PaperRRT,
    "single-level": SingleLevelRRT,
    "greedy": Greedy,
    "ompl-rrt": OmplRRT,
    "ompl-kpiece": OmplKPIECE,
    "ompl-est": OmplEST,
    "planar": PlanarPushPlanner,
}
"""Every planner by name: one class with the `Planner` interface each."""
DEFAULT_PLANNERS = {"mujoco": "two-level", "planar": "planar"}
"""The planner a problem gets when none is named, by its model (`[model] kind`)."""
PlannerName = Literal[tuple(PLANNERS)]  # type: ignore[valid-type]
