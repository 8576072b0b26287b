"""The robot's side in another program: JSON lines over a local TCP socket.

pushplan is the client (`RemoteRobot`, a `RobotIO`); the robot's side (a ROS node, a
motion-capture bridge, `pushplan robot-sim`) is the server (`serve`). Each request is
one JSON object on one line, answered by one line: `{"ok": true, ...}`, or
`{"ok": false, "error": "..."}`. One connection is one execution:

    -> {"op": "hello", "version": 1, "trial": 0}
    <- {"ok": true, "version": 1, ...}            (robot-sim adds "robot", "trial", "factors")
    -> {"op": "observe"}
    <- {"ok": true, "pose": [x, y, z, qw, qx, qy, qz], "time": t, "configuration": [...],   (an arm's joints)
        "obstacle_poses": [[x, y, z, qw, qx, qy, qz], ...]}  (optional: the movable obstacles, in the problem's order)
    -> {"op": "perform", "push": {"start": [3], "end": [3], "speed": v, "periods": n, "dt": dt,
        "joints": {...}}, "duration_s": n * dt}                  (joints: an arm's trajectories, as plan.json has them)
    <- {"ok": true}                               (once the robot is back and the object at rest)
    -> {"op": "bye"}
    <- {"ok": true}

`obstacle_poses` is optional, within version 1: a side that leaves it out (one that knows no obstacles, or a
camera that sees only the object) works all the same, the obstacles then assumed where the
plan predicted them; one that sends it must send every movable obstacle's pose, and a client
that does not know the key ignores it. `robot-sim` sends it when its scene has movable obstacles.

Why a TCP socket rather than stdin/stdout: the robot's side is a long-running program
of its own, started apart from pushplan and often on the robot's computer; a socket
lets either start first, keeps the robot's log output out of the messages, and shows
a silent robot (a timeout) and a dead one (end of stream) as what they are.
"""

from __future__ import annotations

import contextlib
import json
import socket
import threading
from collections.abc import Callable, Iterator
from typing import Any

from pushplan.actions.pushes import Push
from pushplan.errors import PushplanError
from pushplan.execution.robot_io import (
    Observation,
    RobotFailure,
    RobotIO,
    observation_dict,
    observation_of,
    push_dict,
    push_of,
)
from pushplan.robots.base import Robot

VERSION = 1
"""The protocol's version; a hello of another version is refused."""


def parse_address(address: str) -> tuple[str, int]:
    """`HOST:PORT` as (host, port); PushplanError naming it if it is not one."""
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise PushplanError(f"--robot-address must be HOST:PORT with a port from 1 to 65535, got {address!r}")
    return host, int(port)


class RemoteRobot:
    """A `RobotIO` whose robot is a server speaking the protocol at `address` (`HOST:PORT`); `kind`: the scene's robot.

    `timeout` [s]: the most it waits for an answer (to a push: beyond the push's duration).
    Every failure of the link (none, a timeout, a closed connection, an error answered)
    is a `RobotFailure` saying which.
    """

    def __init__(self, address: str, kind: Robot, *, timeout: float, trial: int = 0) -> None:
        self.address = address
        self.kind = kind
        self.timeout = timeout
        try:
            self.sock = socket.create_connection(parse_address(address), timeout=timeout)
        except OSError as err:
            raise RobotFailure(f"cannot reach the robot at {address}: {err.strerror or err}") from None
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.reader = self.sock.makefile("r", encoding="utf-8")
        self.hello = self.request({"op": "hello", "version": VERSION, "trial": trial}, timeout)

    def request(self, message: dict[str, Any], wait: float) -> dict[str, Any]:
        """Send `message`, wait up to `wait` [s] for its answer; the answer, if ok."""
        op = message["op"]
        self.sock.settimeout(wait)
        try:
            self.sock.sendall((json.dumps(message) + "\n").encode())
            line = self.reader.readline()
        except TimeoutError:
            raise RobotFailure(f"no answer from the robot to {op!r} within {wait:g} s") from None
        except OSError as err:
            raise RobotFailure(f"the link to the robot broke during {op!r}: {err.strerror or err}") from None
        if not line:
            raise RobotFailure(f"the robot closed the connection during {op!r}")
        try:
            answer = json.loads(line)
        except ValueError:
            raise RobotFailure(f"the robot's answer to {op!r} is not JSON: {line[:80]!r}") from None
        if not isinstance(answer, dict) or answer.get("ok") is not True:
            error = answer.get("error", answer) if isinstance(answer, dict) else answer
            raise RobotFailure(f"the robot failed {op!r}: {error}")
        return answer

    def observe(self) -> Observation:
        return observation_of(self.request({"op": "observe"}, self.timeout))

    def perform(self, push: Push, *, periods: int, dt: float) -> None:
        message = {"op": "perform", "push": push_dict(self.kind, push, periods, dt), "duration_s": periods * dt}
        self.request(message, self.timeout + periods * dt)

    def close(self) -> None:
        """Say bye (if the robot still listens) and close the connection."""
        try:
            self.request({"op": "bye"}, self.timeout)
        except RobotFailure:
            pass
        finally:
            self.reader.close()
            self.sock.close()


Session = Callable[[dict[str, Any]], tuple[RobotIO, Robot, dict[str, Any]]]
"""What a server makes of a hello: the robot for this connection, the scene's robot (it reads pushes' motions), and
what to add to the answer."""


def serve(
    session: Session,
    *,
    host: str = "127.0.0.1",
    port: int = 0,
    connections: int | None = None,
    ready: Callable[[int], None] = lambda port: None,
) -> None:
    """Serve the protocol on `host`:`port` (0: any free one), a connection at a time, `connections` (None: no end).

    `ready` hears the port once it listens. A robot that raises answers `ok: false`
    with its message; the connection stays open.
    """
    with socket.create_server((host, port)) as server:
        ready(server.getsockname()[1])
        served = 0
        while connections is None or served < connections:
            conn, _ = server.accept()
            with conn, conn.makefile("r", encoding="utf-8") as reader:
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                with contextlib.suppress(OSError):  # the client has gone (it stopped, or timed out): serve the next
                    _converse(conn, reader, session)
            served += 1


def _converse(conn: socket.socket, reader: Any, session: Session) -> None:
    robot: RobotIO | None = None
    kind: Robot | None = None
    for line in reader:
        answer: dict[str, Any] = {"ok": True}
        try:
            message = json.loads(line)
            op = message.get("op") if isinstance(message, dict) else None
            if op == "hello":
                if message.get("version") != VERSION:
                    raise PushplanError(f"this robot speaks version {VERSION}, not {message.get('version')!r}")
                robot, kind, info = session(message)
                answer.update(version=VERSION, **info)
            elif op not in ("observe", "perform", "bye"):
                raise PushplanError(f"unknown op {op!r} (hello, observe, perform, bye)")
            elif op == "bye":
                conn.sendall(b'{"ok": true}\n')
                return
            elif robot is None or kind is None:
                raise PushplanError("say hello first")
            elif op == "observe":
                answer.update(observation_dict(observation_of(robot.observe())))
            else:
                push, periods, dt = push_of(kind, message["push"])
                robot.perform(push, periods=periods, dt=dt)
        except Exception as err:  # the robot's own failure, told to the client: the server goes on
            answer = {"ok": False, "error": str(err) or type(err).__name__}
        conn.sendall((json.dumps(answer) + "\n").encode())


def serve_command(session: Session, *, name: str, host: str, port: int, connections: int, quiet: bool = False) -> None:
    """`serve` as a command runs it: the port and count checked, a line when it listens, a failure to listen
    in one line (PushplanError)."""
    if not 0 <= port < 65536 or connections < 0:
        raise PushplanError(f"--port must be from 0 to 65535 and --connections 0 or more, got {port} and {connections}")

    def ready(bound: int) -> None:
        if not quiet:
            print(f"{name}: serving on {host}:{bound}", flush=True)

    try:
        serve(session, host=host, port=port, connections=connections or None, ready=ready)
    except OSError as err:
        raise PushplanError(f"cannot serve on {host}:{port}: {err.strerror or err}") from None


@contextlib.contextmanager
def serving(session: Session, connections: int) -> Iterator[str]:
    """`serve` in a thread on a free port of 127.0.0.1, for `connections` connections; its address while open."""
    ports: list[int] = []
    listening = threading.Event()

    def ready(port: int) -> None:
        ports.append(port)
        listening.set()

    kwargs = {"port": 0, "connections": connections, "ready": ready}
    thread = threading.Thread(target=serve, args=(session,), kwargs=kwargs, daemon=True)
    thread.start()
    if not listening.wait(30):
        raise PushplanError("the robot server did not start listening within 30 s")
    yield f"127.0.0.1:{ports[0]}"
    thread.join(5)
