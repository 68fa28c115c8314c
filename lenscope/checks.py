"""Checks of user-given values: each raises :class:`lenscope.errors.UserError` with one line that
names the field (and, given ``origin``, the file or source it came from).

Two message forms, one per kind of check:

- ``"{origin}: {field}: expected ..., got {value!r}"`` for a value outside its range or vocabulary
  (``check_pair``, ``check_number``, ``check_integer``, ``check_probability``, ``check_choice``);
- ``"{origin}: {field} = {value!r}: must be ..."`` for a value of the wrong kind (``check_type``) or
  any other broken rule (``field_error``).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from lenscope.errors import UserError


def _where(origin: str | None, field: str) -> str:
    return f"{origin}: {field}" if origin else field


def field_error(field: str, value: Any, why: str, *, origin: str | None = None) -> UserError:
    """The UserError ``"{origin}: {field} = {value!r}: {why}"`` (returned, for ``raise``)."""
    return UserError(f"{_where(origin, field)} = {value!r}: {why}")


def is_number(value: Any) -> bool:
    """True for an int or float that is not a bool."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def is_integer(value: Any) -> bool:
    """True for an int that is not a bool."""
    return isinstance(value, int) and not isinstance(value, bool)


#: the words naming each JSON/TOML kind of value in messages
KIND_WORDS = {int: "an integer", float: "a number", str: "a string", bool: "true or false", list: "a list",
              tuple: "a list", dict: "a table"}


def has_kind(value: Any, kind: type) -> bool:
    """Whether ``value`` is of the JSON/TOML kind ``kind`` (int, float, str, bool, list, tuple, dict):
    a bool is neither an int nor a number, an int is a number, a list or tuple is a list."""
    if kind is float:
        return is_number(value)
    if kind is int:
        return is_integer(value)
    if kind in (list, tuple):
        return isinstance(value, (list, tuple))
    return isinstance(value, kind)


def check_type(field: str, value: Any, kind: type, *, origin: str | None = None) -> None:
    """``value`` is of the kind ``kind`` (see :func:`has_kind`), else ``field = value: must be ...``."""
    if not has_kind(value, kind):
        raise field_error(field, value, f"must be {KIND_WORDS.get(kind, kind.__name__)}", origin=origin)


def check_choice(field: str, value: Any, choices: Iterable[str], *, origin: str | None = None) -> None:
    """``value`` is one of ``choices``, else ``field: unknown value, expected one of a, b, c``."""
    choices = tuple(choices)
    if value not in choices:
        raise UserError(f"{_where(origin, field)}: unknown {value!r}, expected one of {', '.join(choices)}")


def check_pair(field: str, value: Any, lo: float, hi: float, *, integer: bool = False,
               origin: str | None = None) -> None:
    """``value`` is a ``[min, max]`` pair of numbers (integers) with ``lo <= min <= max <= hi``."""
    try:
        a, b = value
    except (TypeError, ValueError):
        raise UserError(f"{_where(origin, field)}: expected a [min, max] pair, got {value!r}") from None
    ok = is_integer if integer else is_number
    if not ok(a) or not ok(b):
        raise UserError(f"{_where(origin, field)}: expected {'integers' if integer else 'numbers'}, got {value!r}")
    if not lo <= a <= b <= hi:
        raise UserError(f"{_where(origin, field)}: expected {lo} <= min <= max <= {hi}, got [{a}, {b}]")


def check_probability(field: str, value: Any, *, what: str = "a probability", origin: str | None = None) -> None:
    """``value`` is a number in [0, 1], else ``field: expected a probability in [0, 1], got ...``."""
    if not is_number(value) or not 0.0 <= value <= 1.0:
        raise UserError(f"{_where(origin, field)}: expected {what} in [0, 1], got {value!r}")


def check_number(field: str, value: Any, lo: float, hi: float, *, what: str, lo_open: bool = False,
                 hi_open: bool = False, origin: str | None = None) -> None:
    """``value`` is a number in ``[lo, hi]`` (an end open when ``lo_open``/``hi_open``), else
    ``field: expected {what}, got ...``."""
    ok = is_number(value) and (lo < value if lo_open else lo <= value) and (value < hi if hi_open else value <= hi)
    if not ok:
        raise UserError(f"{_where(origin, field)}: expected {what}, got {value!r}")


def check_integer(field: str, value: Any, lo: int, hi: int | None = None, *, what: str | None = None,
                  origin: str | None = None) -> None:
    """``value`` is an integer in ``[lo, hi]`` (no upper end for None), else ``field: expected ...``."""
    if not is_integer(value) or value < lo or (hi is not None and value > hi):
        if what is None:
            what = f"an integer in {lo}-{hi}" if hi is not None else f"an integer >= {lo}"
        raise UserError(f"{_where(origin, field)}: expected {what}, got {value!r}")
