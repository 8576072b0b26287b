"""What the commands share: the console, output folders, progress bars, naming a bad setting as it was given."""

from __future__ import annotations

import contextlib
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from rich.console import Console

from pushplan.errors import InvalidSetting, PushplanError

if TYPE_CHECKING:
    from pushplan.config.problem import Problem

console = Console(stderr=True)
T = TypeVar("T")


def pool_size(workers: int) -> int | None:
    """The number of workers a `--workers` flag asks for: None for 0 (all cores)."""
    if workers < 0:
        raise PushplanError(f"--workers must be 0 (all cores) or more, got {workers}")
    return workers or None


def writable(folder: Path) -> Path:
    """Create `folder` if needed and check that a file can be written there, before any work."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".pushplan-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise PushplanError(f"cannot write to output folder {folder}: {err.strerror or err}") from None
    return folder


@contextlib.contextmanager
def output_folder(folder: Path) -> Iterator[Path]:
    """`writable(folder)` for the command's output; a folder made here is removed again, while still empty, when
    the command fails (bad input found only once the model is built: an obstacle over the start, a busy --view)."""
    made = not folder.exists()
    writable(folder)
    try:
        yield folder
    except PushplanError:
        if made:
            with contextlib.suppress(OSError):  # not empty: something was written, keep it
                folder.rmdir()
        raise


def counting(label: str, work: Callable[[Callable[[int, int], None]], T]) -> T:
    """`work(tick)` under a progress bar that `tick(done, total)` moves."""
    from rich import progress

    with progress.Progress(console=console, transient=True) as bar:
        task = bar.add_task(label, total=None)
        return work(lambda done, total: bar.update(task, completed=done, total=total))


def report_failures(rows: Iterable[dict]) -> int:
    """Say which trials raised on every attempt; how many did."""
    from pushplan.studies.experiments import failed

    broken = [row for row in rows if failed(row)]
    for row in broken:
        console.print(f"trial {row['key']} failed {row['attempts']} times: {row['error']}", markup=False)
    return len(broken)


def pose_text(pose: Sequence[float], face: str | None) -> str:
    """Where an object is, for people: its centre in cm (rounded to 0.1 mm) and the face it rests on."""
    on = f"on face {face}" if face is not None else "on no face"
    return f"at x {pose[0] * 100:.2f} cm, y {pose[1] * 100:.2f} cm, {on}"


def validated(problem: Problem, flags: dict[str, str], source: Path | None = None) -> Problem:
    """`problem.validated()`, a bad setting named as the user gave it (`naming`)."""
    with naming(flags, source):
        return problem.validated()


@contextlib.contextmanager
def naming(flags: dict[str, str], source: Path | None = None) -> Iterator[None]:
    """Name a bad setting (an `InvalidSetting` raised inside) as the user gave it: by its flag, else by the problem
    file it came from (`FILE: obstacle[2].size`, `problem.file_key`), else as the API has it.

    A setting of obstacle i (`scene.obstacles[i]...`) is named by its flag `--scene.obstacles.i.KEY`, or, for one
    about the whole obstacle (it overlaps the start, it is off the table), by the flags given for it:
    `--scene.obstacles.2.x: obstacle[2] ...`.
    """
    try:
        yield
    except InvalidSetting as err:
        from pushplan.config.files import file_key

        key = re.sub(r"\[(\d+)\]", r".\1", err.key)  # scene.obstacles[2].size -> scene.obstacles.2.size
        for candidate in (key, key.split(".")[0]):
            if candidate in flags:
                raise err.named(flags[candidate]) from None
        given = [flag for setting, flag in flags.items() if setting.startswith(key + ".")]
        if given and key.startswith("scene.obstacles."):
            raise err.named(f"{', '.join(given)}: {file_key(err.key)}") from None
        if source is not None:
            raise err.named(f"{source}: {file_key(err.key)}") from None
        raise
