"""Planar pushing: a footprint on a table, the quasi-static model, planning and executing where nothing lifts."""

from __future__ import annotations

from pushplan.errors import PushplanError

INSTALL_HINT = "Push-T needs gym-pusht: pip install 'pushplan[pusht]'"


def require_pusht() -> None:
    """Import what Push-T needs (gym-pusht, its gymnasium, shapely), or say in one line how to install it."""
    try:
        import gym_pusht  # noqa: F401  (registers the env)
        import gymnasium  # noqa: F401
        import shapely  # noqa: F401
    except ImportError as err:
        raise PushplanError(INSTALL_HINT) from err


def require_shapely() -> None:
    """Import shapely (the planar model's geometry), or say in one line how to install it."""
    try:
        import shapely  # noqa: F401
    except ImportError as err:
        raise PushplanError("the planar model needs shapely: pip install 'pushplan[pusht]'") from err
