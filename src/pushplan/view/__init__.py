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
    from pushplan.plan import Plan
    from pushplan.problem import Problem
    from pushplan.rrt import Progress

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
    from pushplan.view.page import PlanPage, url
    from pushplan.view.scene import record

    _check_address(host, port)
    world, recording = record(plan)
    server = _started(host, port)
    page = PlanPage(server, plan, world, recording)
    _serve_until_interrupted(server, page, f"viewing the plan at {url(server)} (Ctrl-C to stop)")


def plan_viewed(
    problem: Problem, work: Callable[[Callable[[Progress], None]], Plan], host: str = "127.0.0.1", port: int = 8080
) -> tuple[Plan, Callable[[], None]]:
    """Run `work(progress)` (a planner told `progress` after every iteration) with its tree shown live on a page.

    Returns the plan and a function that serves it on the same page until Ctrl-C.
    """
    require_viser()
    from pushplan.view.page import LivePage, url

    server = _started(host, port)
    live = LivePage(server, problem)
    print(f"watching the planner at {url(server)}", file=sys.stderr, flush=True)
    result = work(live.progress)

    def serve() -> None:
        page = live.finish(result)
        _serve_until_interrupted(server, page, f"viewing the plan at {url(server)} (Ctrl-C to stop)")

    return result, serve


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
    from pushplan.view.page import start_server

    _check_address(host, port)
    try:
        return start_server(host, port)
    except OSError as err:
        raise PushplanError(f"cannot serve on {host}:{port}: {err.strerror or err}") from None


def _serve_until_interrupted(server, page, message: str) -> None:
    from pushplan.view.page import stop_server

    try:
        print(message, flush=True)
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        page.close()
        stop_server(server)
