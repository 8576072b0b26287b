"""Problem files and plan files on disk: the shipped problems, TOML reading, paths relative to a file, digests,
and writes that leave whole files or none."""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pushplan.errors import PushplanError

FILE_KEYS = ("mesh", "robot_file")
"""The scene keys that name a file: in a problem file named relative to that file, in plan.json to the plan's folder."""


def files_resolved(data: Any, folder: Path) -> Any:
    """The problem dict `data` with the files its scene names (`FILE_KEYS`) read relative to `folder`, made absolute:
    where they are, whatever the working folder."""
    scene = data.get("scene") if isinstance(data, dict) else None
    for key in FILE_KEYS:
        named = scene.get(key) if isinstance(scene, dict) else None
        if isinstance(named, str):
            scene = {**scene, key: str((folder / Path(named).expanduser()).resolve())}
            data = {**data, "scene": scene}
    return data


def relative_path(named: str, folder: str | Path) -> str:
    """`named` (relative to the working folder, or absolute) as a path relative to `folder`, with `/` between parts."""
    target, folder = Path(named).expanduser().resolve(), Path(folder).resolve()
    try:
        return Path(os.path.relpath(target, folder)).as_posix()
    except ValueError:  # another drive (Windows): no relative path leads there
        return target.as_posix()


SHIPPED = resources.files("pushplan") / "problems"
"""Problem files that ship with the package (package data), named by `shipped_problems`."""


def shipped_problems() -> list[str]:
    """Names of the problems shipped with pushplan."""
    return sorted(p.name.removesuffix(".toml") for p in SHIPPED.iterdir() if p.name.endswith(".toml"))


def problem_path(path: str | Path) -> Path:
    """`path` itself, or, for a bare name that is no file (`default`), the shipped problem file of that name."""
    path = Path(path)
    shipped = SHIPPED / f"{path}.toml"
    if not path.exists() and path.suffix == "" and len(path.parts) == 1 and shipped.is_file():
        return Path(str(shipped))
    return path


def read_problem_file(path: Path) -> dict[str, Any]:
    """The TOML file's tables as a dict, or one readable error."""
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        names = ", ".join(shipped_problems())
        raise PushplanError(f"problem file not found: {path} (shipped problems, by name: {names})") from None
    except (OSError, UnicodeDecodeError) as err:
        raise PushplanError(f"cannot read problem file {path}: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise PushplanError(f"{path} is not valid TOML: {err}") from None


def file_key(key: str) -> str:
    """A setting's key as a problem file names it: `scene.friction` as it is, obstacle `i`'s (`scene.obstacles[i]`,
    `[[obstacle]]` table `i` from 0) as `obstacle[i]`."""
    return re.sub(r"^scene\.obstacles\[", "obstacle[", key)


def dict_digest(data: dict[str, Any]) -> str:
    """SHA-256 (hex) of a JSON-able dict, independent of key order and spacing."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def write_json_atomic(path: str | Path, data: Any) -> None:
    """Write JSON to a temporary file beside `path`, then rename it into place."""
    write_atomic(path, (json.dumps(data, indent=1, allow_nan=False) + "\n").encode())


def write_atomic(path: str | Path, content: bytes) -> None:
    """Write `content` to a temporary file beside `path`, then rename it into place."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; a plan is an ordinary file
        with os.fdopen(fd, "wb") as f:
            f.write(content)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
