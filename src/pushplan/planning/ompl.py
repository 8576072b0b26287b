"""OMPL's control-based planners as baselines: `ompl-rrt`, `ompl-kpiece`, `ompl-est`.

The OMPL state is the object's pose (SE(3)); the simulator state that goes with it is kept beside, keyed by the
pose, so that a propagation restores it exactly. The control is a vector of PUSH_UNIFORMS numbers in [0, 1] that
`pushes.push_at_inplace` maps to a push line, the same map the two-level planner's sampler draws through; one
propagation simulates that whole push, then withdraws the finger and settles."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from pushplan._ompl import bounds, quiet
from pushplan.actions import pushes as push_ops
from pushplan.actions.pushes import PUSH_UNIFORMS, Push
from pushplan.config.problem import Problem
from pushplan.geometry.poses import GoalRegion, Pose, rho_to
from pushplan.planning.base import Link, Progress, StopReason, TerminationCondition, chain_plan
from pushplan.planning.simulate import moved_pose
from pushplan.planning.two_level import UNIFORM_HEIGHT
from pushplan.result.plan import Plan, PlanStats, obstacle_prediction
from pushplan.sim.world import World


class OmplControl:
    """`ompl-*`: OMPL's control-based planner `algorithm` (RRT, KPIECE1 or EST) over whole pushes.

    OMPL's own loop polls `termination` (as an `ob.PlannerTerminationCondition`, once an iteration): it stops
    on the goal, or where `termination` says, its iterations the propagations and its nodes the poses reached.
    """

    algorithm: ClassVar[str]
    improves: ClassVar[bool] = True
    draws_n: ClassVar[bool] = False
    reports_progress: ClassVar[bool] = False
    model: ClassVar[str] = "mujoco"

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
                status = setup.solve(ob.PlannerTerminationCondition(lambda: reason() is not None))
                # Where the condition did not stop it, OMPL's own verdict (e.g. invalid_start).
                exact = setup.haveExactSolutionPath()
                stop_reason = StopReason.GOAL if exact else reason() or StopReason.of_ompl(status)
            except KeyboardInterrupt:
                stop_reason = StopReason.INTERRUPTED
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


def _tolerance_goal(ob: Any, si: Any, goal: Pose, problem: Problem) -> Any:
    """OMPL's goal region for `goal`: distance 0 within the planner's tolerances, else rho.

    Sampleable (it samples the goal pose itself), so that the planners' goal bias works.
    """
    distance = rho_to(goal, problem.scene.diameter, problem.symmetry, problem.planner.free_rotation)
    region = GoalRegion.of(goal, problem.planner, problem.symmetry)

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
            return 0.0 if pose in region else max(distance(pose), 1e-9)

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
