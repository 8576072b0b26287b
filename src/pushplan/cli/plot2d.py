"""`pushplan plot2d`: one plan drawn from above."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import tyro

from pushplan.cli.common import writable
from pushplan.errors import PushplanError


def plot2d(
    plan: Annotated[Path, tyro.conf.Positional],
    out: Annotated[Path | None, tyro.conf.arg(help_behavior_hint="(default: PLAN with .png for .json)")] = None,
) -> int:
    """A top-down 2D picture of one plan: the object's outline at the start, after every push and at the end,
    the goal, each push's line as an arrow, obstacles and the workspace (matplotlib).

    Args:
        plan: A plan.json written by `pushplan plan`.
        out: The picture to write (.png, .pdf or .svg).
    """
    from pushplan.render.plots import plot_plan_2d
    from pushplan.result.plan import Plan

    loaded = Plan.load(plan)
    target = out if out is not None else plan.with_suffix(".png")
    if target.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise PushplanError(f"--out must end in .png, .pdf or .svg, got {target}")
    writable(target.parent)
    partial = target.with_name(f".{target.name}.part{target.suffix}")  # whole or not at all
    try:
        plot_plan_2d(loaded, partial)
        partial.replace(target)
    finally:
        partial.unlink(missing_ok=True)
    print(f"wrote {target}")
    return 0
