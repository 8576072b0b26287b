import json
import sys

import pytest

from pushplan import PushplanError
from pushplan.render.plots import make_plots, success_table
from pushplan.studies.experiments import ExperimentConfig, load_results, run_experiment, trial_problem

pytestmark = pytest.mark.sim

TINY = ExperimentConfig(pushes=(4,), trials=2, time_limit=2.0, preset="random", seed=5)


def test_experiment_writes_a_line_per_trial_and_resumes(tmp_path):
    ran = []
    rows = run_experiment(TINY, tmp_path, workers=2, progress=lambda done, total: ran.append((done, total)))
    assert sorted(rows) == ["N04-t000", "N04-t001"]
    assert ran[-1] == (2, 2)
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert len(lines) == 2
    row = json.loads(lines[0])
    assert {"key", "success", "wall_time_s", "path", "plan_pushes", "seed"} <= set(row)
    assert {"rho", "rotation_error_deg", "translation_error_m", "time_s"} <= set(row["path"][0])
    saved = json.loads((tmp_path / "plans" / f"{row['key']}.json").read_text())
    assert saved["stats"]["planner"] == "two-level-paper"  # the experiment runs the paper's planner, and says so

    # Drop the last line and leave half of it, as a kill mid-write would: only that trial runs again.
    (tmp_path / "results.jsonl").write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])
    again = []
    rows2 = run_experiment(TINY, tmp_path, workers=2, progress=lambda done, total: again.append((done, total)))
    assert again[-1] == (1, 1)
    assert sorted(rows2) == sorted(rows)
    assert len(load_results(tmp_path / "results.jsonl")) == 2
    assert all(json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines())

    # Nothing left to do: nothing runs.
    third = []
    run_experiment(TINY, tmp_path, workers=2, progress=lambda done, total: third.append((done, total)))
    assert third == [(0, 0)]


def test_other_settings_are_refused_in_the_same_folder(tmp_path):
    run_experiment(ExperimentConfig(pushes=(4,), trials=1, time_limit=1.0, seed=5), tmp_path, workers=1)
    with pytest.raises(PushplanError, match="other settings"):
        run_experiment(ExperimentConfig(pushes=(4,), trials=1, time_limit=2.0, seed=5), tmp_path, workers=1)


def test_trials_share_start_and_goal_across_n_and_differ_across_trials():
    cfg = ExperimentConfig(preset="random", seed=1)
    a4, a8, b4 = trial_problem(cfg, 4, 0), trial_problem(cfg, 8, 0), trial_problem(cfg, 4, 1)
    assert (a4.start, a4.goal) == (a8.start, a8.goal)
    assert a4.seed != a8.seed and a4.start != b4.start
    paper = trial_problem(ExperimentConfig(), 8, 3)
    assert (paper.start.face, paper.goal.face) == ("a", "b")


def test_plots_and_report_from_a_small_results_file(tmp_path):
    rows = []
    for n, trial, times in ((4, 0, [0.0, 1.0, 2.5]), (4, 1, [0.0, 2.0]), (8, 0, [0.0, 0.5, 0.9, 1.4])):
        path = [
            {
                "node": k,
                "rho": 0.3 / (k + 1),
                "rotation_error_deg": 90 / (k + 1),
                "translation_error_m": 0.28 / (k + 1),
                "rotation_error": 0.5 / (k + 1),
                "time_s": t,
            }
            for k, t in enumerate(times)
        ]
        rows.append(
            {
                "key": f"N{n:02d}-t{trial:03d}",
                "pushes": n,
                "trial": trial,
                "success": trial == 0,
                "wall_time_s": times[-1],
                "plan_pushes": 3 * len(times),
                "nodes": 10,
                "path": path,
            }
        )
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    report = make_plots(tmp_path)
    for name in ("fig1_cost", "fig2_rotation", "fig3_translation", "fig4_time"):
        for suffix in ("png", "pdf"):
            assert (tmp_path / "figures" / f"{name}.{suffix}").stat().st_size > 1000
    table = {t["N"]: t for t in success_table(rows)}
    assert table[4]["solved"] == 1 and table[4]["success_rate"] == 0.5 and table[8]["success_rate"] == 1.0
    text = report.read_text()
    assert "| 4 | 2 | 1 | 50% |" in text and "figures/fig1_cost.png" in text


def test_plots_of_an_empty_folder_is_an_error(tmp_path):
    with pytest.raises(PushplanError, match="no trial results"):
        make_plots(tmp_path)


def test_the_ray_executor_without_ray_installed_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    from pushplan.cli import main

    monkeypatch.setitem(sys.modules, "ray", None)  # as if it were not installed: `import ray` raises ImportError
    args = ["experiment", "--out", str(tmp_path / "x"), "--trials", "1", "--pushes", "4", "--executor", "ray"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "pip install 'pushplan[ray]'" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x" / "results.jsonl").exists()
