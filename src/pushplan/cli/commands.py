"""The `pushplan` commands by name, each the `module:name` of what tyro reads for it, loaded only when asked."""

from __future__ import annotations

import importlib
from typing import Any

COMMANDS = {
    "plan": "pushplan.cli.plan:PlanCommand",
    "replay": "pushplan.cli.replay:replay_plan",
    "view": "pushplan.cli.view:view",
    "simulate": "pushplan.cli.simulate:simulate",
    "faces": "pushplan.cli.faces:faces",
    "execute": "pushplan.cli.execute:execute",
    "robot-sim": "pushplan.cli.robot_sim:robot_sim",
    "calibrate": "pushplan.cli.calibrate:calibrate",
    "experiment": "pushplan.cli.experiment:experiment",
    "bench": "pushplan.cli.bench:bench",
    "plots": "pushplan.cli.plots:plots",
    "plot2d": "pushplan.cli.plot2d:plot2d",
    "pusht": "pushplan.cli.pusht:pusht",
    "pusht-sim": "pushplan.cli.pusht_sim:pusht_sim",
}
"""Every command, as `module:name` of what tyro reads for it: a function whose parameters are its flags, or a
class with a `run(args, heard)` of its own that reads them (`plan`)."""


def command(name: str) -> Any:
    """What tyro reads for command `name`, its module loaded now."""
    module, _, attribute = COMMANDS[name].partition(":")
    return getattr(importlib.import_module(module), attribute)
