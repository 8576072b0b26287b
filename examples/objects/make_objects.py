"""Write the shipped mesh objects: `python examples/objects/make_objects.py` (trimesh only).

- `tblock.obj`: the T of the push-T task, 2 cm thick (bar 12 x 3 cm, stem 3 x 9 cm).
- `cup.stl`: a mug-like cup with a handle (non-convex): 8 cm across, 9 cm tall, 5 mm walls.
- `lbracket.obj`: an L-bracket, two 8 x 4 cm plates of 6 mm at a right angle.
- `cube.obj`: a 10 cm cube (the mesh twin of the built-in box; the tests compare them).

Each is one closed triangle mesh in metres, standing on its bottom (z = 0) as built. Solids that
touch are joined into one closed surface by boolean union where trimesh has an engine for it;
otherwise the pieces are kept side by side (still closed, their volumes add).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).parent


def box(extents, center) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(center))


def join(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    try:
        return trimesh.boolean.union(parts)
    except Exception:  # no boolean engine installed
        return trimesh.util.concatenate(parts)


def tblock() -> trimesh.Trimesh:
    h = 0.02
    return join([box((0.12, 0.03, h), (0, 0.045, h / 2)), box((0.03, 0.09, h), (0, -0.015, h / 2))])


def lbracket() -> trimesh.Trimesh:
    t, length, width = 0.006, 0.08, 0.04
    return join(
        [box((length, width, t), (length / 2, 0, t / 2)), box((t, width, length - t), (t / 2, 0, t + (length - t) / 2))]
    )


def cup() -> trimesh.Trimesh:
    radius, height, wall = 0.04, 0.09, 0.005
    outer = trimesh.creation.cylinder(radius=radius, height=height, sections=32)
    outer.apply_translation((0, 0, height / 2))
    inner = trimesh.creation.cylinder(radius=radius - wall, height=height, sections=32)
    inner.apply_translation((0, 0, height / 2 + wall))
    handle = trimesh.creation.torus(major_radius=0.025, minor_radius=0.006, major_sections=24, minor_sections=8)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    handle.apply_translation((radius + 0.012, 0, height / 2))
    try:
        body = trimesh.boolean.difference([outer, inner])
        return trimesh.boolean.union([body, handle])
    except Exception:  # no boolean engine: a closed cylinder with the handle beside it
        return trimesh.util.concatenate([outer, handle])


def main() -> None:
    for name, mesh in (
        ("tblock.obj", tblock()),
        ("cup.stl", cup()),
        ("lbracket.obj", lbracket()),
        ("cube.obj", trimesh.creation.box(extents=(0.1, 0.1, 0.1))),
    ):
        mesh.export(HERE / name)
        print(f"{name}: {len(mesh.faces)} triangles, closed {mesh.is_watertight}, volume {mesh.volume * 1e6:.0f} cm^3")


if __name__ == "__main__":
    main()
