"""The planner's settings (`[planner]`): the paper's N, d, epsilon and budgets, the goal test, improvement and
robust scoring, and their checks."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pushplan.config.checks import _number, _positive
from pushplan.errors import InvalidSetting


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the two-level RRT (Algorithms 1-4)."""

    pushes: int = 8
    """N: random pushes tried per local-planner iteration (the paper: 4, 8, 12)."""
    push_distance: float = 0.05
    """d: how far the push line is extended beyond each surface point [m]."""
    push_speed: float = 0.1
    """Finger speed along the push line [m/s]."""
    dt: float = 0.05
    """Control period: rho is checked every dt of simulated time [s]."""
    epsilon: float = 0.05
    """The local planner stops once rho to its target is below this."""
    max_pushes_per_edge: int = 5
    """Most pushes chained into one tree edge (the paper: typically 2-5)."""
    max_failures: int = 2
    """Local-planner iterations with no improving push (in all, per edge) before it gives up."""
    max_pushes_to_goal: int = 100
    """Most pushes chained into an edge towards the goal: it runs on like greedy while rho falls (the paper's
    planner, `two-level-paper`: `max_pushes_per_edge`, as towards any other target)."""
    greedy_start: int = 20
    """The default planner (`two-level`) first runs the greedy planner, giving up after this many rounds of N pushes
    in a row lower rho no further, unless a fixture crosses the straight way from start to goal: where it reaches
    the goal its chain is the first solution, and the tree's plan, searched for as with 0 (off), replaces it once
    found (see `planning.two_level.TwoLevel`)."""
    goal_bias: float = 0.5
    """Probability that RANDOM STATE returns the goal."""
    goal_backoff: int = 0
    """After this many goal-directed extensions in a row that bring no node closer to the goal, the goal
    bias halves (again after as many more, down to an eighth); a node closer to the goal restores it.
    0: the goal bias stays as it is."""
    sampling: Literal["stable", "uniform"] = "stable"
    """RANDOM STATE: `stable` resting poses on the table, or the paper's `uniform` SE(3)."""
    goal_tolerance_m: float = 0.02
    """The goal is reached within this translation [m] ..."""
    goal_tolerance_deg: float = 10.0
    """... and this rotation [deg]."""
    goal_coverage: float | None = None
    """A goal of overlap, not distance: the goal is reached when the object's footprint covers more than this share
    of the goal's (gym-pusht's Push-T: 0.95), and the tolerances above do not apply; None: they do.
    The planar model's goal test (`[model] kind = "planar"`)."""
    time_limit: float = 300.0
    """Wall-clock budget [s]."""
    max_nodes: int = 20_000
    """Most nodes in the tree (a trap grows a tree of 1000 within a minute: the time limit is the budget that binds)."""
    max_iterations: int = 100_000
    """Most RRT iterations (candidate poses drawn)."""
    settle_time: float = 3.0
    """Longest simulated time allowed for the object to come to rest after a push [s]."""
    improve: float = 60.0
    """Most wall time spent improving (shortening) a solution once found [s], within the time limit; 0: none."""
    improve_tries: int = 400
    """Most candidate changes tried while improving (with `improve_patience`, a count budget: the same seed, the
    same improved plan)."""
    improve_patience: int = 8
    """Improving a plan of n pushes stops after this x n candidate changes in a row (at least 5) change nothing."""
    improve_effort: float = 1.0
    """Shortening stops when it stops paying: once the steps it has simulated since its last gain pass this x
    (n - 1) x the steps the search simulated to its first solution (n: the plan's pushes, n - 1 the most it can
    still save: a plan of 2 pushes has little left to gain). Counted in simulated steps, not seconds, so the plan
    is the same on any machine. 0: no such limit (the time limits, `improve_tries` and `improve_patience` only)."""
    robust: int = 0
    """K: score every candidate push also on K perturbed copies of the model (0: on the model alone)."""
    robust_mode: Literal["expected", "worst"] = "expected"
    """Score of a candidate over the model and its copies: the mean rho, or the largest."""
    robust_friction: float = 0.3
    """Copies' friction factors lie within 1 +- this."""
    robust_mass: float = 0.2
    """Copies' mass factors lie within 1 +- this."""
    robust_com: float = 0.01
    """Copies' centre of mass is moved by up to this [m]."""
    robust_pose: float = 0.005
    """Copies' object is moved by up to this [m] and turned by up to this [rad] before the push."""

    @property
    def free_rotation(self) -> bool:
        """Does the goal leave the orientation free (a rotation tolerance of 180 degrees: position only)?

        Then every planner judges pushes by the position half of rho alone (`geometry.poses.rho_to`)."""
        return self.goal_tolerance_deg >= 180.0


def validate_planner(cfg: PlannerConfig) -> None:
    if not isinstance(cfg.robust, int) or isinstance(cfg.robust, bool) or not 0 <= cfg.robust <= 64:
        raise InvalidSetting("planner.robust", f"must be an integer from 0 to 64, got {cfg.robust!r}")
    if cfg.robust_mode not in ("expected", "worst"):
        raise InvalidSetting("planner.robust_mode", f"must be expected or worst, got {cfg.robust_mode!r}")
    for name, upper in (("robust_friction", 0.9), ("robust_mass", 0.9), ("robust_com", 0.05), ("robust_pose", 0.05)):
        _positive(f"planner.{name}", getattr(cfg, name), upper=upper, allow_zero=True)
    positive = ("pushes", "max_pushes_per_edge", "max_failures", "max_pushes_to_goal", "max_nodes", "max_iterations")
    for name in (*positive, "improve_patience"):
        value = getattr(cfg, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise InvalidSetting(f"planner.{name}", f"must be a positive integer, got {value!r}")
    # The line's start must leave the finger outside the object: d above the tip radius.
    if not (_number(cfg.push_distance) and 0.02 <= cfg.push_distance <= 1.0):
        raise InvalidSetting("planner.push_distance", f"must be a number from 0.02 to 1 m, got {cfg.push_distance!r}")
    _positive("planner.push_speed", cfg.push_speed, upper=2.0)
    _positive("planner.dt", cfg.dt, upper=1.0)
    _positive("planner.epsilon", cfg.epsilon, upper=1.0)
    _positive("planner.goal_tolerance_m", cfg.goal_tolerance_m, upper=1.0)
    _positive("planner.goal_tolerance_deg", cfg.goal_tolerance_deg, upper=180.0)
    if cfg.goal_coverage is not None and not (_number(cfg.goal_coverage) and 0.0 < cfg.goal_coverage < 1.0):
        raise InvalidSetting("planner.goal_coverage", f"must be a share above 0 and below 1, got {cfg.goal_coverage!r}")
    _positive("planner.time_limit", cfg.time_limit, upper=1e7)
    _positive("planner.settle_time", cfg.settle_time, upper=60.0)
    _positive("planner.goal_bias", cfg.goal_bias, upper=1.0, allow_zero=True)
    _positive("planner.improve", cfg.improve, upper=1e7, allow_zero=True)
    _positive("planner.improve_effort", cfg.improve_effort, upper=1e6, allow_zero=True)
    for name in ("improve_tries", "goal_backoff", "greedy_start"):
        value = getattr(cfg, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise InvalidSetting(f"planner.{name}", f"must be a non-negative integer (0: off), got {value!r}")
    if cfg.sampling not in ("stable", "uniform"):
        raise InvalidSetting("planner.sampling", f"must be stable or uniform, got {cfg.sampling!r}")
