"""The paper's figures 1-4 from an experiment's results, a success table, a tree view, and the report.

Figures 1-4 plot, against the number of RRT nodes in the solution path, the mean over
trials (with a band of one standard deviation) per N of: the combined cost rho, the
rotational error, the translational error and the computation time.
"""

from __future__ import annotations

import dataclasses
import json
import statistics
from pathlib import Path
from typing import Any

import numpy as np

from pushplan.errors import PushplanError
from pushplan.geometry.poses import quat_to_mat
from pushplan.render.markdown import markdown_table
from pushplan.result.plan import Plan
from pushplan.sim.kinds import make_object
from pushplan.sim.obstacles import MOVABLE_RGBA, STATIC_RGBA, Obstacle
from pushplan.studies.experiments import RESULTS, failed, load_results

FIGURES = (
    ("fig1_cost", "rho", "mean cost rho to the goal"),
    ("fig2_rotation", "rotation_error_deg", "mean rotational error [deg]"),
    ("fig3_translation", "translation_error_m", "mean translational error [m]"),
    ("fig4_time", "time_s", "mean computation time [s]"),
)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def curves(rows: list[dict[str, Any]], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and standard deviation of `key` at each solution-path node index 1..K over the trials that reach it."""
    longest = max(len(r["path"]) for r in rows)
    index, mean, std = [], [], []
    for k in range(longest):
        values = [r["path"][k][key] for r in rows if len(r["path"]) > k]
        index.append(k + 1)
        mean.append(float(np.mean(values)))
        std.append(float(np.std(values)))
    return np.array(index), np.array(mean), np.array(std)


def success_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per N: trials, solved, rate, median time, pushes and nodes."""
    table = []
    for n in sorted({r["pushes"] for r in rows}):
        group = [r for r in rows if r["pushes"] == n]
        table.append(
            {
                "N": n,
                "trials": len(group),
                "solved": sum(r["success"] for r in group),
                "success_rate": sum(r["success"] for r in group) / len(group),
                "median_time_s": statistics.median(r["wall_time_s"] for r in group),
                "median_plan_pushes": statistics.median(r["plan_pushes"] for r in group),
                "median_nodes": statistics.median(r["nodes"] for r in group),
            }
        )
    return table


def success_markdown(table: list[dict[str, Any]]) -> str:
    """`success_table`'s lines as a Markdown table."""
    head = ("N", "trials", "solved", "success rate", "median time [s]", "median pushes in plan", "median tree nodes")
    return markdown_table(
        head,
        (
            (
                t["N"],
                t["trials"],
                t["solved"],
                f"{t['success_rate']:.0%}",
                f"{t['median_time_s']:.1f}",
                f"{t['median_plan_pushes']:.0f}",
                f"{t['median_nodes']:.0f}",
            )
            for t in table
        ),
    )


def plot_figures(rows: list[dict[str, Any]], folder: Path) -> list[Path]:
    """Figures 1-4 as PNG and PDF in `folder`; the files written."""
    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, key, label in FIGURES:
        fig, ax = plt.subplots(figsize=(6, 4))
        for n in sorted({r["pushes"] for r in rows}):
            x, mean, std = curves([r for r in rows if r["pushes"] == n], key)
            (line,) = ax.plot(x, mean, marker="o", markersize=3, label=f"N = {n}")
            # Errors and times are never negative: the band stops at zero.
            ax.fill_between(x, np.maximum(mean - std, 0.0), mean + std, color=line.get_color(), alpha=0.15)
        ax.set_xlabel("number of RRT nodes in the solution path")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        for suffix in ("png", "pdf"):
            path = folder / f"{name}.{suffix}"
            fig.savefig(path, dpi=120)
            written.append(path)
        plt.close(fig)
    return written


def plot_tree(plan: Plan, path: Path) -> Path:
    """Top view of a plan's RRT: object positions, tree edges, the solution path, start and goal, obstacles."""
    plt = _pyplot()
    poses = np.array(plan.tree.poses)
    parents = plan.tree.parents
    fig, ax = plt.subplots(figsize=(6, 6))
    obstacles = plan.problem.scene.obstacles
    for obstacle in obstacles:
        ax.add_patch(_footprint(plt, obstacle))
    moved = plan.final_obstacle_poses
    for i, pose in zip([i for i, o in enumerate(obstacles) if o.movable], [] if moved is None else moved, strict=True):
        # Where the plan leaves a movable obstacle: its outline, turned as it ends up.
        yaw = np.degrees(2 * np.arctan2(pose[6], pose[3]))
        end = dataclasses.replace(obstacles[i], x=float(pose[0]), y=float(pose[1]), yaw_deg=float(yaw))
        outline = _footprint(plt, end)
        outline.set_fill(False)
        outline.set_linestyle("--")
        ax.add_patch(outline)
    for child, parent in enumerate(parents):
        if parent >= 0:
            ax.plot(*zip(poses[parent, :2], poses[child, :2], strict=True), color="0.75", linewidth=0.8, zorder=1)
    ax.scatter(poses[:, 0], poses[:, 1], s=8, color="0.45", zorder=2, label="tree nodes")
    route = poses[plan.path]
    ax.plot(
        route[:, 0],
        route[:, 1],
        color="tab:red",
        linewidth=2,
        marker="o",
        markersize=4,
        zorder=3,
        label="solution path",
    )
    ax.scatter(*plan.start_pose[:2], s=90, marker="s", color="tab:blue", zorder=4, label="start")
    ax.scatter(*plan.goal_pose[:2], s=140, marker="*", color="tab:green", zorder=4, label="goal")
    x0, x1, y0, y1 = plan.problem.scene.workspace
    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, linestyle="--", color="0.3"))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"RRT: {len(parents)} nodes, {len(plan.pushes)} pushes in the plan")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    fig.savefig(path.with_suffix(".pdf"))
    plt.close(fig)
    return path


def plot_plan_2d(plan: Plan, path: Path) -> Path:
    """Top view of one plan (`pushplan plot2d`): the object's outline at the start (blue), after each push (grey,
    numbered) and at the end (red), the goal's (green, dashed), every push's line as an arrow from where the finger
    started to where it stopped, obstacles and the workspace. Written as PNG, or PDF/SVG by `path`'s suffix."""
    from scipy.spatial import ConvexHull

    plt = _pyplot()
    hull, dt = make_object(plan.problem.scene).hull, plan.problem.planner.dt

    def outline(pose: np.ndarray) -> np.ndarray:
        points = (hull @ quat_to_mat(pose[3:]).T + pose[:3])[:, :2]
        return points[ConvexHull(points).vertices]

    fig, ax = plt.subplots(figsize=(7, 7))
    x0, x1, y0, y1 = plan.problem.scene.workspace
    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, linestyle="--", color="0.3", label="workspace"))
    for obstacle in plan.problem.scene.obstacles:
        ax.add_patch(_footprint(plt, obstacle))
    ax.add_patch(plt.Polygon(outline(plan.goal_pose), fill=False, ls="--", lw=2, color="tab:green", label="goal"))
    ax.add_patch(plt.Polygon(outline(plan.start_pose), alpha=0.35, color="tab:blue", label="start"))
    for i, planned in enumerate(plan.pushes[:-1]):
        ax.add_patch(plt.Polygon(outline(planned.pose), fill=False, color="0.55", lw=0.8))
        ax.annotate(str(i + 1), planned.pose[:2], color="0.4", fontsize=8, ha="center", va="center")
    ax.add_patch(plt.Polygon(outline(plan.final_pose), alpha=0.45, color="tab:red", label="end"))
    for i, planned in enumerate(plan.pushes):
        line = planned.push
        run = min(planned.periods * dt * line.speed, line.length)  # it stops where rho rose, or at the line's end
        stop = line.start + (line.end - line.start) * (run / line.length)
        ax.annotate(
            "", stop[:2], line.start[:2], arrowprops={"arrowstyle": "-|>", "color": "tab:orange", "lw": 1.8}, zorder=5
        )
        ax.annotate(
            f"{i + 1}", line.start[:2], color="tab:orange", fontsize=8, xytext=(-8, 3), textcoords="offset points"
        )
    ax.plot([], [], color="tab:orange", label="pushes (finger: start to stop)")
    ax.set_aspect("equal")
    margin = 0.05
    ax.set_xlim(x0 - margin, x1 + margin)
    ax.set_ylim(y0 - margin, y1 + margin)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    word = "reaches the goal" if plan.success else "does not reach the goal"
    ax.set_title(
        f"{len(plan.pushes)} pushes, {word}: {plan.translation_error_m * 100:.1f} cm, {plan.rotation_error_deg:.1f} deg"
    )
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _footprint(plt, obstacle: Obstacle):
    """An obstacle's footprint where it starts, filled: fixtures slate grey, movable ones orange."""
    colour = MOVABLE_RGBA if obstacle.movable else STATIC_RGBA
    if obstacle.shape.round:  # a disc, drawn as one rather than as its bounding square
        return plt.Circle((obstacle.x, obstacle.y), obstacle.extents[0] / 2, color=colour, alpha=0.8, zorder=0)
    return plt.Polygon(obstacle.footprint(), closed=True, color=colour, alpha=0.8, zorder=0)


def make_plots(folder: Path) -> Path:
    """Figures, table and `report.md` for the experiment in `folder`; the report's path."""
    rows = [r for r in load_results(folder / RESULTS).values() if not failed(r)]
    if not rows:
        raise PushplanError(f"no trial results in {folder / RESULTS}")
    if not all("pushes" in r and "path" in r for r in rows):
        raise PushplanError(f"{folder} is not an experiment's folder (a bench's? its figures are made by bench)")
    figures = folder / "figures"
    plot_figures(rows, figures)
    table = success_table(rows)
    tree_note = ""
    solved = sorted((r for r in rows if r["success"]), key=lambda r: (r["pushes"] != 8, r["key"]))
    if solved and (folder / "plans" / f"{solved[0]['key']}.json").exists():
        plot_tree(Plan.load(folder / "plans" / f"{solved[0]['key']}.json"), figures / "tree.png")
        tree_note = f"\n## One plan's tree ({solved[0]['key']})\n\n![tree](figures/tree.png)\n"
    settings_file = folder / "experiment.json"
    settings = json.dumps(json.loads(settings_file.read_text())) if settings_file.exists() else "{}"
    figures_md = "\n".join(f"![{name}](figures/{name}.png)" for name, _, _ in FIGURES)
    report = f"""# pushplan experiment

Settings: `{settings}`

## Success per N

{success_markdown(table)}

## Figures 1-4 of the paper

Mean over trials (band: one standard deviation) against the number of RRT nodes in the
solution path; trials whose path is shorter drop out of the mean to the right.

{figures_md}
{tree_note}"""
    (folder / "report.md").write_text(report)
    return folder / "report.md"
