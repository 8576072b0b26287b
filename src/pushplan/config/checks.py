"""Checks shared by the config tables: numbers in range, known keys (with "did you mean"), tables built from
TOML or JSON dicts."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from pushplan.errors import InvalidSetting, PushplanError, did_you_mean, short


def _number(value: Any) -> bool:
    """Is `value` a finite number (not a boolean)?"""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _positive(name: str, value: Any, upper: float, allow_zero: bool = False) -> None:
    ok = _number(value)
    if not ok or value < 0 or (value == 0 and not allow_zero) or value > upper:
        within = f"from 0 to {upper:g}" if allow_zero else f"above 0 and at most {upper:g}"
        raise InvalidSetting(name, f"must be a number {within}, got {value!r}")


def _check_keys(data: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(data) - allowed, key=str)
    if unknown:
        key = str(unknown[0])
        guess = did_you_mean(key, allowed)
        raise PushplanError(
            f"{where}: unknown key {key!r}{guess or '; allowed: ' + ', '.join(sorted(allowed))}"
            + (f" ({len(unknown) - 1} more unknown: {', '.join(map(repr, unknown[1:]))})" if len(unknown) > 1 else "")
        )


def _build(kind: type, data: Any, where: str) -> Any:
    if not isinstance(data, dict):
        raise PushplanError(f"{where}: expected a table of settings, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(kind)}
    _check_keys(data, set(fields), where)
    kwargs = {}
    for key, value in data.items():
        if isinstance(value, dict):  # no setting is a table of its own
            raise PushplanError(f"{where}: {key} must be a value, not a table, got {short(value)}")
        kwargs[key] = _frozen(value)
    missing = [f.name for f in fields.values() if f.default is dataclasses.MISSING and f.name not in kwargs]
    if missing:
        raise PushplanError(f"{where}: missing key {missing[0]!r}")
    return kind(**kwargs)


def _frozen(value: Any) -> Any:
    """A TOML or JSON value as a setting holds it: lists (nested too) as tuples, so that a config stays hashable."""
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, dict):
        return {k: _frozen(v) for k, v in value.items()}
    return value


def _drop_none(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _drop_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, tuple):
        return list(value)
    return value
