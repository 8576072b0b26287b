"""How `pushplan`'s flags read (tyro, with pushplan's rules), and tyro's parse errors said in one line."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import re
import types
import typing
import warnings
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

import tyro
from tyro.constructors import ConstructorRegistry, PrimitiveConstructorSpec, PrimitiveTypeInfo

from pushplan.errors import PushplanError, did_you_mean

T = TypeVar("T")
Rule = Callable[[Any], Any]

REGISTRY = ConstructorRegistry()
"""How `pushplan`'s flags read: numbers in tuples with commas (and, once `pushplan.cli.plan` loads, its short
flags)."""


def parse(subject: Callable[..., T], args: list[str], prog: str, **kwargs: Any) -> T:
    """`tyro.cli(subject)` on `args` with pushplan's rules; a parse error is one PushplanError line."""
    with one_line_errors(args):
        return tyro.cli(subject, args=args, prog=prog, registry=REGISTRY, **kwargs)


def stepping_aside(rule: Rule) -> Rule:
    """`rule`, which asks tyro for its own spec of the type it is given: asked again while it asks, it returns None,
    so that tyro's own rule (or an earlier one of ours) answers."""
    asking: list[bool] = []

    @functools.wraps(rule)
    def guarded(info: Any) -> Any:
        if asking:
            return None
        asking.append(True)
        try:
            return rule(info)
        finally:
            asking.pop()

    return guarded


@REGISTRY.primitive_rule
def _comma_separated(info: PrimitiveTypeInfo) -> PrimitiveConstructorSpec | None:
    """A tuple of numbers (or None) is one comma-separated argument, as every option here: `--scene.size 0.1,0.1,0.2`.

    A tuple of any length also takes its numbers space-separated (`experiment --pushes 4 8 12`).
    """
    kind, optional = info.type, False
    members = typing.get_args(kind)
    if type(None) in members and len(members) == 2:
        kind, optional = next(m for m in members if m is not type(None)), True
    items = typing.get_args(kind)
    if typing.get_origin(kind) is not tuple or not items or items[0] not in (int, float):
        return None
    number, length = items[0], None if items[-1] is Ellipsis else len(items)
    if any(item not in (number, Ellipsis) for item in items):
        return None
    word = number.__name__.upper()

    def parse(tokens: list[str]) -> tuple | None:
        text = ",".join(tokens)
        if optional and text.lower() == "none":
            return None
        try:
            values = tuple(number(v) for v in text.split(",") if v.strip())
        except ValueError:
            values = ()
        if not values or (length is not None and len(values) != length):
            raise ValueError(
                f"must be {length or 'some'} comma-separated {'integers' if number is int else 'numbers'}, got {text!r}"
            )
        return values

    return PrimitiveConstructorSpec(
        nargs=1 if length is not None else "+",
        metavar=",".join([word] * length) if length is not None else f"{word},...",
        instance_from_str=parse,
        is_instance=lambda value: (optional and value is None) or isinstance(value, tuple),
        str_from_instance=lambda value: ["None" if value is None else ",".join(f"{v:g}" for v in value)],
    )


@REGISTRY.primitive_rule
@stepping_aside
def _optional_metavar(info: PrimitiveTypeInfo) -> PrimitiveConstructorSpec | None:
    """An optional setting (`T | None`) read as tyro reads it (`None` typed gives None), shown in --help as its
    value alone (`--problem PATH`, `--scene.joints STR [STR ...]`): the default says when it may be left out."""
    members = typing.get_args(info.type)
    if typing.get_origin(info.type) not in (typing.Union, types.UnionType):
        return None
    if type(None) not in members or len(members) != 2:
        return None
    spec = ConstructorRegistry.get_primitive_spec(info)  # tyro's own (or ours above; this rule steps aside)
    if not isinstance(spec, PrimitiveConstructorSpec):
        return None
    metavar = re.sub(r"^\{None\}\|", "", spec.metavar).replace("{None,", "{")
    metavar = re.sub(r"^\{\[(.*)\]\}$", r"\1", metavar)  # {[STR [STR ...]]}: one name or more
    return dataclasses.replace(spec, metavar=metavar)


@contextlib.contextmanager
def one_line_errors(args: list[str]) -> Iterator[None]:
    """Turn tyro's own errors (unknown option, bad value ...) into one PushplanError line.

    tyro's hook for them is marked experimental (`tyro._errors`, pinned in pyproject.toml); without it,
    tyro prints its own message box and exits 2.
    """
    try:
        from tyro._errors import on_parse_error
    except ImportError:
        yield
        return
    with on_parse_error(lambda event: _parse_error(event, args)):
        yield


def _parse_error(event: Any, args: list[str]) -> None:
    """Raise the PushplanError that says what tyro's parse `event` is, in the words the user typed."""
    from pushplan.cli.commands import COMMANDS

    kind, prog = type(event).__name__, getattr(event, "prog", "pushplan")
    try:
        name = _typed_name(getattr(event, "argument", None), args)
        if kind == "UnrecognizedArgs":
            token = event.tokens[0]
            if prog == "pushplan" and not token.startswith("-"):
                guess = did_you_mean(token, COMMANDS) or f"; choose one of {', '.join(COMMANDS)}"
                text = f"unknown command {token!r}{guess}"
            elif token.startswith("-"):
                flag = token.split("=", 1)[0]
                text = f"unknown option {flag}{did_you_mean(flag, _flags_of(prog))}"
            else:
                text = f"unexpected argument {token!r}"
        elif kind == "InvalidChoice":
            text = f"{name} must be one of {', '.join(event.choices)}, got {event.value!r}"
        elif kind == "BadValue":
            text = f"{name} needs a value" if event.reason == "too_few_values" else f"{name} takes no value"
        elif kind == "MissingArgs":
            text = "missing " + ", ".join(_typed_name(a.arg, args) for a in event.missing_arguments)
        elif kind == "MissingSubcommand":
            text = f"choose a command: {', '.join(COMMANDS)}"
        elif kind == "InstantiationFailure":
            text = f"{name} {_value_problem(event.message)}"
        else:
            text = f"the command line is not understood ({kind})"
    except Exception:  # the event's internals are tyro's: never let reading them hide the error
        text = f"the command line is not understood ({kind})"
    raise PushplanError(f"{text} (see {prog} --help)")


def _flags_of(prog: str) -> list[str]:
    """Every flag of command `prog` (`pushplan plan`), for a "did you mean"; none where tyro cannot say."""
    from pushplan.cli.commands import COMMANDS, command

    name = prog.removeprefix("pushplan").strip()
    if name not in COMMANDS:
        return []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # get_parser is marked deprecated; it is the one way to list the flags
            parser = tyro.extras.get_parser(command(name), registry=REGISTRY)
    except Exception:  # tyro's internals: a missing suggestion must not hide the error itself
        return []
    return [flag for flag in parser._option_string_actions if flag.startswith("--")]


def _typed_name(argument: Any, args: list[str]) -> str:
    """The flag (or positional name) of a tyro argument, spelled as the user typed it where they did."""
    if argument is None:
        return "an argument"
    name = argument.display_name()
    for alias in argument.field.argconf.aliases or ():
        if any(t == alias or t.startswith(alias + "=") for t in args):
            return alias
    return name if name.startswith("-") else name.upper()


def _value_problem(message: str) -> str:
    """tyro's (Python's) complaint about a value, said plainly."""
    first = message.strip().splitlines()[0]
    for python, plain in (
        ("invalid literal for int() with base 10: ", "an integer"),
        ("could not convert string to float: ", "a number"),
    ):
        if python in first:
            return f"must be {plain}, got {first.split(python, 1)[1]}"
    return first if first.startswith("must") else f"has a bad value: {first}"
