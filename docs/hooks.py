"""MkDocs hook: the pages' generated parts, made at every build from the code so that they cannot drift.

A page asks for one with a marker line, replaced by `on_page_markdown`:

    <!-- generated: problem-keys -->   every key of a problem file, from the config dataclasses
    <!-- generated: cli -->            every command's `pushplan CMD --help`

`problem_keys()` lists the same keys as (table, key) pairs; `tests/test_docs.py` compares them with the keys
`Problem.from_file_dict` accepts.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import os
import subprocess
import sys
import textwrap
import types
import typing
from typing import Any, Literal

MARKER = "<!-- generated: {} -->"


def _field_docs(cls: type) -> dict[str, str]:
    """The docstrings written under a dataclass's fields (the string right after `name: type = default`)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    docs = {}
    for node, after in itertools.pairwise(body):
        named = isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
        text = isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) and after.value.value
        if named and isinstance(text, str):
            docs[node.target.id] = inspect.cleandoc(text)
    return docs


def _default(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "required"
    if value is None:
        return "(left out)"
    if isinstance(value, tuple):
        return "[]" if not value else "[" + ", ".join(repr(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int) and value >= 10_000:
        return f"{value:_}"
    return repr(value)


def _tables() -> list[tuple[str, type | None, tuple[str, ...]]]:
    """(table as a problem file writes it, its dataclass, the fields it does not take) for every table."""
    from pushplan.config.model import ModelConfig
    from pushplan.config.planner import PlannerConfig
    from pushplan.config.problem import Placement
    from pushplan.config.scene import SceneConfig
    from pushplan.sim.obstacles import Obstacle

    return [
        ("[scene]", SceneConfig, ("obstacles",)),  # written as [[obstacle]] tables
        ("[start]", Placement, ("symmetry",)),  # the goal's alone
        ("[goal]", Placement, ()),
        ("[planner]", PlannerConfig, ()),
        ("[[obstacle]]", Obstacle, ()),
        ("[model]", ModelConfig, ()),
    ]


def _type(hint: Any) -> str:
    """A field's type as a problem file writes it: choices quoted, tuples as arrays, None as 'none'."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Literal:
        return " \\| ".join(f'"{a}"' for a in args)
    if origin in (typing.Union, types.UnionType):  # `X | None`: TOML has no null, the key is left out instead
        return " \\| ".join(_type(a) for a in args if a is not type(None))
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"[{_type(args[0])}, ...]"
        return f"[{', '.join(_type(a) for a in args)}]"
    return {type(None): "none", float: "number", int: "integer", str: "string", bool: "boolean"}.get(
        hint, getattr(hint, "__name__", str(hint))
    )


def _rows(cls: type, skip: tuple[str, ...]) -> list[str]:
    docs, hints = _field_docs(cls), typing.get_type_hints(cls)
    return [
        f"| `{f.name}` | {_type(hints[f.name])} | {_cell(_default(f))} | {_cell(docs.get(f.name, ''))} |"
        for f in dataclasses.fields(cls)
        if f.name not in skip
    ]


def _top_level() -> tuple[type, tuple[str, ...]]:
    """The keys outside every table: the `Problem` fields that are not tables."""
    from pushplan.config.problem import Problem

    return Problem, ("scene", "start", "goal", "planner", "model")


def problem_keys() -> list[tuple[str, str]]:
    """Every key of a problem file the reference lists, as (table, key); the top level's table is ''."""
    top, skip = _top_level()
    keys = [("", f.name) for f in dataclasses.fields(top) if f.name not in skip]
    for table, cls, skip in _tables():
        keys += [(table, f.name) for f in dataclasses.fields(cls) if f.name not in skip]
    return keys


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def problem_keys_markdown() -> str:
    """One table per problem-file table: key, type, default, meaning (with units) from the field's docstring."""
    head = ["| key | type | default | meaning |", "|---|---|---|---|"]
    out = ["### The top level", "", *head, *_rows(*_top_level())]
    for table, cls, skip in _tables():
        out += ["", f"### `{table}`", "", *head, *_rows(cls, skip)]
    return "\n".join(out)


def _help(command: str) -> str:
    env = {**os.environ, "COLUMNS": "100", "NO_COLOR": "1", "TERM": "dumb"}
    args = [sys.executable, "-m", "pushplan.cli", *([command] if command else []), "--help"]
    done = subprocess.run(args, capture_output=True, text=True, env=env, timeout=120, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"pushplan {command} --help failed: {done.stderr.strip()}")
    return done.stdout.rstrip()


def cli_markdown() -> str:
    """`pushplan --help` and `pushplan CMD --help` for every command, as they print today."""
    from pushplan.cli import COMMANDS

    out = ["## pushplan", "", "```text", _help(""), "```"]
    for name in COMMANDS:
        out += ["", f"## pushplan {name}", "", "```text", _help(name), "```"]
    return "\n".join(out)


GENERATORS = {"problem-keys": problem_keys_markdown, "cli": cli_markdown}


def on_page_markdown(markdown: str, **_: Any) -> str:
    for name, make in GENERATORS.items():
        marker = MARKER.format(name)
        if marker in markdown:
            markdown = markdown.replace(marker, make())
    return markdown
