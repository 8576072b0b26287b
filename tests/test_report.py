"""benchmarks/report.py without running a benchmark: its commands name real options, and a partial rerun keeps the
page's other sections."""

from __future__ import annotations

import importlib.util
import inspect
import sys
from pathlib import Path

import pytest

from pushplan.cli import COMMANDS, main

ROOT = Path(__file__).resolve().parents[1]


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module  # dataclasses look their module up while the class is made
    spec.loader.exec_module(module)
    return module


report = _module(ROOT / "benchmarks" / "report.py")


@pytest.mark.parametrize("scale", ["smoke", "quick", "full"])
def test_every_command_of_every_section_names_options_its_program_takes(scale, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    names = [s.name for s in report.SECTIONS]
    assert len(names) == len(set(names))
    for section in report.SECTIONS:
        runs = section.runs(scale, tmp_path / section.name)
        assert runs
        for run in runs:
            words = list(run.words)
            flags = [w for w in words if w.startswith("--")]
            if words[0] == "pushplan":
                assert words[1] in COMMANDS
                with pytest.raises(SystemExit):
                    main([words[1], "--help"])
                helped = capsys.readouterr().out
                assert all(f in helped for f in flags), (section.name, words)
            else:
                assert words[0] == "python" and (ROOT / words[1]).is_file()
                params = inspect.signature(_module(ROOT / words[1]).main).parameters
                assert all(f[2:].replace("-", "_") in params for f in flags), (section.name, words)
            for word in words:
                if word.startswith("benchmarks/"):
                    assert (ROOT / word).exists(), word


def test_a_partial_rerun_keeps_the_other_sections_of_the_page(tmp_path):
    page = tmp_path / "results.md"
    page.write_text(
        "# Results\n\n<!-- section: suite -->\n## old suite\n<!-- end: suite -->\n\n"
        "<!-- section: flips -->\n## old flips\n<!-- end: flips -->\n"
    )
    kept = report.kept_sections(page)
    assert set(kept) == {"suite", "flips"}
    assert kept["flips"].startswith("<!-- section: flips -->") and "## old flips" in kept["flips"]
