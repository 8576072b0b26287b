"""Shared small problems: fast to plan, so the suite stays well under CI's limits."""

from __future__ import annotations

import dataclasses
import json
import signal

import pytest

from pushplan import Placement, PlannerConfig, Problem

TIMINGS = {"wall_time_s", "sim_steps_per_s", "workers", "physics_s", "ik_s", "ompl_s", "first_solution_s", "improve_s"}
"""Plan stats that measure time (or the worker count), not what the planner found."""


def without_timings(data: dict) -> dict:
    """A plan's dict form without its timings: what must repeat exactly."""
    data = json.loads(json.dumps(data))
    data["stats"] = {k: v for k, v in data["stats"].items() if k not in TIMINGS}
    data["tree"].pop("time_s")
    return data


def hear_ctrl_c() -> None:
    """For a child process: take Ctrl-C by default, even where the tests run with SIGINT ignored (a background job)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def easy_problem(seed: int = 1, **planner: object) -> Problem:
    """A short straight slide of the polyflap: 6 cm along y, same face, same yaw."""
    cfg = dataclasses.replace(PlannerConfig(), **{"max_iterations": 80, **planner})
    return Problem(start=Placement(0.0, -0.06, 0.0, "a"), goal=Placement(0.0, 0.0, 0.0, "a"), planner=cfg, seed=seed)


@pytest.fixture(scope="session")
def easy_plan():
    from pushplan import plan

    return plan(easy_problem(), workers=2)
