"""`pushplan calibrate`: a scene fitted to recorded pushes."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated, Any

import tyro

from pushplan.cli.common import console, writable
from pushplan.errors import PushplanError


def calibrate(
    records: Annotated[Path, tyro.conf.Positional],
    problem: Path,
    out: Path,
    max_evaluations: int = 300,
    trial: Annotated[int | None, tyro.conf.arg(help_behavior_hint="(default: every push recorded)")] = None,
) -> int:
    """Fit the scene's friction, mass, centre of mass and support to recorded pushes; write the problem with them.

    Pushes recorded in different worlds (execute --trials K on perturbed worlds, or against robot-sim --perturb,
    each trial a world of its own) are refused: fit one world with --trial.

    Args:
        records: Pushes recorded by `execute --record` (JSON lines).
        problem: The problem they were executed on: a plan.json, or a problem file (.toml).
        out: The calibrated problem file (.toml) to write.
        max_evaluations: Most simulations of the whole record the optimiser (Nelder-Mead) may run.
        trial: Fit only the pushes of this execution (execute's trial, as the records' `trial` names it).
    """
    from pushplan.config.problem import Problem
    from pushplan.execution.calibrate import calibrate as fit
    from pushplan.execution.calibrate import fitted_scene, read_records
    from pushplan.result.plan import Plan

    loaded = Problem.load(problem) if problem.suffix == ".toml" else Plan.load(problem).problem
    if max_evaluations < 1:
        raise PushplanError(f"--max-evaluations must be a positive integer, got {max_evaluations}")
    if out.suffix != ".toml":
        raise PushplanError(f"--out must be a .toml problem file, got {out}")
    writable(out.parent)
    if trial is not None and trial < 0:
        raise PushplanError(f"--trial must be a non-negative integer, got {trial}")
    pushes, untouched = read_records(records, loaded, trial)
    if untouched:
        print(f"not fitted: rows {', '.join(map(str, untouched))} of {records} never moved the object")
    with console.status(f"fitting {len(pushes)} pushes ..."):
        fitted = fit(loaded, pushes, max_evaluations=max_evaluations)
    _say(fitted)
    partial = out.with_name(out.name + ".part")
    dataclasses.replace(loaded, scene=fitted_scene(loaded.scene, fitted)).save(partial)
    partial.replace(out)
    print(f"wrote {out}")
    return 0


def _say(fitted: dict[str, Any]) -> None:
    """Print how well the model and the calibrated scene predict the pushes, and what was fitted."""
    b, a = fitted.before, fitted.after
    print(
        f"outcome error per push, median: {b.median_cm:.2f} cm / {b.median_deg:.2f} deg on the model, "
        f"{a.median_cm:.2f} cm / {a.median_deg:.2f} deg calibrated ({fitted.evaluations} simulations)"
    )
    f = fitted.factors
    shift, offset = (", ".join(f"{v * 1000:+.1f}" for v in mm) for mm in (fitted.com_shift_m, fitted.com_offset))
    print(
        f"friction {fitted.friction:.3f} (x{f.friction:.3f}), finger friction {fitted.finger_friction:.3f} "
        f"(x{f.finger_friction:.3f}), mass {fitted.mass_kg:.4f} kg (x{f.mass:.3f}), "
        f"centre of mass shifted ({shift}) mm: com_offset ({offset}) mm"
        + ("" if fitted.support is None else f", support {fitted.support:.2f}")
    )
