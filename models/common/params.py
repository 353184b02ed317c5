"""Reading a model's ``params.toml``: every problem is reported with its section and key.

A reader takes each value through :func:`get` (or the typed helpers built on it), which records the
key as known; a final :func:`reject_unknown` then reports every section and key nobody read, so a
misspelt name is an error instead of a silently ignored line.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Iterable
from pathlib import Path

from base.errors import RoughgenError


class ParamError(RoughgenError, ValueError):
    """A missing, unknown or out-of-range parameter, named by its TOML section and key."""


class Table(dict):
    """A parsed ``params.toml`` (section -> key -> value) that remembers which keys were read."""

    def __init__(self, data: dict) -> None:
        super().__init__(data)
        self.read: set[tuple[str, str]] = set()


def read_toml(path: Path) -> Table:
    """The parsed file; a syntax error, or a top-level entry that is not a ``[section]`` table, becomes a
    :class:`ParamError` naming the file and the entry."""
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ParamError(f"{path.name}: {exc}") from None
    for name, value in data.items():
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            raise ParamError(f"{path.name}: [{name}] must be one table ([{name}]), not an array of tables ([[{name}]])")
        if not isinstance(value, dict):
            raise ParamError(f"{path.name}: {name} = {value!r} is outside any [section]")
    return Table(data)


def _suggest(name: str, known: Iterable[str]) -> str:
    """`` (did you mean X?)`` with the known name nearest to ``name``, or nothing when none is close."""
    close = difflib.get_close_matches(name, sorted(known), n=1)
    return f" (did you mean {close[0]}?)" if close else ""


def get(table: dict, section: str, key: str) -> object:
    """``table[section][key]``, recorded as read (see :func:`reject_unknown`)."""
    if isinstance(table, Table):
        table.read.add((section, key))
    try:
        return table[section][key]
    except KeyError:
        raise ParamError(f"params.toml: missing [{section}] {key}") from None


def reject_unknown(table: Table, others: Iterable[str] = ()) -> None:
    """Every section and key of ``table`` that no reader took is an error, one line each.

    ``others`` names sections read by someone else (a simulator's own section): they are left alone.
    """
    others = set(others)
    known: dict[str, set[str]] = {}
    for section, key in table.read:
        known.setdefault(section, set()).add(key)
    lines = []
    for section, values in table.items():
        if section in others:
            continue
        if section not in known:
            lines.append(f"params.toml: unknown section [{section}]{_suggest(section, {*known, *others})}")
            continue
        for key in values:
            if key not in known[section]:
                lines.append(f"params.toml: unknown key [{section}] {key}{_suggest(key, known[section])}")
    if lines:
        raise ParamError("\n".join(lines))


def num(table: dict, section: str, key: str, *, positive: bool = False) -> float:
    v = get(table, section, key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ParamError(f"params.toml: [{section}] {key} must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise ParamError(f"params.toml: [{section}] {key} must be > 0, got {v!r}")
    return float(v)


def fraction(table: dict, section: str, key: str) -> float:
    """A number in (0, 1] (a filter gain, a per-step factor)."""
    v = num(table, section, key, positive=True)
    if v > 1.0:
        raise ParamError(f"params.toml: [{section}] {key} must be in (0, 1], got {v!r}")
    return v


def open_fraction(table: dict, section: str, key: str) -> float:
    """A number in (0, 1) (a geometric decay per step)."""
    v = num(table, section, key, positive=True)
    if v >= 1.0:
        raise ParamError(f"params.toml: [{section}] {key} must be in (0, 1), got {v!r}")
    return v


def integer(table: dict, section: str, key: str, lo: int, hi: int) -> int:
    v = get(table, section, key)
    if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
        raise ParamError(f"params.toml: [{section}] {key} must be an integer in {lo}..{hi}, got {v!r}")
    return v


def vec(table: dict, section: str, key: str, n: int) -> tuple[float, ...]:
    v = get(table, section, key)
    if (
        not isinstance(v, list)
        or len(v) != n
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    ):
        raise ParamError(f"params.toml: [{section}] {key} must be a list of {n} finite numbers, got {v!r}")
    return tuple(float(x) for x in v)
