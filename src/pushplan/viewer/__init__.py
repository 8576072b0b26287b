"""Look around a plan in the browser: an interactive 3D page served with viser (the optional extra `pushplan[view]`).

`scene.py` turns the MuJoCo model into scene nodes and records a plan's replay as body
poses; `page.py` lays out the page (timeline, push lines, tree, live planning). The page
has its own World and MjData, apart from any planner's.
"""

from __future__ import annotations

import socket
import sys
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

from pushplan.errors import PushplanError

if TYPE_CHECKING:
    from pushplan.config.problem import Problem
    from pushplan.planning.base import Progress
    from pushplan.result.plan import Plan

INSTALL_HINT = "the viewer needs viser: pip install 'pushplan[view]'"


def require_viser() -> None:
    """Raise PushplanError saying how to install viser when it is missing."""
    try:
        import viser  # noqa: F401
    except ImportError:
        raise PushplanError(INSTALL_HINT) from None


def view_plan(plan: Plan, host: str = "127.0.0.1", port: int = 8080) -> None:
    """Serve `plan` at http://HOST:PORT (printed when ready) until Ctrl-C."""
    require_viser()
    from pushplan.viewer.page import PlanPage, url
    from pushplan.viewer.scene import record

    _check_address(host, port)
    world, recording = record(plan)
    server = _started(host, port)
    page = PlanPage(server, plan, world, recording)
    _serve_until_interrupted(server, page, f"viewing the plan at {url(server)} (Ctrl-C to stop)")


class LiveView:
    """A page showing the planner's tree as it grows: pass `progress` to the planner, then `serve(plan)`."""

    def __init__(self, problem: Problem, host: str = "127.0.0.1", port: int = 8080) -> None:
        """Start serving at http://HOST:PORT (printed on stderr)."""
        require_viser()
        from pushplan.viewer.page import LivePage, url

        self.server = _started(host, port)
        self.page = LivePage(self.server, problem)
        self.progress: Callable[[Progress], None] = self.page.progress
        """The planner's progress callback."""
        print(f"watching the planner at {url(self.server)}", file=sys.stderr, flush=True)

    def serve(self, plan: Plan) -> None:
        """Show the finished `plan` on the same page until Ctrl-C."""
        from pushplan.viewer.page import url

        page = self.page.finish(plan)
        _serve_until_interrupted(self.server, page, f"viewing the plan at {url(self.server)} (Ctrl-C to stop)")


def _check_address(host: str, port: int) -> None:
    """Refuse a port out of range, or a host this machine cannot serve on (viser would try port after port)."""
    if not (isinstance(port, int) and 0 <= port <= 65535):
        raise PushplanError(f"--port must be between 0 (any free port) and 65535, got {port}")
    try:
        family, kind, _, _, address = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)[0]
        with socket.socket(family, kind) as probe:
            probe.bind(address)
    except OSError as err:
        raise PushplanError(f"cannot serve on --host {host}: {err.strerror or err}") from None


def _started(host: str, port: int):
    from pushplan.viewer.page import start_server

    _check_address(host, port)
    try:
        return start_server(host, port)
    except OSError as err:
        raise PushplanError(f"cannot serve on {host}:{port}: {err.strerror or err}") from None


def _serve_until_interrupted(server, page, message: str) -> None:
    from pushplan.viewer.page import stop_server

    try:
        print(message, flush=True)
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        page.close()
        stop_server(server)
