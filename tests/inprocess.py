"""`pushplan ARGS` run in the test's own process: what a child would give (exit code, stdout, stderr), without the
second or two a child spends importing MuJoCo. For what does not cross a process boundary: parsing, messages,
exit codes, files written."""

import contextlib
import io
import os
import subprocess
import warnings

from pushplan.cli import main

PYTHON_WARNINGS = [  # Python's own filters (python -W, `warnings.filters` at start-up): what a user's run shows
    ("default", DeprecationWarning, "__main__"),
    ("ignore", DeprecationWarning, ""),
    ("ignore", PendingDeprecationWarning, ""),
    ("ignore", ImportWarning, ""),
    ("ignore", ResourceWarning, ""),
]


def pushplan(*args: str, cwd: str | os.PathLike | None = None) -> subprocess.CompletedProcess:
    """`pushplan ARGS` run from `cwd` in this process: its exit code and what it printed (the warnings a user's run
    would print on stderr too), as a finished child's."""
    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings(record=True) as seen:
        warnings.resetwarnings()
        for action, category, module in reversed(PYTHON_WARNINGS):
            warnings.filterwarnings(action, category=category, module=module)
        try:
            os.chdir(cwd or here)
            code = main(list(args))
        except SystemExit as exit:  # --help
            code = exit.code
        finally:
            os.chdir(here)
    shown = "".join(warnings.formatwarning(w.message, w.category, w.filename, w.lineno, w.line) for w in seen)
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue() + shown)
