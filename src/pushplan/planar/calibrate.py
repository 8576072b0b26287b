"""Calibrating the planar model on recorded pushes: its friction, limit-surface ratio and turning centre.

A record is what a planar table did with one stroke: the object's pose before and after, and the path the
disc's centre really took (the table's own measurement, one point per control step). The model pushes the
disc along that path from the pose before; the fit minimises the mean distance between its prediction and the
pose after (position and turn, the turn weighed by the outline's turning arm, as the planner weighs it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from pushplan.planar.model import PlanarModel, PlanarParams
from pushplan.planar.planner import wrap
from pushplan.planar.shape import Footprint

MU_MAX = 1.0
SHIFT_MAX_M = 0.03


@dataclass(frozen=True)
class StrokeRecord:
    """One recorded stroke: poses `(3,)` before and after, the disc's measured path `(n, 2)` [m]."""

    before: np.ndarray
    path: np.ndarray
    after: np.ndarray

    @classmethod
    def of(cls, row: dict) -> StrokeRecord:
        return cls(np.asarray(row["before"], float), np.asarray(row["path"], float), np.asarray(row["after"], float))


@dataclass(frozen=True)
class PredictionError:
    """How far a model's predictions of recorded strokes land from what the table did (medians and means)."""

    median_m: float
    median_deg: float
    mean_m: float
    mean_deg: float

    def __str__(self) -> str:
        medians = f"{1000 * self.median_m:.2f} mm / {self.median_deg:.2f} deg"
        return f"{medians} (means {1000 * self.mean_m:.2f} / {self.mean_deg:.2f})"


@dataclass(frozen=True)
class PlanarFit:
    """A calibration's result: the fitted numbers and the errors before and after."""

    params: PlanarParams
    before: PredictionError
    after: PredictionError
    evaluations: int


def predict(model: PlanarModel, records: list[StrokeRecord], *, step: float = 1e-3) -> np.ndarray:
    """The poses `(K, 3)` the model predicts after each record's path, all records at once."""
    longest = max(len(r.path) for r in records)
    paths = np.stack([np.concatenate([r.path, np.repeat(r.path[-1:], longest - len(r.path), 0)]) for r in records])
    poses = np.stack([r.before for r in records])
    for j in range(longest - 1):
        moving = np.flatnonzero(np.any(paths[:, j] != paths[:, j + 1], axis=1))
        if len(moving):
            track, _ = model.sweep(poses[moving], paths[moving, j], paths[moving, j + 1], step=step)
            poses[moving] = track[-1]
    return poses


def errors(model: PlanarModel, records: list[StrokeRecord], *, step: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Per record, the predicted pose's distance from the recorded one [m] and its turn from it [deg]."""
    predicted = predict(model, records, step=step)
    after = np.stack([r.after for r in records])
    return np.linalg.norm(predicted[:, :2] - after[:, :2], axis=1), np.degrees(
        np.abs(wrap(predicted[:, 2] - after[:, 2]))
    )


def summary(model: PlanarModel, records: list[StrokeRecord]) -> PredictionError:
    m, deg = errors(model, records)
    return PredictionError(float(np.median(m)), float(np.median(deg)), float(np.mean(m)), float(np.mean(deg)))


def fit(
    footprint: Footprint,
    radius: float,
    records: list[StrokeRecord],
    start: PlanarParams | None = None,
    *,
    max_evaluations: int = 150,
    step: float = 1e-3,
) -> PlanarFit:
    """Fit mu, the limit surface's ratio and the turning centre's shift to `records` (Nelder-Mead, bounded);
    `step` [m]: the model's step along the recorded paths."""
    if not records:
        raise ValueError("calibrating needs at least one recorded stroke")
    start = start or PlanarParams()
    arm = footprint.turn_arm
    g0 = start.gyration or footprint.gyration

    def params_of(x: np.ndarray) -> PlanarParams:
        return PlanarParams(float(x[0]), float(x[1]), (float(x[2]), float(x[3])))

    def cost(x: np.ndarray) -> float:
        m, deg = errors(PlanarModel(footprint, radius, params_of(x)), records, step=step)
        return float(np.mean(np.sqrt(m * m + (arm * np.radians(deg)) ** 2)))

    x0 = np.array([start.mu, g0, *start.cog_shift])
    bounds = [(0.0, MU_MAX), (0.3 * g0, 2.0 * g0), (-SHIFT_MAX_M, SHIFT_MAX_M), (-SHIFT_MAX_M, SHIFT_MAX_M)]
    simplex = np.array([x0] + [x0 + np.eye(4)[i] * s for i, s in enumerate((0.1, 0.2 * g0, 0.01, 0.01))])
    simplex = np.clip(simplex, [b[0] for b in bounds], [b[1] for b in bounds])
    result = minimize(
        cost,
        x0,
        method="Nelder-Mead",
        bounds=bounds,
        options={"maxfev": max_evaluations, "initial_simplex": simplex, "xatol": 1e-5, "fatol": 1e-7},
    )
    fitted = params_of(result.x)
    before = summary(PlanarModel(footprint, radius, start), records)
    after = summary(PlanarModel(footprint, radius, fitted), records)
    return PlanarFit(fitted, before, after, int(result.nfev))
