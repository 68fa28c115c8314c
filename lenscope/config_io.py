"""One loader for the configuration dataclasses: a file (TOML, YAML or JSON) -> a table -> a
dataclass tree, with one error style for unknown keys and values of the wrong kind.

``read_table(path)`` reads a file's top-level table; ``load_dataclass(kind, table, origin=...)``
builds ``kind`` from it: every key must name a field (``"{origin}: unknown field 'a.b' (known: ...)"``),
every value must have the kind of the field's annotation (``"{origin}: a.b = 'x': must be an
integer"``), lists become tuples where the field is a tuple, tables become nested dataclasses. Numbers
keep their type (an int given for a float field stays an int), so a config's JSON form is what the
file said. The dataclass's own ``__post_init__`` checks the values (``lenscope.checks``).
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, Callable, TypeVar

from lenscope.checks import check_type, field_error
from lenscope.errors import UserError

T = TypeVar("T")

#: file suffixes and the format each is parsed as
FORMATS = {".toml": "TOML", ".yaml": "YAML", ".yml": "YAML", ".json": "JSON"}


def read_table(path: str | Path, *, toml_only: bool = False) -> dict[str, Any]:
    """The top-level table of a ``.toml``, ``.yaml``/``.yml`` or ``.json`` file (with ``toml_only``:
    the file read as TOML whatever its suffix). UserError naming the file when it is missing, a
    folder, not UTF-8 text, not parseable or not a table."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{path}: is a folder, not a config file")
    if not path.is_file():
        raise UserError(f"{path}: config file not found")
    fmt = "TOML" if toml_only else FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise UserError(f"{path}: unknown config format {path.suffix.lower()!r} (expected .toml, .yaml or .json)")
    try:
        text = path.read_text("utf-8")
    except UnicodeDecodeError:
        raise UserError(f"{path}: not UTF-8 text") from None
    try:
        if fmt == "TOML":
            data = tomllib.loads(text)
        elif fmt == "YAML":
            import yaml

            data = yaml.safe_load(text)
            data = {} if data is None else data
        else:
            data = json.loads(text)
    except Exception as exc:  # the parse errors of any of the three formats
        raise UserError(f"{path}: invalid {fmt}: {str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise UserError(f"{path}: expected a table of settings, got {type(data).__name__}")
    return data


def load_dataclass(kind: type[T], table: Any, *, origin: str, prefix: str = "",
                   convert: dict[str, Callable[[Any, str, str], Any]] | None = None,
                   hints: dict[str, str] | None = None) -> T:
    """Build the dataclass ``kind`` from ``table`` (see the module docstring).

    Args:
        kind: the dataclass.
        table: the values by field name (a dict, as read from a file).
        origin: the file or source named first in every error.
        prefix: the dotted path of ``table`` in its file (``"data."``), named in errors.
        convert: field name -> ``fn(value, origin, field_path)`` that builds the field's value
            itself (tables merged with defaults, ...); its result skips the kind check.
        hints: ``"a.b"`` -> a hint appended to the unknown-field error of that key (renamed fields).
    """
    where = prefix.rstrip(".")
    if not isinstance(table, dict):
        raise field_error(where or "config", table, "must be a table", origin=origin)
    fields = {f.name: f for f in dataclasses.fields(kind) if f.init}
    types_ = _hints(kind)
    values: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}{key}"
        if key not in fields:
            hint = (hints or {}).get(path)
            raise UserError(f"{origin}: unknown field {path!r} (known: {', '.join(sorted(fields))})"
                            + (f"; use {hint}" if hint else ""))
        if convert and key in convert:
            values[key] = convert[key](value, origin, path)
        else:
            values[key] = _value(types_.get(key, Any), value, path, origin, hints)
    try:
        return kind(**values)
    except (TypeError, ValueError) as exc:
        raise UserError(f"{origin}: {where or kind.__name__}: {exc}") from None


def _hints(kind: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(kind)
    except Exception:  # an annotation that does not resolve: no kind checks for that class
        return {}


def _value(tp: Any, value: Any, path: str, origin: str, hints: dict[str, str] | None = None) -> Any:
    """``value`` checked against the annotation ``tp`` (lists -> tuples, tables -> dataclasses)."""
    if tp is Any:
        return value
    org, args = typing.get_origin(tp), typing.get_args(tp)
    if org in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        arms = [a for a in args if a is not type(None)]
        return _value(arms[0], value, path, origin, hints) if len(arms) == 1 else value
    if dataclasses.is_dataclass(tp):
        return load_dataclass(tp, value, origin=origin, prefix=f"{path}.", hints=hints)
    if org is tuple or tp is tuple:
        check_type(path, value, tuple, origin=origin)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_value(args[0], v, f"{path}[{i}]", origin) for i, v in enumerate(value))
        if args and len(args) == len(value):
            return tuple(_value(a, v, f"{path}[{i}]", origin) for i, (a, v) in enumerate(zip(args, value)))
        return tuple(value)  # a wrong length: the dataclass's own checks name it
    base = org or tp
    if base in (int, float, str, bool, list, dict):
        check_type(path, value, base, origin=origin)
    return value
