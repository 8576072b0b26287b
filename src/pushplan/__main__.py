"""`pushplan` (the console script) and `python -m pushplan`: Ctrl-C heard from the first instant, then the command.

Until `pushplan.cli` (the dispatcher, which loads no command) is in, a Ctrl-C is only noted, not raised
as a `KeyboardInterrupt` traceback. `plan` then stops at its first poll and writes the plan so far (the
start); any other command exits 130 at once, and takes Ctrl-C as Python does from there on: one while
its module (MuJoCo, numpy, tyro) still loads exits 130 at once too.
"""

from __future__ import annotations

import signal
import sys


def main(argv: list[str] | None = None) -> int:
    """Entry point: `pushplan.cli.main` with SIGINT noted, not raised, while it loads (and `plan` sets up)."""
    heard: list[int] = []
    previous = signal.getsignal(signal.SIGINT)
    hearing = previous is signal.default_int_handler  # SIGINT ignored (a background job): leave it so
    if hearing:
        signal.signal(signal.SIGINT, lambda signum, frame: heard.append(signum))
    from pushplan import cli

    return cli.main(argv, heard if hearing else None)


if __name__ == "__main__":
    sys.exit(main())
