"""`pushplan replay`: a plan re-executed open loop, compared with what it claims; optionally rendered."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import tyro

from pushplan.cli.common import console, pose_text
from pushplan.errors import PushplanError
from pushplan.geometry.poses import rotation_error_deg, translation_error
from pushplan.render.frames import CameraConfig
from pushplan.result.plan import Plan
from pushplan.result.replay import Replay, replay
from pushplan.sim.kinds import make_object
from pushplan.sim.world import resting_face

DEFAULT_CAMERA = CameraConfig()


def replay_plan(
    plan: Annotated[Path, tyro.conf.Positional],
    video: Path | None = None,
    frames: Path | None = None,
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    camera: CameraConfig = DEFAULT_CAMERA,
    json_output: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> int:
    """Re-execute a plan open loop on a fresh simulator and compare with its final pose.

    Exit 0 when the replay ends within 1e-6 m and 1e-4 deg of the plan's final_pose, with its success and
    goal_distance (to 1e-6), 1 otherwise.

    Args:
        plan: A plan.json written by `pushplan plan`.
        video: Also write the replay as a video (e.g. out.mp4), with the goal as a green phantom.
        frames: Also write PNG key frames here: the start and the end of every push, each push's line drawn.
        fps: Video frame rate (real time).
        width: Frame width [pixels].
        height: Frame height [pixels].
        camera: Where the fixed camera looks from (default: from this direction, as near as frames the workspace,
            the goal, the object and the arm's links all through the replay).
        json_output: Print the result as one JSON object (full precision) instead of a summary.
    """
    loaded = Plan.load(plan)
    if video is not None or frames is not None:
        _render(loaded, video, frames, width, height, fps, camera)
    result = replay(loaded)
    print(json.dumps(_as_json(loaded, result)) if json_output else _summary(loaded, result))
    return 0 if result.agrees else 1


def _as_json(loaded: Plan, result: Replay) -> dict:
    """The replay's outcome at full precision, as `--json` prints it."""
    return {
        "final_pose": result.final_pose.tolist(),
        "planned_final_pose": loaded.claimed.final_pose.tolist(),
        "translation_diff_m": result.translation_diff_m,
        "rotation_diff_deg": result.rotation_diff_deg,
        **({"obstacle_diff_m": result.obstacle_diff_m} if len(result.obstacle_poses) else {}),
        "success": result.success,
        "goal_distance": result.goal_distance,
        "agrees": result.agrees,
        "disagreements": result.disagreements,
    }


def _summary(loaded: Plan, result: Replay) -> str:
    """The replay's outcome in one rounded line, for people."""
    scene, final = loaded.problem.scene, result.final_pose
    face = resting_face(make_object(scene), final)
    if result.agrees:
        verdict = "agrees with the plan (to 1e-6 m and 1e-4 deg)"
    else:
        verdict = f"does NOT agree with the plan: {'; '.join(result.disagreements)}"
    return (
        f"replayed {len(loaded.pushes)} pushes: the {scene.object} ends {pose_text(final, face)}, "
        f"{translation_error(final, loaded.goal_pose) * 100:.2f} cm and "
        f"{rotation_error_deg(final, loaded.goal_pose, loaded.problem.symmetry):.2f} deg from the goal; {verdict}"
    )


def _render(
    loaded: Plan, video: Path | None, frames: Path | None, width: int, height: int, fps: int, camera: CameraConfig
) -> None:
    """Render `loaded`'s replay to a video and/or key frames, with a progress bar of simulated time."""
    from rich import progress

    from pushplan.render.frames import render_plan

    if video is not None and video.suffix.lower() not in (".mp4", ".mkv", ".avi", ".mov", ".gif"):
        raise PushplanError(f"--video must end in .mp4, .mkv, .avi, .mov or .gif, got {video}")
    columns = [*progress.Progress.get_default_columns(), progress.TextColumn("{task.fields[push]}")]
    with progress.Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task("rendering", total=None, push="")

        def tick(done: float, total: float, push: int) -> None:
            bar.update(task, completed=done, total=total, push=f"push {push} of {len(loaded.pushes)}")

        fitted = None if camera == DEFAULT_CAMERA else camera  # no --camera.* given: framing the whole replay
        written = render_plan(loaded, video, frames, width, height, fps, fitted, tick)
    console.print(f"wrote {len(written)} files" + (f" (video {video})" if video is not None else ""))
