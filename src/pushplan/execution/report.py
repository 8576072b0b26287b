"""The records of executions: one execution's result (`TrialResult`) and the report over trials (`ExecutionReport`).

Each is a frozen dataclass; `to_dict()` is what execution.json holds.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
from dataclasses import dataclass
from typing import Any

from pushplan.sim.perturb import Perturbation


@dataclass(frozen=True)
class TrialResult:
    """One execution of a plan (`execute_live`): where it left the object, and what it took."""

    trial: int
    """Which execution (it seeds repairs and replans)."""
    success: bool
    """Whether the object ended within the goal's tolerance, the robot's side never failing."""
    stopped: str | None
    """Why the robot's side stopped execution (`RobotFailure`); None: it never did."""
    translation_error_m: float
    """Distance of the final pose from the goal [m] (NaN where no pose was ever observed)."""
    rotation_error_deg: float
    """Rotation of the final pose from the goal, its symmetry allowed [deg]."""
    final_pose: list[float]
    """The last pose observed, `(7,)`: x, y, z [m] and the quaternion qw, qx, qy, qz."""
    pushes_executed: int
    """Pushes the robot performed."""
    pushes_skipped: int
    """Pushes left out because the finger could not start clear of the object."""
    replans: int
    """Replannings."""
    replan_time_s: float
    """Time spent replanning [s]."""
    repairs: int
    """Repairs tried."""
    repair_time_s: float
    """Time spent planning repairs [s]."""
    factors: dict[str, Any] | None = None
    """The factors of the world it ran on, as JSON (`Factors.to_dict`, or what a robot's hello said); None: unknown."""
    told: bool = False
    """Whether the world was asked its factors (a drawn world, a robot reached): only then has `to_dict` the key."""

    def to_dict(self) -> dict[str, Any]:
        """The result as execution.json's `per_trial` holds it."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("factors", "told")}
        return {**out, "factors": self.factors} if self.told else out

    def end_row(self) -> dict[str, Any]:
        """The record's last row (`execute --record`): the result without its times and factors."""
        return {"kind": "end", **{k: v for k, v in self.to_dict().items() if not k.endswith("time_s")}}

    def in_world(self, factors: dict[str, Any] | None) -> TrialResult:
        """This result, on the world whose factors are `factors`."""
        return dataclasses.replace(self, factors=factors, told=True)


@dataclass(frozen=True)
class ErrorSummary:
    """How far the executions ended from the goal, over the trials."""

    median: float
    p90: float
    """The 90th percentile (the nearest rank)."""
    max: float

    @classmethod
    def of(cls, values: list[float]) -> ErrorSummary:
        """The summary of `values`."""
        ordered = sorted(values)
        return cls(
            statistics.median(ordered), ordered[min(len(ordered) - 1, math.ceil(0.9 * len(ordered)) - 1)], ordered[-1]
        )

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ExecutionReport:
    """The report of executions of a plan (execution.json)."""

    plan_success: bool
    """Whether the plan reached the goal on its model."""
    perturbation: Perturbation | None
    """The ranges the worlds were drawn within; None: a robot's own table."""
    closed_loop: bool
    seed: int
    trials: int
    success_rate: float
    """The fraction of trials that reached the goal."""
    replans: int
    """Replannings, over the trials."""
    replan_time_s: float
    """Time spent replanning, over the trials [s]."""
    repairs: int
    """Repairs tried, over the trials."""
    repair_time_s: float
    """Time spent planning repairs, over the trials [s]."""
    stopped: int
    """How many executions the robot's side stopped."""
    translation_error_m: ErrorSummary
    """The final poses' distances from the goal [m]."""
    rotation_error_deg: ErrorSummary
    """The final poses' rotations from the goal [deg]."""
    per_trial: tuple[TrialResult, ...]

    @classmethod
    def of(
        cls,
        results: list[TrialResult],
        *,
        plan_success: bool,
        perturbation: Perturbation | None,
        closed_loop: bool,
        seed: int,
    ) -> ExecutionReport:
        """The report of the executions `results`, one a trial, of a plan that reached its goal (`plan_success`) or
        not, on worlds drawn within `perturbation` with `seed`."""
        return cls(
            plan_success,
            perturbation,
            closed_loop,
            seed,
            len(results),
            sum(r.success for r in results) / len(results),
            sum(r.replans for r in results),
            sum(r.replan_time_s for r in results),
            sum(r.repairs for r in results),
            sum(r.repair_time_s for r in results),
            sum(r.stopped is not None for r in results),
            ErrorSummary.of([r.translation_error_m for r in results]),
            ErrorSummary.of([r.rotation_error_deg for r in results]),
            tuple(results),
        )

    def to_dict(self) -> dict[str, Any]:
        """The report as execution.json holds it."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return {
            **out,
            "perturbation": None if self.perturbation is None else dataclasses.asdict(self.perturbation),
            "translation_error_m": self.translation_error_m.to_dict(),
            "rotation_error_deg": self.rotation_error_deg.to_dict(),
            "per_trial": [r.to_dict() for r in self.per_trial],
        }
