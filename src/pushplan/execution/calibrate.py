"""Calibration: the scene's friction, mass, centre of mass and support fitted to recorded pushes.

Each recorded push (`execute --record`: pose before, push as performed, pose after) is
run on the model from its observed start; the fit moves the object-table and
finger-object friction, the mass, the centre of mass and, for an object made of boxes,
where its faces bear on the table (`SceneConfig.support`) until the simulated outcomes
match the observed ones. The last is what lets the model turn as another engine's object
does: MuJoCo's box bears on its corners, the most resistance to a turn a face can give,
and PyBullet's box turns about half as much again under the same off-centre push
(docs/pybullet.md); no friction, mass or centre of mass makes up for that.

The optimiser is scipy's Nelder-Mead: a simulated push's outcome is piecewise smooth in
these parameters (contacts start and stop, the object sticks or slips), which makes
finite-difference gradients (least_squares) unreliable; a derivative-free simplex over 6
or 7 numbers needs a few hundred simulations of the record,
well within reach, and starting at the nominal model it stays there when the records
agree with it.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from scipy.optimize import minimize

from pushplan.actions import pushes as push_ops
from pushplan.actions.pushes import Push
from pushplan.config.problem import Problem
from pushplan.config.scene import SUPPORT_MIN, SceneConfig
from pushplan.errors import PushplanError, short
from pushplan.execution.robot_io import Observation, observation_of, push_of
from pushplan.geometry.poses import rotation_error_deg, translation_error
from pushplan.sim.build import set_support_inplace
from pushplan.sim.kinds import make_object
from pushplan.sim.perturb import movable_com
from pushplan.sim.world import World

PARAMETERS = ("friction", "finger_friction", "mass", "com_x", "com_y", "com_z", "support")
"""What is fitted: friction and mass as factors of the model's, the centre of mass's shift in the body frame [m],
and (an object with boxes only) the support, from SUPPORT_MIN to 1."""
COM_UNIT = 0.01
"""The optimiser moves the centre of mass in centimetres (so all six numbers are of order 1) ..."""
COM_RANGE = 0.05
"""... by at most this [m] along each axis, and never out of the object's bounding box."""
TRANSLATION_UNIT = 0.01
"""A push's outcome error counts 1 cm ..."""
ROTATION_UNIT = 5.0
"""... as much as 5 degrees (the closed loop's drift tolerance)."""
UNTOUCHED_M, UNTOUCHED_DEG = 0.001, 0.5
"""A recorded push that moved the object less than this [m] and [deg] never touched it: it says nothing of physics."""


@dataclass(frozen=True)
class RecordedPush:
    """One recorded push: line `row` of its file."""

    row: int
    before: Observation
    push: Push
    periods: int
    dt: float
    after: Observation
    trial: int | None = None
    """The execution (`execute`'s trial) it was recorded in ..."""
    world: str | None = None
    """... and the world that execution ran on (`execution.in_world`; None: one a robot did not name)."""
    factors: dict[str, Any] | None = None
    """That world's drawn factors, where known (`perturbation.Perturbation.draw`)."""


@dataclass(frozen=True)
class Scales:
    """Fitted factors of the model's parameters."""

    friction: float
    """Of the table's friction under the object."""
    finger_friction: float
    """Of the finger's friction."""
    mass: float
    """Of the object's mass."""


@dataclass(frozen=True)
class Residual:
    """How far the simulated outcomes of the recorded pushes are from the observed ones."""

    median_cm: float
    median_deg: float
    rms_cm: float
    rms_deg: float

    @classmethod
    def of(cls, errors: np.ndarray) -> Residual:
        """The residual of `errors` `(n, 2)`, each push's [m] and [deg]."""
        return cls(
            float(np.median(errors[:, 0]) * 100),
            float(np.median(errors[:, 1])),
            float(math.sqrt(np.mean(errors[:, 0] ** 2)) * 100),
            float(math.sqrt(np.mean(errors[:, 1] ** 2))),
        )


@dataclass(frozen=True)
class Calibration:
    """What `calibrate` fitted, and how well the model agrees with the record before and after."""

    factors: Scales
    com_shift_m: list[float]
    """The centre of mass's shift from the model's, in the body frame [m]."""
    com_offset: list[float]
    """The scene's com_offset with that shift [m]."""
    friction: float
    """The fitted friction coefficients: the table's under the object ..."""
    finger_friction: float
    """... and the finger's."""
    mass_kg: float
    """The fitted mass [kg]."""
    support: float | None
    """The fitted support (`SceneConfig.support`); the scene's where it is not fitted."""
    pushes: int
    """Pushes fitted."""
    evaluations: int
    """Simulations of the whole record."""
    before: Residual
    """On the model."""
    after: Residual
    """Calibrated."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def read_records(path: Path, problem: Problem, trial: int | None = None) -> tuple[list[RecordedPush], list[int]]:
    """The pushes recorded in `path` (`execute --record`), those of execution `trial` if given, and the rows of those
    that never touched the object.

    PushplanError naming the row for a row that is not a recorded push (not JSON, keys
    missing, a pose not 7 finite numbers ...), when no push is recorded, or when the pushes come from more than one
    world (`one_world`).
    """
    robot = World(problem.scene).robot
    pushes, untouched = [], []
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as err:
        raise PushplanError(f"cannot read {path}: {err.strerror}") from None
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            if row.get("kind") != "push":
                continue  # `failed` (outcome unseen) and `end` rows carry no outcome to fit
            before, after = observation_of(row["before"]), observation_of(row["after"])
            push, periods, dt = push_of(robot, row["performed"])
            recorded = RecordedPush(number, before, push, periods, dt, after, *_provenance(row))
        except (ValueError, KeyError, TypeError, AttributeError, PushplanError) as err:
            raise PushplanError(f"{path} row {number} is not a recorded push: {err}") from None
        if trial is not None and recorded.trial != trial:
            continue
        moved_m = translation_error(before.pose, after.pose)
        if moved_m < UNTOUCHED_M and rotation_error_deg(before.pose, after.pose, problem.symmetry) < UNTOUCHED_DEG:
            untouched.append(number)
        else:
            pushes.append(recorded)
    if not pushes:
        which = "" if trial is None else f" in trial {trial}"
        raise PushplanError(f"{path} has no recorded push{which} that moved the object (rows {untouched or 'none'})")
    one_world(pushes, path)
    return pushes, untouched


def _provenance(row: dict[str, Any]) -> tuple[int | None, str | None, dict[str, Any] | None]:
    """A record row's trial, world and factors (each None where the row does not say)."""
    trial, world, factors = row.get("trial"), row.get("world"), row.get("factors")
    if trial is not None and not (isinstance(trial, int) and not isinstance(trial, bool)):
        raise ValueError(f"trial must be an integer, got {short(trial)}")
    if world is not None and not isinstance(world, str):
        raise ValueError(f"world must be a string, got {short(world)}")
    if factors is not None and not isinstance(factors, dict):
        raise ValueError(f"factors must be a table, got {short(factors)}")
    return trial, world, factors


def one_world(pushes: list[RecordedPush], path: Path) -> None:
    """Refuse pushes recorded in different worlds (`execute --trials K` on perturbed worlds, or against a
    `robot-sim --perturb`): one fit of friction and mass over them all describes none of them (three worlds of
    friction x0.74, x0.77 and x1.19 fit x0.65), so the user picks one with `--trial`. Pushes of a robot that names
    no world are one table's, whatever their trial, and fit together."""
    worlds: dict[str | None, RecordedPush] = {}
    for rec in pushes:
        worlds.setdefault(rec.world, rec)
    if len(worlds) < 2:
        return
    said = []
    for world, rec in worlds.items():
        f = rec.factors
        drawn = f": friction x{f['friction']:.3f}, mass x{f['mass']:.3f}" if isinstance(f, dict) and "mass" in f else ""
        said.append(f"trial {rec.trial} ({world or 'unnamed'}{drawn})")
    trials = sorted({rec.trial for rec in pushes if rec.trial is not None})
    raise PushplanError(
        f"{path} holds pushes from {len(worlds)} different worlds, {', '.join(said)}: one fit of them all would "
        f"describe none of them; fit one world with --trial T (trials here: {', '.join(map(str, trials))})"
    )


class Fit:
    """The model of `problem` with parameters `x` (as `PARAMETERS`, the CoM in COM_UNIT), run on recorded pushes."""

    def __init__(self, problem: Problem, pushes: list[RecordedPush], *, support: bool = True) -> None:
        """`support`: fit the support too, where the object has boxes (False: the model exactly as the scene is)."""
        self.problem = problem
        self.pushes = pushes
        shape = make_object(problem.scene)
        self.supported = support and any(g.type == "box" for g in shape.geoms)
        """Whether the support is fitted (it shapes boxes' contacts alone); the model then has its plates."""
        scene = movable_com(problem.scene)
        if self.supported and scene.support is None:
            scene = dataclasses.replace(scene, support=1.0)  # on the corners, as without plates
        self.world = World(scene)
        model = self.world.model
        self.nominal = [model.geom_friction.copy(), model.body_mass.copy(), model.body_inertia.copy()]
        self.nominal.append(model.body_ipos.copy())
        self.evaluations = 0

    def errors(self, x: np.ndarray) -> np.ndarray:
        """`(n, 2)`: each push's outcome error on the model with parameters `x`, [m] and [deg]."""
        world, model = self.world, self.world.model
        model.geom_friction[:], model.body_mass[:], model.body_inertia[:], model.body_ipos[:] = self.nominal
        world.perturb_inplace(x[0], x[1], x[2], np.asarray(x[3:6]) * COM_UNIT)
        if self.supported:
            set_support_inplace(model, world.shape, float(x[6]))
        self.evaluations += 1
        out = np.zeros((len(self.pushes), 2))
        for k, rec in enumerate(self.pushes):
            world.place_object(rec.before.pose)
            if rec.before.configuration is not None:
                world.driver.hold(rec.before.configuration)
            push_ops.execute(world, rec.push, rec.periods, rec.dt, self.problem.planner.settle_time)
            pose = world.object_pose()
            rotation = rotation_error_deg(pose, rec.after.pose, self.problem.symmetry)
            out[k] = translation_error(pose, rec.after.pose), rotation
        return out

    def cost(self, x: np.ndarray) -> float:
        """Mean squared outcome error, 1 cm counted as 5 degrees."""
        errors = self.errors(x)
        return float(np.mean((errors[:, 0] / TRANSLATION_UNIT) ** 2 + (errors[:, 1] / ROTATION_UNIT) ** 2))


def calibrate(problem: Problem, pushes: list[RecordedPush], *, max_evaluations: int = 300) -> Calibration:
    """Fit `PARAMETERS` to `pushes`, from the nominal model; the fitted values and the residuals before and after."""
    nominal = Fit(problem, pushes, support=False)
    before = nominal.errors(np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]))
    fit = Fit(problem, pushes)
    support = 1.0 if problem.scene.support is None else problem.scene.support
    x0 = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0, support][: 7 if fit.supported else 6])
    steps = [0.15, 0.15, 0.1, 0.5, 0.5, 0.5, -0.2 if support > SUPPORT_MIN + 0.3 else 0.2][: len(x0)]
    simplex = np.vstack([x0, x0 + np.diag(steps)])
    # The fitted centre of mass is written as the scene's com_offset, which must lie in the bounding box.
    offset = np.zeros(3) if problem.scene.com_offset is None else np.asarray(problem.scene.com_offset, dtype=float)
    low = np.maximum(fit.world.shape.hull.min(axis=0) - offset, -COM_RANGE) / COM_UNIT
    high = np.minimum(fit.world.shape.hull.max(axis=0) - offset, COM_RANGE) / COM_UNIT
    bounds = [(0.1, 3.0)] * 3 + list(zip(low.tolist(), high.tolist(), strict=True)) + [(SUPPORT_MIN, 1.0)]
    result = minimize(
        fit.cost,
        x0,
        method="Nelder-Mead",
        bounds=bounds[: len(x0)],
        options={"maxfev": max_evaluations, "initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-4},
    )
    # Only a better fit than the model itself (without plates, where it has none) changes it.
    better = result.fun < nominal.cost(x0[:6])
    x = result.x if better else x0
    after = fit.errors(x) if better else before
    scales = Scales(*(float(v) for v in x[:3]))
    scene = problem.scene
    body = mujoco.mj_name2id(fit.world.model, mujoco.mjtObj.mjOBJ_BODY, "object")
    mass = fit.nominal[1][body]  # the model's mass, the object's default or the scene's
    return Calibration(
        factors=scales,
        com_shift_m=[float(v) * COM_UNIT for v in x[3:6]],
        com_offset=_inside(offset + x[3:6] * COM_UNIT, fit.world.shape.hull),
        friction=scene.friction * scales.friction,
        finger_friction=scene.finger_friction * scales.finger_friction,
        mass_kg=float(mass) * scales.mass,
        support=float(x[6]) if fit.supported and better else scene.support,
        pushes=len(pushes),
        evaluations=nominal.evaluations + fit.evaluations,
        before=Residual.of(before),
        after=Residual.of(after),
    )


def fitted_scene(scene: SceneConfig, fit: Calibration) -> SceneConfig:
    """`scene` with the physical parameters of a `calibrate` result: the model a calibrated problem plans on."""
    return dataclasses.replace(
        scene,
        friction=fit.friction,
        finger_friction=fit.finger_friction,
        mass=fit.mass_kg,
        com_offset=tuple(fit.com_offset),
        support=fit.support,
    )


def _inside(offset: np.ndarray, hull: np.ndarray) -> list[float]:
    """`offset` [m] as the scene's com_offset: clipped into the bounding box of `hull` (the optimiser's bounds, to
    rounding)."""
    return np.clip(offset, hull.min(axis=0), hull.max(axis=0)).tolist()
