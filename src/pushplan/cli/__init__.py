"""The `pushplan` command: `main` picks the command, runs it, and turns bad input into one line and exit 2.

Each command is a module of its own (`pushplan.cli.plan` ...), whose function (or, for `plan`, dataclass) tyro
makes into flags. A command's module loads only when it runs or shows its help: the overview (`pushplan --help`)
reads the commands' docstrings from their source, so it loads none of them, nor MuJoCo.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from pushplan.cli.commands import COMMANDS, command
from pushplan.errors import PushplanError


def main(argv: list[str] | None = None, heard: list[int] | None = None) -> int:
    """Entry point of the `pushplan` console script (through `pushplan.__main__`).

    `heard`: the list a SIGINT handler that only notes Ctrl-C appends to, installed before this module loaded:
    `plan` stops at its first poll and writes the start; any other command exits 130 at once, and Ctrl-C
    raises again from here on, while it loads too.
    """
    args = sys.argv[1:] if argv is None else list(argv)
    name = args[0] if args and args[0] in COMMANDS else None
    if heard is not None and name != "plan":
        signal.signal(signal.SIGINT, signal.default_int_handler)  # the other commands take Ctrl-C as they did
        if heard:
            print("pushplan: interrupted", file=sys.stderr)
            return 130
    try:
        if name is None:  # the overview, `--help`, or an unknown command: tyro says which
            return _overview(args)
        return _run(name, args[1:], heard)
    except PushplanError as err:
        print(f"pushplan: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pushplan: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `pushplan plan --help | head`: the reader has gone, nothing is lost
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 141


def _run(name: str, args: list[str], heard: list[int] | None) -> int:
    """Run command `name` on `args`: its own `run`, else tyro's parse of its function."""
    from pushplan.cli.flags import parse

    target = command(name)
    if hasattr(target, "run"):
        return target.run(args, heard)
    return int(parse(target, args, f"pushplan {name}"))


def _overview(args: list[str]) -> int:
    """`pushplan` with no command: the overview for --help, else the one-line error for what `args` has instead."""
    if args in (["--help"], ["-h"]):
        print(overview())
        return 0
    import tyro

    from pushplan.cli.flags import REGISTRY, one_line_errors

    with one_line_errors(args):
        tyro.extras.subcommand_cli_from_dict(
            {name: _described(name) for name in COMMANDS}, args=args, prog="pushplan", registry=REGISTRY
        )
    return 2


def overview() -> str:
    """`pushplan --help`: every command with the first line of its docstring (plain text: no flags to show, so
    tyro, a fifth of a second to load, is not needed)."""
    width = max(map(len, COMMANDS)) + 2
    firsts = {name: " ".join(_described(name).__doc__.split("\n\n")[0].split()) for name in COMMANDS}
    lines = [f"  {name.ljust(width)}{first}" for name, first in firsts.items()]
    return "\n".join(
        [
            f"usage: pushplan {{{','.join(COMMANDS)}}} [OPTIONS]",
            "",
            "Plan robot pushes that carry an object to a goal pose, with a physics simulator as the model.",
            "`pushplan COMMAND --help` shows a command's options.",
            "",
            "commands:",
            *lines,
        ]
    )


def _described(name: str) -> Callable[[], int]:
    """A stand-in for command `name` that the overview describes as the command: its docstring, read from its
    module's source without loading the module."""
    module, _, attribute = COMMANDS[name].partition(":")
    source = Path(importlib.util.find_spec(module).origin).read_text(encoding="utf-8")
    found = (node for node in ast.parse(source).body if getattr(node, "name", None) == attribute)

    def stand_in() -> int:
        return 2

    stand_in.__doc__ = ast.get_docstring(next(found))
    return stand_in
