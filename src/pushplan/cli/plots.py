"""`pushplan plots`: an experiment folder's figures and report."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import tyro


def plots(folder: Annotated[Path, tyro.conf.Positional]) -> int:
    """Figures 1-4 (PNG and PDF), the success table and report.md for an experiment folder.

    Args:
        folder: An experiment's output folder (with results.jsonl).
    """
    from pushplan.render.plots import make_plots

    print(f"wrote {make_plots(folder)}")
    return 0
