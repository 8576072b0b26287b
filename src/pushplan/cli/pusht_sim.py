"""`pushplan pusht-sim`: gym-pusht's Push-T env served over the robot protocol."""

from __future__ import annotations

from pushplan.errors import PushplanError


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
