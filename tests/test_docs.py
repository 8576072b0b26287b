"""The documentation's generated parts: the problem-key reference lists exactly the keys a problem file takes."""

from __future__ import annotations

import importlib.util
import re
import shlex
from pathlib import Path

import pytest

from pushplan import PushplanError
from pushplan.cli import COMMANDS, main
from pushplan.config.problem import Problem

ROOT = Path(__file__).resolve().parents[1]


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


REFUSED = {
    "[scene]": {"obstacles": ({"scene": {"obstacles": []}}, r"write obstacles as \[\[obstacle\]\] tables")},
    "[start]": {"symmetry": ({"start": {"x": 0.0, "y": -0.14, "symmetry": "none"}}, r"start\.symmetry is the goal's")},
}
"""Fields of the config dataclasses that a problem file may not set, with the file that tries and the refusal."""


def accepted_keys(table: str) -> set[str]:
    """The keys `Problem.from_file_dict` accepts in `table` ('' for the top level), read from its own refusal of
    an unknown key ('...: unknown key 'zzz'; allowed: a, b, ...')."""
    probe = {"zzz_unknown": 1}
    data = {
        "": probe,
        "[[obstacle]]": {"obstacle": [{"x": 0.0, "y": 0.2, **probe}]},
    }.get(table, {table.strip("[]"): probe})
    with pytest.raises(PushplanError, match="unknown key 'zzz_unknown'") as err:
        Problem.from_file_dict(data, "probe.toml")
    allowed = set(str(err.value).split("allowed: ")[1].split(", "))
    for key, (refused, message) in REFUSED.get(table, {}).items():  # named as allowed, then refused with a reason
        with pytest.raises(PushplanError, match=message):
            Problem.from_file_dict(refused, "probe.toml")
        allowed.discard(key)
    return allowed


def documented_keys(markdown: str) -> dict[str, set[str]]:
    """The keys the reference's tables list, by the table their heading names."""
    keys: dict[str, set[str]] = {}
    table = None
    for line in markdown.splitlines():
        if heading := re.match(r"### (?:`(.+)`|The top level)$", line):
            table = heading.group(1) or ""
            keys[table] = set()
        elif row := re.match(r"\| `(\w+)` \|", line):
            keys[table].add(row.group(1))
    return keys


def test_the_problem_key_reference_lists_every_key_a_problem_file_takes_and_no_other():
    documented = documented_keys(_hooks().problem_keys_markdown())
    tables = {"[scene]", "[start]", "[goal]", "[planner]", "[[obstacle]]", "[model]"}
    assert set(documented) == {"", *tables}
    top = accepted_keys("")
    assert {t.strip("[]") for t in tables} <= top  # every table is a key of the top level
    assert documented[""] == top - {t.strip("[]") for t in tables}
    for table in tables:
        assert documented[table] == accepted_keys(table), table


def test_every_documented_key_has_a_meaning():
    for line in _hooks().problem_keys_markdown().splitlines():
        if line.startswith("| `"):
            assert line.rstrip("| ").split("|")[-1].strip(), line


def test_the_problem_files_page_asks_for_the_generated_reference():
    hooks = _hooks()
    page = (ROOT / "docs" / "problems.md").read_text()
    assert hooks.MARKER.format("problem-keys") in page
    assert "### `[planner]`" in hooks.on_page_markdown(page)


def documented_commands() -> list[tuple[str, list[str]]]:
    """Every `pushplan ...` command in the README's and the getting-started page's bash blocks, as words."""
    found = []
    for page in (ROOT / "README.md", ROOT / "docs" / "getting-started.md"):
        for block in re.findall(r"```bash\n(.*?)```", page.read_text(), flags=re.S):
            for line in block.splitlines():
                command = line.split("#")[0].split("&&")[-1].strip().rstrip("&").strip()
                if command.startswith("pushplan"):
                    found.append((page.name, shlex.split(command)))
    return found


def test_the_readme_and_getting_started_name_only_commands_flags_and_files_that_exist(capsys, monkeypatch):
    """Cheap half of running them as written: the command exists, each flag is in its --help, each file is there."""
    monkeypatch.setenv("COLUMNS", "200")  # one flag a line in --help, none cut
    commands = documented_commands()
    assert len(commands) >= 10
    helps: dict[str, str] = {}
    for page, words in commands:
        name = words[1] if len(words) > 1 and not words[1].startswith("-") else ""
        assert name == "" or name in COMMANDS, (page, words)
        if name not in helps:
            with pytest.raises(SystemExit):
                main([name, "--help"] if name else ["--help"])
            helps[name] = capsys.readouterr().out
        for word in words[2:]:
            if word.startswith("--"):
                assert word.split("=")[0] in helps[name], (page, words, word)
            elif word.endswith((".toml", ".xml")) and not word.startswith("runs/"):
                assert (ROOT / word).is_file(), (page, word)


@pytest.mark.sim
def test_the_mjcf_example_loads_and_without_its_radian_line_is_refused_as_the_robots_page_says(tmp_path):
    problem = Problem.load(ROOT / "examples" / "mjcf_arm.toml")
    assert problem.scene.robot == "mjcf" and Path(problem.scene.robot_file).is_file()
    (tmp_path / "arms").mkdir()
    arm = (ROOT / "examples" / "arms" / "three_link.xml").read_text()
    assert '<compiler angle="radian"/>' in arm
    (tmp_path / "arms" / "three_link.xml").write_text(arm.replace('<compiler angle="radian"/>', ""))
    (tmp_path / "mjcf_arm.toml").write_text((ROOT / "examples" / "mjcf_arm.toml").read_text())
    with pytest.raises(PushplanError, match=r"scene\.home .* is outside the joint ranges \[\[-0\.052"):
        Problem.load(tmp_path / "mjcf_arm.toml")
    assert "outside the joint ranges" in (ROOT / "docs" / "robots.md").read_text()


@pytest.mark.slow
@pytest.mark.sim
def test_the_mjcf_example_plans_and_replays():
    """The robots page's example, as `pushplan plan --problem examples/mjcf_arm.toml` plans it (about 2 minutes)."""
    from pushplan import plan, replay

    result = plan(Problem.load(ROOT / "examples" / "mjcf_arm.toml"), workers=1)
    assert result.success and replay(result).agrees
