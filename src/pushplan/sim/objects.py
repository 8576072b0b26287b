"""Object shapes: their collision geoms, the surfaces pushes are drawn on, and the faces they rest on.

Everything is in the object's body frame, whose origin is the centre of mass, so that
an object's pose is the pose of its centre of mass (a scene's `com_offset` moves the mass
in the built model, not this frame).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from pushplan.errors import InvalidSetting, PushplanError

PINK = (0.91, 0.42, 0.62, 1.0)
GREY = (0.55, 0.57, 0.60, 1.0)


@dataclass(frozen=True)
class Geom:
    """One collision geom: `box` half-extents, `cylinder` (radius, half-height) [m], or a convex `mesh`
    (`vertices` `(n, 3)` in the body frame, `size` unused)."""

    name: str
    type: Literal["box", "cylinder", "mesh"]
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    vertices: np.ndarray | None = None


@dataclass(frozen=True)
class Surface:
    """A patch of the object's surface that a push point can be drawn on.

    `rect`: centre + u*a + v*b for u, v in [-1, 1] (a, b half-edge vectors).
    `disc`: centre + radius inside the plane normal to `normal`.
    `tube`: the lateral surface of a cylinder of axis `a` (half-height vector) and `radius`.
    `mesh`: the triangles `(k, 3, 3)` of a mesh whose outward normals lie near `normal` (`center`:
    their area-weighted centroid).
    """

    name: str
    kind: Literal["rect", "disc", "tube", "mesh"]
    center: np.ndarray
    normal: np.ndarray
    a: np.ndarray
    b: np.ndarray
    radius: float = 0.0
    triangles: np.ndarray | None = None

    @property
    def faces_one_way(self) -> bool:
        """Does the patch face one way, `normal`? (A tube faces every way round its axis: two points of it
        span a chord through the object, where two points of a patch facing one way only run along it.)"""
        return self.kind != "tube"

    @property
    def area(self) -> float:
        if self.kind == "mesh":
            return float(self._cumulative_areas[-1])
        if self.kind == "rect":
            return 4.0 * float(np.linalg.norm(self.a) * np.linalg.norm(self.b))
        if self.kind == "disc":
            return float(np.pi * self.radius**2)
        return float(2 * np.pi * self.radius * 2 * np.linalg.norm(self.a))

    def point(self, u: np.ndarray) -> np.ndarray:
        """The point of the patch at `u` `(2,)` in [0, 1]^2 (uniform `u`: uniform on the area), body frame `(3,)`."""
        if self.kind == "mesh":
            # u[0] picks a triangle by area; what is left of it and u[1] place the point uniformly in it.
            cumulative = self._cumulative_areas
            at = float(u[0]) * cumulative[-1]
            i = min(int(np.searchsorted(cumulative, at, side="right")), len(cumulative) - 1)
            lower = cumulative[i - 1] if i else 0.0
            s = np.sqrt(np.clip((at - lower) / max(cumulative[i] - lower, 1e-300), 0.0, 1.0))
            a, b, c = self.triangles[i]
            return (1 - s) * a + s * (1 - u[1]) * b + s * u[1] * c
        if self.kind == "rect":
            return self.center + (-1.0 + 2.0 * u[0]) * self.a + (-1.0 + 2.0 * u[1]) * self.b
        e1, e2 = _perpendicular_basis(self.normal if self.kind == "disc" else self.a)
        angle = 2 * np.pi * u[0]
        radial = np.cos(angle) * e1 + np.sin(angle) * e2
        if self.kind == "disc":
            return self.center + self.radius * np.sqrt(u[1]) * radial
        return self.center + (-1.0 + 2.0 * u[1]) * self.a + self.radius * radial

    @functools.cached_property
    def _cumulative_areas(self) -> np.ndarray:
        t = self.triangles
        return np.cumsum(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1))


@dataclass(frozen=True)
class Face:
    """A way of resting on the table: the body-frame outward normal that points down.

    For a `round` face (a cylinder's side) `normal` is the axis, which lies horizontal.
    """

    name: str
    normal: np.ndarray
    round: bool = False


@dataclass(frozen=True)
class ObjectShape:
    """The geometry of one object, in its centre-of-mass body frame."""

    kind: str
    """Its kind's name in `sim.kinds.OBJECT_KINDS`."""
    size: tuple[float, float, float]
    mass: float
    geoms: tuple[Geom, ...]
    surfaces: tuple[Surface, ...]
    faces: tuple[Face, ...]
    hull: np.ndarray
    """`(n, 3)` points whose convex hull is the object: for lowest-point checks."""
    symmetry: str = "none"
    """The turns that leave the object the same (`poses.Symmetry`): a goal's rotation error ignores them."""
    rolls: bool = False
    """Can it roll on the table (a round face, a mesh)? Then its contacts get rolling resistance."""
    visual: tuple[np.ndarray, np.ndarray] | None = None
    """A mesh object's mesh as given, for looks: vertices `(n, 3)` in the body frame, triangles `(m, 3)`."""
    inertia: np.ndarray | None = None
    """`(3, 3)` inertia about the centre of mass [kg m^2] where it is not the geoms' (a mesh object's)."""

    def face_name(self, face: str | int | tuple[float, ...] | list[float]) -> str:
        """The name of the face that `face` means: a name, an index into `faces`, or a body-frame direction
        `(3,)` that faces the table (the nearest face's, within 30 degrees)."""
        names = [f.name for f in self.faces]
        listed = ", ".join(f"{i}: {n}" for i, n in enumerate(names))
        if isinstance(face, str) and face in names:
            return face
        if isinstance(face, str) and face.isdigit():
            face = int(face)
        if isinstance(face, int) and not isinstance(face, bool):
            if not 0 <= face < len(names):
                raise PushplanError(f"the {self.kind} has no face {face}; its faces: {listed}")
            return names[face]
        if isinstance(face, (tuple, list)) and len(face) == 3 and all(_is_number(v) for v in face):
            down = np.asarray(face, dtype=float)
            if np.linalg.norm(down) < 1e-9:
                raise PushplanError(f"a face direction must not be zero, got {list(face)}")
            down /= np.linalg.norm(down)
            scores = [
                math.sqrt(max(0.0, 1.0 - float(f.normal @ down) ** 2)) if f.round else float(f.normal @ down)
                for f in self.faces
            ]
            best = int(np.argmax(scores))
            if scores[best] < math.cos(math.radians(30.0)):
                raise PushplanError(
                    f"no face of the {self.kind} points within 30 degrees of {list(face)}; its faces: {listed}"
                )
            return names[best]
        raise PushplanError(f"{face!r} is not a face of the {self.kind}; its faces: {listed}")

    @property
    def radius(self) -> float:
        """Distance from the centre of mass to the farthest point [m]."""
        return float(np.max(np.linalg.norm(self.hull, axis=1)))


DEFAULT_SIZES: dict[str, tuple[float, float, float]] = {
    "polyflap": (0.14, 0.14, 0.006),  # flange length, flange width (along the fold), thickness
    "box": (0.10, 0.10, 0.10),  # full extents x, y, z
    "cylinder": (0.08, 0.08, 0.12),  # diameter, diameter, height
}
DEFAULT_MASSES = {"polyflap": 0.25, "box": 0.5, "cylinder": 0.4}
DEFAULT_FACES: dict[str, tuple[str | None, str | None]] = {"polyflap": ("a", "b")}
"""The faces of the default problem's start and goal: the polyflap's is the paper's flip; an object
not named here rests on its first stable face at both (None)."""


MESH_KEYS = ("mesh", "scale", "density", "com")
"""The scene keys that only a mesh object takes."""


def primitive(kind: str, build: Callable[[tuple, float], ObjectShape]) -> Callable[[Any], ObjectShape]:
    """The object kind of a built-in shape: `build(size, mass)` with the scene's size and mass or the defaults."""

    def make(scene: Any) -> ObjectShape:
        for key in MESH_KEYS:
            if getattr(scene, key, None) is not None:
                raise InvalidSetting(f"scene.{key}", f"is refused: it is for object = mesh, not the {kind}")
        size = DEFAULT_SIZES[kind] if scene.size is None else scene.size
        mass = DEFAULT_MASSES[kind] if scene.mass is None else scene.mass
        if not (
            isinstance(size, (tuple, list))
            and len(size) == 3
            and all(_is_number(s) and 0.005 <= s <= 1.0 for s in size)
        ):
            raise InvalidSetting(
                "scene.size", f"is refused: object size must be 3 extents between 0.005 and 1 m, got {size!r}"
            )
        check_mass(mass)
        try:
            return build(tuple(float(s) for s in size), float(mass))
        except PushplanError as err:
            raise InvalidSetting("scene.size", f"is refused: {err}") from None

    return make


def check_mass(mass: object) -> None:
    if not (_is_number(mass) and 0.001 <= mass <= 100.0):
        raise InvalidSetting("scene.mass", f"is refused: object mass must be between 0.001 and 100 kg, got {mass!r}")


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and bool(np.isfinite(value))


def _rect(name: str, center, normal, a, b) -> Surface:
    return Surface(
        name, "rect", np.array(center, float), np.array(normal, float), np.array(a, float), np.array(b, float)
    )


def _box_corners(center, half) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return np.asarray(center, float) + signs * np.asarray(half, float)


def _box_surfaces(prefix: str, center, half) -> list[Surface]:
    c, h = np.asarray(center, float), np.asarray(half, float)
    surfaces = []
    for axis, label in enumerate("xyz"):
        u, v = [i for i in range(3) if i != axis]
        for sign, s in ((1, "+"), (-1, "-")):
            normal = np.zeros(3)
            normal[axis] = sign
            a, b = np.zeros(3), np.zeros(3)
            a[u], b[v] = h[u], h[v]
            surfaces.append(_rect(f"{prefix}{s}{label}", c + normal * h[axis], normal, a, b))
    return surfaces


def box_shape(size, mass) -> ObjectShape:
    half = np.array(size) / 2
    geoms = (Geom("box", "box", tuple(half), (0.0, 0.0, 0.0), PINK),)
    # The first face is the default resting face: the box as built, on its bottom.
    faces = tuple(
        sorted((Face(s.name, s.normal) for s in _box_surfaces("", (0, 0, 0), half)), key=lambda f: f.name != "-z")
    )
    return ObjectShape(
        "box", size, mass, geoms, tuple(_box_surfaces("", (0, 0, 0), half)), faces, _box_corners((0, 0, 0), half)
    )


def cylinder_shape(size, mass) -> ObjectShape:
    if abs(size[0] - size[1]) > 1e-9:
        raise PushplanError(f"a cylinder's first two sizes are its diameter and must be equal, got {list(size)}")
    radius, half_height = size[0] / 2, size[2] / 2
    geoms = (Geom("cylinder", "cylinder", (radius, half_height), (0.0, 0.0, 0.0), PINK),)
    z = np.array([0.0, 0.0, 1.0])
    surfaces = (
        Surface("top", "disc", z * half_height, z, np.zeros(3), np.zeros(3), radius),
        Surface("bottom", "disc", -z * half_height, -z, np.zeros(3), np.zeros(3), radius),
        Surface("side", "tube", np.zeros(3), np.zeros(3), z * half_height, np.zeros(3), radius),
    )
    faces = (Face("bottom", -z), Face("top", z), Face("side", z, round=True))
    angles = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    rim = np.stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros_like(angles)], axis=1)
    hull = np.concatenate([rim + z * half_height, rim - z * half_height])
    return ObjectShape("cylinder", size, mass, geoms, surfaces, faces, hull, symmetry="axis", rolls=True)


def polyflap_shape(size, mass) -> ObjectShape:
    """Two flanges joined at 90 degrees along the body y axis: `a` lies along +x, `b` rises along +z.

    Built in a fold frame (the outer fold edge on the y axis), then shifted to the centre of mass.
    """
    s, w, t = size
    if t >= s / 2:
        raise PushplanError(f"polyflap thickness {t} m must be under half its flange length {s} m")
    # Flange b starts above flange a so that the two boxes do not overlap.
    a_center, a_half = np.array([s / 2, 0, t / 2]), np.array([s / 2, w / 2, t / 2])
    b_center, b_half = np.array([t / 2, 0, (s + t) / 2]), np.array([t / 2, w / 2, (s - t) / 2])
    vol_a, vol_b = np.prod(a_half), np.prod(b_half)
    com = (a_center * vol_a + b_center * vol_b) / (vol_a + vol_b)
    a_center, b_center = a_center - com, b_center - com

    def keep(surfaces: list[Surface], names: set[str]) -> list[Surface]:
        return [x for x in surfaces if x.name in names]

    surfaces = keep(_box_surfaces("a", a_center, a_half), {"a-z", "a+z", "a+x", "a+y", "a-y"})
    surfaces += keep(_box_surfaces("b", b_center, b_half), {"b+x", "b+z", "b+y", "b-y"})
    # b's outer face runs down over the end of flange a, to the table.
    outer_center = np.array([0.0, 0.0, s / 2]) - com
    surfaces.append(_rect("b-x", outer_center, (-1, 0, 0), (0, w / 2, 0), (0, 0, s / 2)))
    # The inner face of a stops where b begins.
    surfaces = [
        _rect("a+z", a_center + [t / 2, 0, t / 2], (0, 0, 1), ((s - t) / 2, 0, 0), (0, w / 2, 0))
        if x.name == "a+z"
        else x
        for x in surfaces
    ]
    geoms = (
        Geom("flange_a", "box", tuple(a_half), tuple(a_center), PINK),
        Geom("flange_b", "box", tuple(b_half), tuple(b_center), GREY),
    )
    faces = (
        Face("a", np.array([0.0, 0.0, -1.0])),
        Face("b", np.array([-1.0, 0.0, 0.0])),
        # Upside down, standing on the free edges of both flanges (an inverted V).
        Face("ab", np.array([1.0, 0.0, 1.0]) / np.sqrt(2)),
    )
    hull = np.concatenate([_box_corners(a_center, a_half), _box_corners(b_center, b_half)])
    return ObjectShape("polyflap", size, mass, geoms, tuple(surfaces), faces, hull)


def _perpendicular_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    other = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, other)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)
