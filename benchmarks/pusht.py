"""Push-T judged by gym-pusht: success, coverage, env steps and planning time per episode; the model's error.

    python benchmarks/pusht.py --episodes 50 --first-seed 0 --out runs/pusht
    python benchmarks/pusht.py --episodes 50 --first-seed 0 --out runs/pusht-protocol --protocol
    python benchmarks/pusht.py --calibrate --out runs/pusht-calibration

Episode k is `env.reset(seed=first_seed + k)`: planned on the planar model, executed closed loop on gym-pusht
(in process, or through the robot protocol against a `pusht-sim` server with --protocol), at most 300 env steps.
It writes DIR/episodes.jsonl (env_seed, success, coverage, max_coverage, env_steps, pushes, replans, plan_s) and
prints the summary beside Diffusion Policy's published figures.

--calibrate records the strokes of 3 episodes (env seeds 1000-1002), fits the planar model to them from a
uniform solid's guess (pushplan's default finger friction 0.3, the area's centroid and radius of gyration),
and prints the per-push prediction error before and after, on those strokes and on 3 held-out episodes'.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
from pathlib import Path

import numpy as np
import tyro

from pushplan.execution.protocol import serving
from pushplan.planar.calibrate import StrokeRecord, fit, summary
from pushplan.planar.episodes import run_episode, run_episodes, summary_table
from pushplan.planar.model import PlanarModel, PlanarParams
from pushplan.planar.pusht import AGENT_RADIUS_M, t_footprint, uniform_t_footprint
from pushplan.planar.remote import pusht_session

PUBLISHED = (
    "Diffusion Policy (LeRobot's diffusion_pusht model card, 500 episodes): success 63.8%, mean max coverage 0.959;"
    " the original code 64.2% / 0.957"
)


def calibration(out: Path) -> None:
    fitted_on: list[dict] = []
    held_out: list[dict] = []
    for seed in (1000, 1001, 1002):
        run_episode(seed, record=fitted_on)
    for seed in (1003, 1004, 1005):
        run_episode(seed, record=held_out)
    train = [StrokeRecord.of(r) for r in fitted_on]
    test = [StrokeRecord.of(r) for r in held_out]
    guess = PlanarParams(mu=0.3)
    uniform = uniform_t_footprint()
    result = fit(uniform, AGENT_RADIUS_M, train, guess)
    rows = [
        ("uniform T, mu 0.3 (before)", result.before),
        ("fitted", result.after),
        ("uniform T, mu 0.3 (before), held out", summary(PlanarModel(uniform, AGENT_RADIUS_M, guess), test)),
        ("fitted, held out", summary(PlanarModel(uniform, AGENT_RADIUS_M, result.params), test)),
        ("gym-pusht's own numbers, held out", summary(PlanarModel(t_footprint(), AGENT_RADIUS_M), test)),
    ]
    lines = [
        f"{len(train)} strokes fitted (env seeds 1000-1002), {len(test)} held out (1003-1005); "
        f"{result.evaluations} model evaluations",
        f"fitted: mu {result.params.mu:.4f}, c {1000 * (result.params.gyration or 0):.2f} mm, "
        f"turning centre {1000 * (uniform.cog[1] + result.params.cog_shift[1]):.2f} mm up the stem "
        f"({1000 * result.params.cog_shift[0]:+.2f} mm across); gym-pusht: mu 0, c 54.77 mm, 45.00 mm",
        "",
        "| planar model | median error | median turn error | mean error | mean turn error |",
        "|---|---|---|---|---|",
    ]
    for name, err in rows:
        lines.append(
            f"| {name} | {1000 * err.median_m:.2f} mm | {err.median_deg:.2f} deg | {1000 * err.mean_m:.2f} mm | "
            f"{err.mean_deg:.2f} deg |"
        )
    lines += ["", mujoco_rows(fitted_on, held_out)]
    text = "\n".join(lines)
    out.mkdir(parents=True, exist_ok=True)
    (out / "calibration.md").write_text(text + "\n")
    (out / "fit.json").write_text(json.dumps(dataclasses.asdict(result.params)) + "\n")
    print(text)


def mujoco_rows(fitted_on: list[dict], held_out: list[dict], evaluations: int = 80) -> str:
    """MuJoCo's prediction of the same strokes: the T as a mesh (gym-pusht's polygons, 3 cm tall, its centre of
    gravity), the free finger along each stroke's line, calibrated by `execution.calibrate` on the same records."""
    import tempfile

    import trimesh

    from pushplan.actions.pushes import TABLE_CLEARANCE, Push
    from pushplan.config.problem import Problem
    from pushplan.config.scene import SceneConfig
    from pushplan.execution.calibrate import Fit, RecordedPush, calibrate, fitted_scene
    from pushplan.execution.robot_io import Observation
    from pushplan.planar.pusht import COG_MM
    from pushplan.planar.shape import pose3d

    height = 0.03
    boxes = []
    for (x0, y0), (x1, y1) in (((-0.06, 0.0), (0.06, 0.03)), ((-0.015, 0.03), (0.015, 0.12))):
        box = trimesh.creation.box(extents=(x1 - x0, y1 - y0, height))
        box.apply_translation(((x0 + x1) / 2, (y0 + y1) / 2, height / 2))
        boxes.append(box)
    folder = Path(tempfile.mkdtemp())
    trimesh.util.concatenate(boxes).export(folder / "pusht.obj")
    cog = np.array(COG_MM) * 1e-3
    scene = SceneConfig(object="mesh", mesh=str(folder / "pusht.obj"), com=(*cog, height / 2), robot="finger")
    problem = Problem(scene=scene)
    z = None

    def recorded(rows: list[dict]) -> list[RecordedPush]:
        nonlocal z
        out = []
        for i, row in enumerate(rows):
            poses = []
            for planar in (row["before"], row["after"]):
                x, y, yaw = planar
                # pushplan's pose of a mesh is its centre of mass's; gym-pusht's the frame's origin.
                c, s = np.cos(yaw), np.sin(yaw)
                poses.append(pose3d(np.array([x - s * cog[1], y + c * cog[1], yaw]), z))
            lift = [TABLE_CLEARANCE + 0.001]
            push = Push(np.array(row["start"] + lift), np.array(row["end"] + lift), 0.1)
            dt = problem.planner.dt
            seen = [Observation(pose, 0.0) for pose in poses]
            out.append(RecordedPush(i, seen[0], push, push.periods(dt), dt, seen[1]))
        return out

    from pushplan.sim.world import World

    z = float(next(iter(World(scene).rest.values()))[0])
    train, test = recorded(fitted_on), recorded(held_out)
    result = calibrate(problem, train, max_evaluations=evaluations)
    held = Fit(Problem(scene=fitted_scene(scene, result)), test).errors(np.array([1.0, 1, 1, 0, 0, 0]))
    nominal = Fit(problem, test).errors(np.array([1.0, 1, 1, 0, 0, 0]))
    b, a = result.before, result.after
    return "\n".join(
        [
            "| MuJoCo (the T as a mesh, free finger) | median error | median turn error |",
            "|---|---|---|",
            f"| nominal (before) | {10 * b.median_cm:.2f} mm | {b.median_deg:.2f} deg |",
            f"| calibrated ({result.evaluations} evaluations) | {10 * a.median_cm:.2f} mm | {a.median_deg:.2f} deg |",
            f"| nominal, held out | {1000 * np.median(nominal[:, 0]):.2f} mm | {np.median(nominal[:, 1]):.2f} deg |",
            f"| calibrated, held out | {1000 * np.median(held[:, 0]):.2f} mm | {np.median(held[:, 1]):.2f} deg |",
            "",
            f"fitted: friction {result.friction:.3f}, finger friction {result.finger_friction:.3f}, "
            f"mass {result.mass_kg:.3f} kg, centre of mass shift {np.round(result.com_shift_m, 4).tolist()} m",
        ]
    )


def main(
    episodes: int = 50,
    first_seed: int = 0,
    out: Path = Path("runs/pusht"),
    protocol: bool = False,
    calibrate: bool = False,
) -> None:
    """Push-T episodes judged by gym-pusht, or the models' calibration on its strokes.

    Args:
        episodes: How many episodes.
        first_seed: The env seed of the first.
        out: The folder for episodes.jsonl and summary.md (calibration.md and fit.json with --calibrate).
        protocol: Execute through the robot protocol against a pusht-sim server (in a thread).
        calibrate: Fit the planar model and MuJoCo to recorded strokes instead.
    """
    if calibrate:
        calibration(out)
        return
    with contextlib.ExitStack() as stack:
        # The server resets its env with seed 0 + the hello's trial, and the client's trial is the env seed.
        address = stack.enter_context(serving(pusht_session(0), episodes)) if protocol else None
        rows = run_episodes(episodes, first_seed, out, address=address)
    table = summary_table(rows)
    (out / "summary.md").write_text(table + "\n\n" + PUBLISHED + "\n")
    print(table)
    print(PUBLISHED)


if __name__ == "__main__":
    tyro.cli(main)
