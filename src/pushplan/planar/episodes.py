"""Push-T episodes, judged by gym-pusht: planned on the planar model, executed closed loop on the env.

Episode k is `env.reset(seed=first_seed + k)`, run in process or through the protocol against `pushplan
pusht-sim` (`address`); each gives an `EpisodeRow`, written as one JSON line to `episodes.jsonl`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import statistics
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pushplan.errors import PushplanError
from pushplan.planar.model import PlanarParams
from pushplan.planar.planner import execute
from pushplan.planar.pusht import CONTROL_DT, MAX_STEPS, SUCCESS_COVERAGE, PushTTable, planner_for


@dataclass(frozen=True)
class EpisodeRow:
    """One Push-T episode."""

    env_seed: int
    success: bool
    """gym-pusht's `is_success` at the end (coverage above 0.95)."""
    coverage: float
    """The goal's share the T covers at the end."""
    max_coverage: float
    """The most it covered: at any env step in process; after each stroke through the protocol."""
    env_steps: int
    """Env steps taken (10 Hz; at most `MAX_STEPS`)."""
    pushes: int
    replans: int
    plan_s: float
    """Wall time spent planning and replanning [s]."""


def run_episode(
    env_seed: int, *, address: str | None = None, params: PlanarParams | None = None, record: list | None = None
) -> EpisodeRow:
    """Plan and execute one episode, in process or through the protocol at `address`."""
    planner = planner_for(params=params)
    rng = np.random.default_rng(env_seed)
    if address is None:
        table = PushTTable.reset(env_seed, record=record)
        episode = execute(planner, table, rng, reached=lambda pose: table.succeeded)
        return EpisodeRow(
            env_seed,
            table.succeeded,
            table.coverage,
            table.max_coverage,
            table.steps,
            episode.pushes,
            episode.replans,
            episode.plan_s,
        )
    from pushplan.planar.remote import RemoteTable

    # The server's env judges too, but the protocol carries poses: coverage is computed from them, as the env
    # computes it (the same polygons, the same shapely operations), after each stroke.
    with RemoteTable(address, trial=env_seed) as remote:
        served = remote.hello.get("env_seed", env_seed)
        if served != env_seed:
            raise PushplanError(
                f"the table at {address} serves env seed {served} for episode {env_seed}: "
                "start pusht-sim with --first-seed 0 (pushplan pusht sends the env seed it means)"
            )
        episode = execute(planner, remote, rng, reached=lambda pose: planner.coverage(pose) > SUCCESS_COVERAGE)
    coverages = [planner.coverage(np.asarray(p)) for p in episode.poses]
    return EpisodeRow(
        env_seed,
        episode.success,
        episode.coverage,
        max(coverages),
        round(remote.time / CONTROL_DT),
        episode.pushes,
        episode.replans,
        episode.plan_s,
    )


def run_episodes(
    episodes: int, first_seed: int, out: Path, *, address: str | None = None, params: PlanarParams | None = None
) -> list[EpisodeRow]:
    """Run `episodes` episodes from `first_seed`, writing `out/episodes.jsonl` row by row as each ends (a run cut
    short keeps the episodes it finished; nothing is written before the first has) and then `out/summary.md`."""
    if episodes < 1 or first_seed < 0:
        raise PushplanError(f"--episodes must be 1 or more and --first-seed 0 or more, got {episodes}, {first_seed}")
    if out.exists() and not out.is_dir():
        raise PushplanError(f"--out must be a folder, and {out} is a file")
    rows: list[EpisodeRow] = []
    path, summary = out / "episodes.jsonl", out / "summary.md"
    with contextlib.ExitStack() as stack:
        for k in range(episodes):
            row = run_episode(first_seed + k, address=address, params=params)
            if not rows:
                try:
                    out.mkdir(parents=True, exist_ok=True)
                    summary.unlink(missing_ok=True)
                    f = stack.enter_context(path.open("w"))
                except OSError as err:
                    raise PushplanError(f"cannot write {path}: {err.strerror or err}") from None
            rows.append(row)
            f.write(json.dumps(dataclasses.asdict(row)) + "\n")
            f.flush()
            print(
                f"episode {row.env_seed}: {'success' if row.success else 'failure'}, coverage {row.coverage:.3f} "
                f"(max {row.max_coverage:.3f}), {row.env_steps} steps, {row.pushes} pushes, "
                f"{row.plan_s:.1f} s planning",
                flush=True,
            )
    summary.write_text(summary_table(rows) + "\n")
    return rows


def summary_table(rows: list[EpisodeRow]) -> str:
    """The episodes' summary as a markdown table."""
    n = len(rows)
    ok = sum(r.success for r in rows)
    lines = [
        f"| episodes (at most {MAX_STEPS} env steps) | success | mean final coverage | mean max coverage | "
        "median env steps | median pushes | median planning [s] |",
        "|---|---|---|---|---|---|---|",
        f"| {n} | {ok}/{n} ({100 * ok / n:.1f}%) | {statistics.mean(r.coverage for r in rows):.3f} | "
        f"{statistics.mean(r.max_coverage for r in rows):.3f} | {statistics.median(r.env_steps for r in rows):g} | "
        f"{statistics.median(r.pushes for r in rows):g} | "
        f"{statistics.median(r.plan_s for r in rows):.2f} |",
    ]
    return "\n".join(lines)
