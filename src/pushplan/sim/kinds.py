"""The object kinds: one builder per kind, from the scene's object settings to an `ObjectShape`.

A new kind is one function `scene -> ObjectShape` and one line in `OBJECT_KINDS` (its name in
`ObjectKind` beside it); nothing outside asks which kind an object is.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, get_args

from pushplan.errors import InvalidSetting
from pushplan.sim.mesh import mesh_object
from pushplan.sim.objects import ObjectShape, box_shape, cylinder_shape, polyflap_shape, primitive

OBJECT_KINDS: dict[str, Callable[[Any], ObjectShape]] = {
    "polyflap": primitive("polyflap", polyflap_shape),
    "box": primitive("box", box_shape),
    "cylinder": primitive("cylinder", cylinder_shape),
    "mesh": mesh_object,
}
ObjectKind = Literal["polyflap", "box", "cylinder", "mesh"]
assert tuple(OBJECT_KINDS) == get_args(ObjectKind)


def make_object(scene: Any) -> ObjectShape:
    """The shape of the scene's object (`scene`: a `SceneConfig`, or anything with its object fields)."""
    build = OBJECT_KINDS.get(scene.object)
    if build is None:
        raise InvalidSetting(
            "scene.object", f"is refused: unknown object {scene.object!r}; choose {', '.join(OBJECT_KINDS)}"
        )
    return build(scene)
