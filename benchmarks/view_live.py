"""What watching the planner live (`pushplan plan --view`) costs in planning time.

    python benchmarks/view_live.py [--seeds 5] [--robot finger] [--workers 1] [--browser]

Plans the default problem for each seed three ways, interleaved: without the viewer,
with the live page served (no browser on it: the browser is on another machine), and,
with --browser, with headless Chromium on the page too, on this machine. Each way runs
--repeats times, in alternating order, and keeps the shortest (the least disturbed by other
work on the machine).
Prints each seed's planning time (wall clock) and this process's CPU time while it
planned (the planner and, when served, the page's threads: what the viewer adds to the
planner's process, whatever else the machine runs), then the median ratios to planning
without the viewer, and checks that the viewer leaves the plan unchanged. Needs
`pushplan[view]` (and Debian's chromium for --browser).
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from typing import Literal

import numpy as np
import tyro

from _browser import Chromium  # beside this script
from pushplan import Plan, PlannerConfig, Problem, SceneConfig, TwoLevelRRT
from pushplan.viewer.page import LIVE_PERIOD, LivePage, draw_tree, start_server, stop_server, url


def main(
    seeds: int = 5,
    robot: Literal["finger", "katana"] = "finger",
    workers: int = 1,
    browser: bool = False,
    period: float = LIVE_PERIOD,
    repeats: int = 3,
) -> None:
    """Args:
    seeds: Seeds 0 .. seeds - 1 of the default problem.
    robot: The pusher.
    workers: Workers simulating candidates (1: the timings compare best on a busy machine).
    browser: Also plan with headless Chromium showing the live page.
    period: The live page is redrawn at most this often [s].
    repeats: Runs of each seed and way; the shortest counts.
    """
    modes = ["none", "served"] + (["browser"] * browser)
    wall: dict[str, list[float]] = {m: [] for m in modes}
    cpu: dict[str, list[float]] = {m: [] for m in modes}
    for seed in range(seeds):
        problem = Problem(scene=SceneConfig(robot=robot), planner=dataclasses.replace(PlannerConfig()), seed=seed)
        plans, runs = {}, {m: [] for m in modes}
        for r in range(repeats):
            for mode in modes if r % 2 == 0 else modes[::-1]:  # the order alternates: drift in load cancels
                plans[mode], cpu_s = plan_once(problem, mode, workers, period)
                runs[mode].append((plans[mode].stats.wall_time_s, cpu_s))
        for mode in modes:
            wall[mode].append(min(w for w, _ in runs[mode]))
            cpu[mode].append(min(c for _, c in runs[mode]))
        same = all(p.to_dict()["pushes"] == plans["none"].to_dict()["pushes"] for p in plans.values())
        print(
            f"seed {seed}: "
            + ", ".join(f"{m} {wall[m][-1]:.2f} s (cpu {cpu[m][-1]:.2f} s)" for m in modes)
            + f"; {len(plans['none'].pushes)} pushes; plans {'identical' if same else 'DIFFER'}",
            flush=True,
        )
    print(
        f"one redraw of the live page (a 100-node tree): {redraw_ms():.2f} ms of CPU; at most {1 / period:.0f} a second"
    )
    for mode in modes[1:]:
        for name, values in (("wall", wall), ("cpu", cpu)):
            ratios = [t / t0 for t, t0 in zip(values[mode], values["none"], strict=True)]
            print(
                f"{mode}, {name} time: median {statistics.median(values[mode]):.2f} s vs "
                f"{statistics.median(values['none']):.2f} s without the viewer; per-seed ratio median "
                f"{statistics.median(ratios):.3f} (min {min(ratios):.3f}, max {max(ratios):.3f})"
            )


def redraw_ms(nodes: int = 100, repeats: int = 200) -> float:
    """CPU time of one redraw of the live page's tree [ms]: what the page's thread takes from the planner."""
    rng = np.random.default_rng(0)
    poses = np.tile([0.0, 0.0, 0.01, 1.0, 0.0, 0.0, 0.0], (nodes, 1))
    poses[:, :2] = rng.uniform(-0.25, 0.25, (nodes, 2))
    parents = [-1] + [int(rng.integers(i)) for i in range(1, nodes)]
    server = start_server("127.0.0.1", 0)
    try:
        draw_tree(server, poses, parents, poses[-1], 1.0)
        clock = time.process_time()
        for _ in range(repeats):
            draw_tree(server, poses, parents, poses[-1], 1.0)
        return (time.process_time() - clock) / repeats * 1000
    finally:
        stop_server(server)


def plan_once(problem: Problem, mode: str, workers: int, period: float) -> tuple[Plan, float]:
    """The plan, and the CPU time this process spent while planning it [s]."""
    if mode == "none":
        clock = time.process_time()
        result = TwoLevelRRT(problem, workers=workers).plan()
        return result, time.process_time() - clock
    server = start_server("127.0.0.1", 0)
    page, chromium = LivePage(server, problem, period), None
    try:
        if mode == "browser":
            chromium = Chromium()
            chromium.open(url(server))
        clock = time.process_time()
        result = TwoLevelRRT(problem, progress=page.progress, workers=workers).plan()
        return result, time.process_time() - clock
    finally:
        page.close()
        if chromium is not None:
            chromium.close()
        stop_server(server)


if __name__ == "__main__":
    tyro.cli(main)
