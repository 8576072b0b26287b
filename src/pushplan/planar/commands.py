"""The Push-T commands: `pushplan pusht` runs episodes, `pushplan pusht-sim` serves gym-pusht over the protocol.

Light at import (the CLI lists them): gym-pusht, shapely and the model load when a command runs.
"""

from __future__ import annotations

from pathlib import Path

from pushplan.errors import PushplanError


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


def pusht_sim(port: int = 8766, host: str = "127.0.0.1", first_seed: int = 0, connections: int = 0) -> int:
    """Serve gym-pusht's Push-T env over pushplan's robot protocol, for `pusht --robot-address`.

    Each connection is one episode: the env reset with seed FIRST_SEED + T, T the client's hello's trial (which
    `pushplan pusht` sets to the env seed it means: leave FIRST_SEED at 0 for it). The disc's centre is the
    observation's configuration; a push's `travel` is the way round the T to its line.

    Args:
        port: The TCP port to listen on (0: any free one; the line printed says which).
        host: The address to listen on.
        first_seed: Added to each hello's trial to make the env seed.
        connections: Serve this many connections (episodes), then stop; 0: until interrupted.
    """
    from pushplan.planar import require_pusht

    require_pusht()
    from pushplan.execution.protocol import serve_command
    from pushplan.planar.remote import pusht_session

    if first_seed < 0:
        raise PushplanError(f"--first-seed must be 0 or more, got {first_seed}")
    session = pusht_session(first_seed, say=lambda line: print(line, flush=True))
    serve_command(session, name="pusht-sim", host=host, port=port, connections=connections)
    return 0
