"""`pushplan view`: a plan in the browser."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import tyro


def view(plan: Annotated[Path, tyro.conf.Positional], port: int = 8080, host: str = "127.0.0.1") -> int:
    """Look around a plan in the browser: the scene in 3D, a timeline over its pushes, the tree (until Ctrl-C).

    Needs the optional extra: pip install 'pushplan[view]'.

    Args:
        plan: A plan.json written by `pushplan plan`.
        port: Port to serve the page on (0: any free port; a busy one: the next free one).
        host: Address to serve on (127.0.0.1: this machine only; from elsewhere, forward the port:
            ssh -L 8080:127.0.0.1:8080 HOST).
    """
    from pushplan.result.plan import Plan
    from pushplan.viewer import require_viser, view_plan

    loaded = Plan.load(plan)
    require_viser()
    view_plan(loaded, host, port)
    return 0
