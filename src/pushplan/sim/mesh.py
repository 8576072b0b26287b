"""Mesh objects: the user's own OBJ or STL file as a pushable object.

The file is loaded with trimesh, scaled, and put in its centre-of-mass body frame. Collision
geometry is a convex decomposition of it made by CoACD (an already convex mesh is its own
single part), cached on disk by the file's content hash and the decomposition settings, so
that a second plan of the same mesh does not decompose again. The mesh as given is kept for
looks. Resting faces are the facets of its convex hull on which its centre of mass stands
(dropped and kept or left out by `world.rest_configurations`, as for the primitives), named by
their index.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from pushplan.errors import InvalidSetting, PushplanError
from pushplan.sim.objects import PINK, Face, Geom, ObjectShape, Surface, check_mass

CACHE_ENV = "PUSHPLAN_CACHE"
"""Environment variable naming the folder of cached decompositions (default: $XDG_CACHE_HOME/pushplan
or ~/.cache/pushplan)."""
DEFAULT_DENSITY = 500.0
"""Density of a mesh object given neither mass nor density [kg/m^3] (wood, a filled plastic part)."""
DECOMPOSITION = {"threshold": 0.05, "max_convex_hull": 16, "preprocess_mode": "auto", "resolution": 2000, "seed": 0}
"""CoACD's settings: the concavity threshold, at most this many parts, its own seed (a fixed one)."""
FACE_SPREAD_DEG = 25.0
"""Of resting facets whose normals lie closer than this, only the largest is a face."""
last_decomposition_s = 0.0
"""Wall time of this process's last CoACD run [s] (0 until one ran): what the cache saves."""


def cache_dir() -> Path:
    """Where decompositions are kept: $PUSHPLAN_CACHE, else $XDG_CACHE_HOME/pushplan, else ~/.cache/pushplan."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "pushplan"


def mesh_object(scene: Any) -> ObjectShape:
    """The object kind `mesh`: the scene's `mesh` file at `scale`, of `mass` (or `density`), centre of mass `com`."""
    if scene.size is not None:
        raise InvalidSetting("scene.size", "is refused: a mesh object's size is its file's, times scale")
    if not scene.mesh:
        raise InvalidSetting("scene.mesh", "is missing: object = mesh needs mesh = path to an OBJ or STL file")
    scale = 1.0 if scene.scale is None else scene.scale
    if not (_is_number(scale) and 0 < scale <= 100):
        raise InvalidSetting("scene.scale", f"is refused: it must be a number above 0 and at most 100, got {scale!r}")
    if scene.mass is not None:
        check_mass(scene.mass)
    if scene.mass is not None and scene.density is not None:
        raise InvalidSetting("scene.density", "is refused: give mass or density, not both")
    if scene.density is not None and not (_is_number(scene.density) and 1 <= scene.density <= 50_000):
        raise InvalidSetting("scene.density", f"is refused: it must be from 1 to 50000 kg/m^3, got {scene.density!r}")
    com = scene.com
    if com is not None and not (isinstance(com, (tuple, list)) and len(com) == 3 and all(_is_number(v) for v in com)):
        raise InvalidSetting("scene.com", f"is refused: it must be 3 numbers x, y, z [m], got {com!r}")
    path = str(Path(scene.mesh).expanduser().resolve())
    return _scaled_shape(
        path, _stamp(path), float(scale), scene.mass, scene.density, None if com is None else tuple(com)
    )


@functools.lru_cache(maxsize=16)
def _scaled_shape(path: str, stamp: tuple[int, int], scale: float, mass, density, com) -> ObjectShape:
    vertices, triangles, parts = _load_cached(path, stamp)
    return _shape(vertices * scale, triangles, [v * scale for v in parts], mass, density, com)


def _trimesh() -> Any:
    try:
        import trimesh
    except ImportError:
        raise PushplanError("mesh objects need trimesh and CoACD: pip install 'pushplan[mesh]'") from None
    return trimesh


@functools.lru_cache(maxsize=8)
def _load_cached(path: str, stamp: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
    trimesh = _trimesh()

    try:
        data = Path(path).read_bytes()
        mesh = trimesh.load(path, force="mesh")
    except FileNotFoundError:
        raise InvalidSetting("scene.mesh", f"is refused: no such file: {path}") from None
    except Exception as err:  # trimesh raises what its parsers raise
        raise InvalidSetting("scene.mesh", f"is refused: cannot read {path} as a mesh: {err}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InvalidSetting("scene.mesh", f"is refused: {path} holds no triangles")
    extents = mesh.extents
    if not np.all(np.isfinite(mesh.vertices)) or float(np.min(extents)) <= 1e-9 or mesh.convex_hull.volume <= 1e-15:
        raise InvalidSetting("scene.mesh", f"is refused: {path} is degenerate (flat or without volume)")
    key = hashlib.sha256(data + json.dumps(DECOMPOSITION, sort_keys=True).encode()).hexdigest()
    parts = _decomposition(mesh, key)
    return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64), parts


def load(path: str | Path) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
    """The mesh in `path` (vertices `(n, 3)`, triangles `(m, 3)`) and its convex parts' vertices, in its own units."""
    path = str(Path(path).expanduser().resolve())
    return _load_cached(path, _stamp(path))


def _stamp(path: str) -> tuple[int, int]:
    """The file's modification time and size: a changed file is loaded again."""
    try:
        stat = os.stat(path)
    except OSError as err:
        raise InvalidSetting("scene.mesh", f"is refused: cannot read {path}: {err.strerror}") from None
    return stat.st_mtime_ns, stat.st_size


def _decomposition(mesh: Any, key: str) -> tuple[np.ndarray, ...]:
    """The convex parts' vertices: the mesh itself if it is convex, its pieces if it is convex pieces side by side
    (exactly), else from the cache, or made by CoACD and cached."""
    global last_decomposition_s
    if mesh.is_convex:
        return (np.asarray(mesh.vertices, float),)
    pieces = mesh.split(only_watertight=True)
    if len(pieces) > 1 and all(p.is_convex for p in pieces) and sum(p.volume for p in pieces) >= mesh.volume - 1e-12:
        return tuple(np.asarray(p.vertices, float) for p in pieces)  # convex pieces side by side: exact parts
    cached = cache_dir() / f"{key}.npz"
    if cached.is_file():
        with np.load(cached) as stored:
            return tuple(stored[f"part{i}"] for i in range(len(stored.files)))
    try:
        import coacd
    except ImportError:
        raise PushplanError("a non-convex mesh needs CoACD: pip install 'pushplan[mesh]'") from None
    coacd.set_log_level("error")
    clock = time.perf_counter()
    result = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, int)), **DECOMPOSITION)
    last_decomposition_s = time.perf_counter() - clock
    parts = tuple(np.asarray(v, float) for v, _ in result)
    cached.parent.mkdir(parents=True, exist_ok=True)
    partial = cached.with_suffix(f".{os.getpid()}.npz")
    np.savez(partial, **{f"part{i}": p for i, p in enumerate(parts)})
    os.replace(partial, cached)  # whole or not at all: a reader never sees half a file
    return parts


def _shape(vertices, triangles, parts, mass, density, com) -> ObjectShape:
    trimesh = _trimesh()

    mesh = trimesh.Trimesh(vertices, triangles, process=False)
    solid = mesh if mesh.is_volume else trimesh.util.concatenate([trimesh.convex.convex_hull(p) for p in parts])
    volume = float(solid.volume)
    mass = (DEFAULT_DENSITY if density is None else density) * volume if mass is None else mass
    check_mass(mass)
    center = np.asarray(solid.center_mass, float) if com is None else np.asarray(com, float)
    if float(np.max(np.abs(mesh.extents))) > 1.0 or float(np.min(mesh.extents)) < 0.005:
        raise InvalidSetting(
            "scene.scale", f"is refused: the scaled mesh must measure 0.005 to 1 m a side, got {mesh.extents.round(4)}"
        )
    # trimesh's inertia is about its own centre of mass, for density 1; the parallel axis theorem moves it.
    offset = np.asarray(solid.center_mass, float) - center
    inertia = solid.moment_inertia * (mass / volume) + mass * (offset @ offset * np.eye(3) - np.outer(offset, offset))
    body_vertices = vertices - center
    geoms = tuple(
        Geom(f"part{i}", "mesh", (), (0.0, 0.0, 0.0), PINK, np.asarray(p, float) - center) for i, p in enumerate(parts)
    )
    hull = trimesh.convex.convex_hull(np.concatenate([g.vertices for g in geoms]))
    return ObjectShape(
        "mesh",
        tuple(float(e) for e in mesh.extents),
        float(mass),
        geoms,
        _surfaces(body_vertices[triangles]),
        _faces(hull),
        np.asarray(hull.vertices, float),
        rolls=True,
        visual=(body_vertices, np.asarray(triangles, np.int64)),
        inertia=inertia,
    )


def _surfaces(triangles: np.ndarray) -> tuple[Surface, ...]:
    """The mesh's triangles `(m, 3, 3)` in six patches, by the axis their outward normal lies nearest."""
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    areas = 0.5 * np.linalg.norm(normals, axis=1)
    keep = areas > 1e-12
    triangles, normals, areas = triangles[keep], normals[keep], areas[keep]
    axis = np.argmax(np.abs(normals), axis=1)
    sign = np.sign(normals[np.arange(len(normals)), axis])
    surfaces = []
    for a, label in enumerate("xyz"):
        for s, mark in ((1, "+"), (-1, "-")):
            mine = (axis == a) & (sign == s)
            if not np.any(mine):
                continue
            w = areas[mine]
            normal = normals[mine].sum(axis=0)
            center = (triangles[mine].mean(axis=1) * w[:, None]).sum(axis=0) / w.sum()
            surfaces.append(
                Surface(
                    f"{mark}{label}",
                    "mesh",
                    center,
                    normal / np.linalg.norm(normal),
                    np.zeros(3),
                    np.zeros(3),
                    triangles=triangles[mine],
                )
            )
    return tuple(surfaces)


def _faces(hull: Any) -> tuple[Face, ...]:
    """Facets of the convex hull on which the centre of mass (the origin) stands, the largest of near-parallel ones.

    The one facing straight down as the file is built comes first (the object as modelled, on its
    bottom), then the others by area.
    """
    in_facets = set(np.concatenate(hull.facets).tolist()) if len(hull.facets) else set()
    groups = [list(f) for f in hull.facets] + [[i] for i in sorted(set(range(len(hull.faces))) - in_facets)]
    candidates = []
    for group in groups:
        normal = hull.face_normals[group[0]]
        corners = hull.vertices[hull.faces[group]]
        foot = normal * float(corners[0, 0] @ normal)  # the centre of mass projected onto the facet's plane
        if any(_inside(foot, tri, normal) for tri in corners):
            candidates.append((float(hull.area_faces[group].sum()), normal))
    candidates.sort(key=lambda c: (float(c[1][2]) > -math.cos(math.radians(1.0)), -c[0]))
    faces: list[np.ndarray] = []
    for _, normal in candidates:
        if all(normal @ other < math.cos(math.radians(FACE_SPREAD_DEG)) for other in faces):
            faces.append(normal)
    if not faces:
        raise PushplanError("the mesh has no facet it can stand on")
    return tuple(Face(str(i), np.asarray(n, float)) for i, n in enumerate(faces))


def _inside(point: np.ndarray, tri: np.ndarray, normal: np.ndarray, margin: float = -1e-9) -> bool:
    """Is `point` (on the plane of triangle `tri`) inside it or on its edges (within `margin` [m])?"""
    for i in range(3):
        a, b, c = tri[i], tri[(i + 1) % 3], tri[(i + 2) % 3]
        inward = np.cross(normal, b - a)
        inward *= np.sign(inward @ (c - a)) / max(np.linalg.norm(inward), 1e-12)
        if (point - a) @ inward < margin:
            return False
    return True


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and bool(np.isfinite(value))
