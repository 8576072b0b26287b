"""plan.json's schema: its version, the checks of each key as a plan file is read (one line naming the bad key),
and the files a plan bundles beside itself."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pushplan.config.files import write_atomic
from pushplan.config.problem import Problem
from pushplan.errors import PushplanError, short
from pushplan.geometry.poses import (
    finite_numbers,
)

SCHEMA = "pushplan.plan/1"


def _integer(value: Any, name: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise ValueError(f"{name} must be an integer, got {short(value)}")
    return value


def _check_kind(value: Any, kind: str, name: str) -> None:
    """`value` is of the kind a field's annotation `kind` names (`float`, `int | None`, `str`), else ValueError."""
    if value is None and "None" in kind:
        return
    number = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if kind.startswith("float") and not number:
        raise ValueError(f"{name} must be a finite number, got {short(value)}")
    if kind.startswith("int") and not (number and isinstance(value, int)):
        raise ValueError(f"{name} must be an integer, got {short(value)}")
    if kind.startswith("str") and not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {short(value)}")


SUMMARY = {"goal_distance": "float", "translation_error_m": "float", "rotation_error_deg": "float", "seed": "int"}
"""plan.json's keys that repeat what its pushes and problem say, for a reader's convenience: checked for their kind."""


def _check_summary(data: dict[str, Any]) -> None:
    """The summary keys (`SUMMARY`, `cost`), each of the right kind, else ValueError (KeyError where missing)."""
    for key, kind in SUMMARY.items():
        _check_kind(data[key], kind, key)
    cost = _table(data["cost"], "cost")
    for key, value in cost.items():
        _check_kind(value, "int" if key == "pushes" else "float | None", f"cost.{key}")


def _tree(value: Any, path: list[int]) -> dict[str, list]:
    """plan.json's `tree`, checked: `poses` rows of 7 numbers, `parents` a node (or -1) for each, `iterations` the
    iteration that added each, `time_s` when; `path` nodes of it. ValueError naming what is wrong."""
    tree = _table(value, "tree")
    if not tree:
        return tree
    poses = finite_numbers(tree.get("poses"), (-1, 7), "tree.poses", "rows of 7 numbers")
    n = len(poses)
    for key, low, high, what in (("parents", -1, n, "nodes (root: -1)"), ("iterations", 0, None, "iterations")):
        items = _list(tree.get(key), f"tree.{key}")
        ok = all(
            isinstance(v, int) and not isinstance(v, bool) and low <= v and (high is None or v < high) for v in items
        )
        if len(items) != n or not ok:
            raise ValueError(f"tree.{key} must be {n} {what}, one per node, got {short(items)}")
    if "time_s" in tree:
        finite_numbers(tree["time_s"], (n,), "tree.time_s", f"{n} numbers (one per node)")
    if any(not 0 <= node < n for node in path):
        raise ValueError(f"path must name nodes of the tree (0 to {n - 1}), got {short(path)}")
    return tree


def _not_a_json_number(word: str) -> float:
    """`json.loads`'s hook for NaN and Infinity, which Python writes and JSON has not: refused (plan.json has none)."""
    raise ValueError(f"it holds {word}, which is not a JSON number")


def _reason(err: Exception) -> str:
    """What is wrong, in the words of the error (a missing key said as such), without Python's class names."""
    return f"it has no {err.args[0]!r}" if isinstance(err, KeyError) else str(err)


def _boolean(value: Any, name: str) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be true or false, got {short(value)}")
    return value


def _table(value: Any, name: str) -> dict:
    if not isinstance(value, dict):
        raise ValueError(f"{name} must be a table, got {short(value)}")
    return value


def _list(value: Any, name: str) -> list:
    if not isinstance(value, list):
        raise ValueError(f"{name} must be a list, got {short(value)}")
    return value


BUNDLED: dict[str, Callable[[bytes], bool]] = {
    "mesh": lambda content: True,  # an OBJ's materials are for looks: its geometry stands alone
    "robot_file": lambda content: re.search(rb"\bfile\s*=", content) is None,  # names no meshes nor includes
}
"""The files that `Plan.save` copies beside plan.json, where their content stands alone; an arm's MJCF file that
names its links' meshes (relative to itself) stays where it is, and the plan names it there."""


def bundled(problem: Problem, folder: Path) -> Problem:
    """`problem` with its `BUNDLED` files in `folder`: copied there under their own name (or, where another file has
    it, the name and the first 8 hex digits of the content's SHA-256), unless that very file is there already."""
    scene = problem.scene
    for key, standalone in BUNDLED.items():
        named = getattr(scene, key)
        if named is None:
            continue
        source = Path(named).expanduser().resolve()
        try:
            content = source.read_bytes()
        except OSError as err:
            raise PushplanError(f"cannot read scene.{key} {source}: {err.strerror}") from None
        if not standalone(content):
            continue
        target = folder / source.name
        if target.is_file() and target.read_bytes() != content:
            target = folder / f"{source.stem}-{hashlib.sha256(content).hexdigest()[:8]}{source.suffix}"
        if not (target.is_file() and target.read_bytes() == content):
            write_atomic(target, content)  # whole or not at all: plans written at once may share it
        scene = dataclasses.replace(scene, **{key: str(target.resolve())})
    return dataclasses.replace(problem, scene=scene)


def file_sha256(path: str) -> str:
    """SHA-256 (hex) of a file's content."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as err:
        raise PushplanError(f"cannot read {path}: {err.strerror}") from None


def _check_files(data: dict[str, Any], source: str) -> None:
    """Refuse a plan whose files (already resolved in `data["problem"]`) are missing or changed, in one line."""
    hashes = data.get("file_sha256", {})
    scene = data["problem"].get("scene", {})
    if not isinstance(hashes, dict) or not isinstance(scene, dict):
        raise PushplanError(f"{source} is not a valid plan: file_sha256 and problem.scene must be tables")
    for name, digest in hashes.items():
        path = scene.get(name.removeprefix("scene."))
        if not isinstance(path, str):
            raise PushplanError(f"{source} is not a valid plan: file_sha256 names {name}, which its problem does not")
        if not Path(path).is_file():
            raise PushplanError(
                f"{source}: its {name} is not there: {path} (a plan names its files relative to its own folder: "
                "move or copy them with it)"
            )
        if file_sha256(path) != digest:
            raise PushplanError(
                f"{source}: its {name} {path} is not the file it was planned with (its SHA-256 differs): "
                "plan again with the file as it is now"
            )
