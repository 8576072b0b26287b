"""`pushplan pusht`: Push-T episodes, planned on the planar model and judged by gym-pusht."""

from __future__ import annotations

from pathlib import Path


def pusht(
    episodes: int = 10,
    first_seed: int = 0,
    out: Path = Path("pushplan-out/pusht"),
    robot_address: str | None = None,
) -> int:
    """Push-T episodes judged by gym-pusht: each planned on the planar model and executed closed loop.

    Episode k is gym-pusht's `env.reset(seed=first_seed + k)`; it ends at the env's success (the T covers more
    than 95% of the goal), after 300 env steps, or where the planner finds no push that helps. Writes
    OUT/episodes.jsonl (a row an episode, as each ends) and OUT/summary.md.

    Args:
        episodes: How many episodes.
        first_seed: The env seed of the first.
        out: The folder for episodes.jsonl and summary.md.
        robot_address: Execute through the protocol against `pushplan pusht-sim` (or a robot) at HOST:PORT
            instead of gym-pusht in process.
    """
    from pushplan.execution.protocol import parse_address
    from pushplan.planar import require_pusht

    require_pusht()  # missing: said before anything is made
    if robot_address is not None:
        parse_address(robot_address)
    from pushplan.planar.episodes import run_episodes, summary_table

    rows = run_episodes(episodes, first_seed, out, address=robot_address)
    print(summary_table(rows))
    print(f"wrote {out / 'episodes.jsonl'}")
    return 0 if all(r.success for r in rows) else 1
