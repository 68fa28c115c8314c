"""The one config loader (lenscope.config_io) and the value checks (lenscope.checks): their error
lines name the file and the field; lists become tuples, tables nested dataclasses; numbers keep
their type."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import pytest

from lenscope.checks import check_choice, check_integer, check_pair, check_probability, check_type, field_error
from lenscope.config_io import load_dataclass, read_table
from lenscope.errors import UserError


@dataclass(frozen=True)
class Inner:
    size: tuple[int, int] = (1, 2)
    names: tuple[str, ...] = ()


@dataclass(frozen=True)
class Outer:
    rate: float = 0.5
    count: int = 3
    flag: bool = False
    table: dict = field(default_factory=dict)
    pair: tuple[float, float] | None = None
    inner: Inner = field(default_factory=Inner)

    def __post_init__(self) -> None:
        check_probability("rate", self.rate)


def test_builds_tuples_nested_tables_and_keeps_number_types():
    cfg = load_dataclass(Outer, {"rate": 1, "pair": [1, 2.5], "inner": {"size": [3, 4], "names": ["a"]}},
                         origin="x.toml")
    assert cfg == Outer(rate=1, pair=(1, 2.5), inner=Inner(size=(3, 4), names=("a",)))
    assert isinstance(cfg.rate, int)  # what the file said: its JSON form is unchanged
    assert load_dataclass(Outer, {"pair": None}, origin="x").pair is None


@pytest.mark.parametrize("table, message", [
    ({"frob": 1}, "x.toml: unknown field 'frob' (known: count, flag, inner, pair, rate, table)"),
    ({"inner": {"frob": 1}}, "x.toml: unknown field 'inner.frob'"),
    ({"count": "3"}, "x.toml: count = '3': must be an integer"),
    ({"count": True}, "x.toml: count = True: must be an integer"),
    ({"rate": "fast"}, "x.toml: rate = 'fast': must be a number"),
    ({"flag": 1}, "x.toml: flag = 1: must be true or false"),
    ({"table": []}, "x.toml: table = []: must be a table"),
    ({"inner": 5}, "x.toml: inner = 5: must be a table"),
    ({"inner": {"size": [1, "b"]}}, "x.toml: inner.size[1] = 'b': must be an integer"),
    ({"rate": 2.0}, "rate: expected a probability in [0, 1], got 2.0"),
])
def test_one_error_style(table, message):
    with pytest.raises(UserError) as exc:
        load_dataclass(Outer, table, origin="x.toml")
    assert str(exc.value).startswith(message)


def test_renamed_field_hint():
    with pytest.raises(UserError, match="unknown field 'count2'.*; use count"):
        load_dataclass(Outer, {"count2": 1}, origin="x", hints={"count2": "count"})


def test_read_table_formats_and_bad_files(tmp_path):
    (tmp_path / "a.toml").write_text("x = 1\n")
    (tmp_path / "a.yaml").write_text("")
    (tmp_path / "a.json").write_text(json.dumps({"y": [1]}))
    assert read_table(tmp_path / "a.toml") == {"x": 1}
    assert read_table(tmp_path / "a.yaml") == {}
    assert read_table(tmp_path / "a.json") == {"y": [1]}
    (tmp_path / "bad.toml").write_text("x = [1,\n")
    (tmp_path / "list.json").write_text("[1]")
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00")
    (tmp_path / "a.cfg").write_text("x = 2\n")
    for name, what in (("missing.toml", "not found"), ("bad.toml", "invalid TOML"), ("list.json", "expected a table"),
                       ("bin.toml", "not UTF-8"), ("a.cfg", "unknown config format"), ("", "is a folder")):
        with pytest.raises(UserError, match=what) as exc:
            read_table(tmp_path / name)
        assert str(exc.value).startswith(str(tmp_path / name))
    assert read_table(tmp_path / "a.cfg", toml_only=True) == {"x": 2}


def test_checks_name_the_field_and_origin():
    with pytest.raises(UserError, match=r"^f: rooms: expected 1 <= min <= max <= 6, got \[3, 9\]$"):
        check_pair("rooms", (3, 9), 1, 6, integer=True, origin="f")
    with pytest.raises(UserError, match=r"^rooms: expected a \[min, max\] pair, got 3$"):
        check_pair("rooms", 3, 1, 6)
    with pytest.raises(UserError, match="^density: unknown 'x', expected one of sparse, dense$"):
        check_choice("density", "x", ("sparse", "dense"))
    with pytest.raises(UserError, match="^n: expected an integer in 1-5, got True$"):
        check_integer("n", True, 1, 5)
    check_type("a.b", "x", str, origin="f")
    with pytest.raises(UserError, match="^f: a.b = 1: must be a string$"):
        check_type("a.b", 1, str, origin="f")
    assert str(field_error("k", 1, "must be >= 2", origin="f")) == "f: k = 1: must be >= 2"


def test_vocabulary_values_are_the_plain_strings():
    from lenscope.generator.vocabulary import DENSITIES, ROOM_TYPES, Density, RoomType

    assert DENSITIES == ("sparse", "dense") and all(type(v) is str for v in ROOM_TYPES)
    assert json.dumps({"t": RoomType.WC, "d": [Density.DENSE]}) == '{"t": "wc", "d": ["dense"]}'
    assert RoomType.KITCHEN == "kitchen" and f"{RoomType.KITCHEN}" == "kitchen"
