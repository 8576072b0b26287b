"""`pushplan faces`: the faces a problem's object rests on."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import tyro


def faces(
    problem: Annotated[str, tyro.conf.arg(metavar="FILE")],
    pictures: Annotated[Path | None, tyro.conf.arg(metavar="FOLDER")] = None,
) -> int:
    """List the faces the problem's object rests on: index, name, the body-frame direction that faces the table.

    Start and goal choose a face by its name, its index or that direction (`face = [0, 0, -1]`).

    Args:
        problem: TOML problem file, or the name of one shipped with pushplan.
        pictures: Also write a picture of the object on each stable face, FOLDER/face_<index>.png.
    """
    from pushplan.config.problem import Problem
    from pushplan.sim.world import World

    prob = Problem.load(problem)
    world = World(prob.scene)
    stable = world.rest
    for i, face in enumerate(world.shape.faces):
        down = ", ".join(f"{v:.3f}" for v in face.normal)
        where = f"centre of mass {stable[face.name][0] * 100:.1f} cm high" if face.name in stable else "not stable"
        print(f"{i}: {face.name:<8} down [{down}]{' (its axis; it lies on its side)' if face.round else ''}: {where}")
    if pictures is not None:
        from pushplan.render.frames import render_faces

        written = render_faces(world, pictures)
        print(f"wrote {len(written)} pictures to {pictures}")
    return 0
