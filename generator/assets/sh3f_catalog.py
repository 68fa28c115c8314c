"""Sweet Home 3D furniture catalogs: the ``.properties`` index and the per-model licence files.

A ``.sh3f`` file is a zip holding ``PluginFurnitureCatalog.properties`` (Java properties, one
``key#N=value`` line per field of model ``N``), one folder per model (OBJ, MTL, textures) and, per
model, a Blend Swap licence file (plain text or HTML) naming the title, the author, the licence and
the source URL. Sizes in the catalog are centimetres.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, field
from pathlib import PurePosixPath

from lenscope.errors import IntegrityError

CATALOG_NAME = "PluginFurnitureCatalog.properties"
CC0 = "CC0-1.0"

_ESCAPES = {"t": "\t", "n": "\n", "r": "\r", "f": "\f"}
_LICENCE_FILE = re.compile(r"licen[cs]e", re.IGNORECASE)
_TAG = re.compile(r"<[^>]*>")
_STYLE = re.compile(r"<(style|script)\b.*?</\1>", re.IGNORECASE | re.DOTALL)
_SPACE = re.compile(r"\s+")
_LICENCE_NAME = re.compile(
    r"(?:released under|under the following license:)\s*(creative commons [a-z-]+(?: [0-9.]+)?)", re.IGNORECASE)
_URL = re.compile(r"https?://(?:www\.)?blendswap\.com/blends/view/\d+")
#: a model's own catalog fields that may state its licence (Sweet Home 3D's ``license#N`` and
#: ``information#N``), and what counts as stating CC0 there
EVIDENCE_FIELDS = ("license", "information")
_CC0_STATEMENT = re.compile(r"\bCC[- ]?0\b|creative\s+commons\s+zero|publicdomain/zero", re.IGNORECASE)


@dataclass(frozen=True)
class CatalogModel:
    """One piece of furniture of a catalog (sizes in metres, as the catalog gives them)."""

    index: int  #: the ``#N`` of its properties
    catalog_id: str  #: the catalog's id, e.g. ``Blend Swap CC-0#armchair``
    id: str  #: the asset id: the part of ``catalog_id`` after ``#``, sanitised to ``[A-Za-z0-9_.-]``
    name: str  #: the catalog's display name
    category: str  #: the catalog's category (``Living room``, ``Kitchen``...)
    creator: str  #: the catalog's creator field
    model: str  #: zip path of the OBJ file (no leading slash)
    size_m: tuple[float, float, float]  #: width (x), depth (y), height (z), metres
    elevation_m: float  #: default height of the piece's bottom above the floor, metres
    drop_on_top_m: float | None  #: height where objects dropped on the piece stand, metres
    door_or_window: bool  #: the catalog marks it as a door or window
    movable: bool  #: the catalog marks it as movable
    model_rotation: tuple[float, ...] | None  #: 3x3 row-major rotation applied to the OBJ (Y-up frame)
    light_sources_cm: tuple[tuple[float, float, float], ...]  #: catalog light positions (x, y, z), cm
    properties: dict[str, str] = field(default_factory=dict, compare=False)  #: every raw field

    @property
    def folder(self) -> str:
        """Zip folder of the model's files (with a trailing slash)."""
        return str(PurePosixPath(self.model).parent) + "/"


@dataclass(frozen=True)
class Licence:
    """What a model's licence file states."""

    file: str  #: zip path of the licence file
    name: str  #: the licence as written, e.g. ``Creative Commons Zero (Public Domain)``; "" if none found
    spdx: str | None  #: ``CC0-1.0`` when ``name`` is Creative Commons Zero, else None
    title: str | None  #: the work's title on Blend Swap
    author: str | None  #: the author's user name on Blend Swap
    url: str | None  #: the work's Blend Swap page


def parse_properties(text: str) -> dict[str, str]:
    """Parse Java ``.properties`` text (comments, ``=``/``:``/space separators, ``\\`` continuations,
    ``\\uXXXX`` escapes) into a dict; later keys win, as in ``java.util.Properties``."""
    out: dict[str, str] = {}
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i].lstrip()
        i += 1
        if not line or line[0] in "#!":
            continue
        while _continues(line) and i < len(lines):
            line = line[:-1] + lines[i].lstrip()
            i += 1
        key, value = _split_key_value(line)
        out[_unescape(key)] = _unescape(value)
    return out


def _continues(line: str) -> bool:
    trailing = len(line) - len(line.rstrip("\\"))
    return trailing % 2 == 1


def _split_key_value(line: str) -> tuple[str, str]:
    j = 0
    while j < len(line):
        c = line[j]
        if c == "\\":
            j += 2
            continue
        if c in "=: \t\f":
            break
        j += 1
    key, rest = line[:j], line[j:].lstrip(" \t\f")
    if rest[:1] in ("=", ":"):
        rest = rest[1:].lstrip(" \t\f")
    return key, rest


def _unescape(s: str) -> str:
    if "\\" not in s:
        return s
    out, j = [], 0
    while j < len(s):
        c = s[j]
        if c != "\\" or j + 1 == len(s):
            out.append(c)
            j += 1
            continue
        n = s[j + 1]
        if n == "u" and re.fullmatch(r"[0-9a-fA-F]{4}", s[j + 2:j + 6] or ""):
            out.append(chr(int(s[j + 2:j + 6], 16)))
            j += 6
        else:
            out.append(_ESCAPES.get(n, n))
            j += 2
    return "".join(out)


def asset_id(catalog_id: str) -> str:
    """The asset id of a catalog id: the text after the last ``#``, other characters than
    ``[A-Za-z0-9_.-]`` replaced by ``_``."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", catalog_id.rsplit("#", 1)[-1]).strip("._") or "model"


def catalog_models(props: dict[str, str]) -> list[CatalogModel]:
    """The models of a parsed catalog, sorted by asset id (IntegrityError for a model without an id,
    a model path or a size, or for two models with the same asset id)."""
    indices = sorted({int(m.group(1)) for k in props if (m := re.fullmatch(r"id#(\d+)", k))})
    models = [_model(props, i) for i in indices]
    ids = [m.id for m in models]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise IntegrityError(f"{CATALOG_NAME}: duplicate model ids {dup}")
    return sorted(models, key=lambda m: m.id)


def _model(props: dict[str, str], i: int) -> CatalogModel:
    def get(key: str, default: str | None = None) -> str:
        value = props.get(f"{key}#{i}", default)
        if value is None:
            raise IntegrityError(f"{CATALOG_NAME}: model #{i} has no {key}")
        return value

    def cm(key: str, default: str | None = None) -> float:
        try:
            return float(get(key, default)) / 100.0
        except ValueError:
            raise IntegrityError(f"{CATALOG_NAME}: model #{i}: {key} is not a number") from None

    rotation = props.get(f"modelRotation#{i}")
    drop = props.get(f"dropOnTopElevation#{i}")
    lights = tuple(
        zip(*(tuple(float(v) for v in props.get(f"lightSource{a}#{i}", "").split()) for a in "XYZ"), strict=True))
    return CatalogModel(
        index=i,
        catalog_id=get("id"),
        id=asset_id(get("id")),
        name=get("name", ""),
        category=get("category", ""),
        creator=get("creator", ""),
        model=get("model").lstrip("/"),
        size_m=(cm("width"), cm("depth"), cm("height")),
        elevation_m=cm("elevation", "0"),
        drop_on_top_m=None if drop is None else float(drop) / 100.0,
        door_or_window=get("doorOrWindow", "false").strip().lower() == "true",
        movable=get("movable", "true").strip().lower() == "true",
        model_rotation=None if rotation is None else tuple(float(v) for v in rotation.split()),
        light_sources_cm=lights,
        properties={k.rsplit("#", 1)[0]: v for k, v in props.items() if k.endswith(f"#{i}")},
    )


def licence_files(names: list[str], folder: str) -> list[str]:
    """Zip names of the licence files directly inside ``folder`` (sorted)."""
    return sorted(n for n in names if n.startswith(folder) and "/" not in n[len(folder):]
                  and _LICENCE_FILE.search(n[len(folder):]) and n.lower().endswith((".txt", ".html", ".htm")))


def parse_licence(name: str, data: bytes) -> Licence:
    """Read a Blend Swap licence file (``BLENDSWAP_LICENSE.txt`` or one of the two HTML layouts)."""
    raw = data.decode("utf-8", errors="replace")
    is_html = name.lower().endswith((".html", ".htm"))
    text = _SPACE.sub(" ", html.unescape(_TAG.sub(" ", _STYLE.sub(" ", raw))) if is_html else raw).strip()
    m = _LICENCE_NAME.search(text)
    licence = m.group(1) if m else ""
    if m and licence.lower() == "creative commons zero":
        tail = text[m.end():m.end() + 20]
        licence += " (Public Domain)" if tail.lstrip().lower().startswith("(public domain)") else ""
    spdx = CC0 if re.match(r"creative commons zero\b", licence, re.IGNORECASE) else None
    title, author = _title_author(raw, text)
    url = _URL.search(raw)
    return Licence(file=name, name=licence, spdx=spdx, title=title, author=author,
                   url=url.group(0) if url else None)


def _title_author(raw: str, text: str) -> tuple[str | None, str | None]:
    m = re.search(r'Thank you for downloading "(.*?)" by (.+)', raw)
    if m:
        return _clean(m.group(1)), _clean(re.split(r"\s+modified by\s", m.group(2), flags=re.IGNORECASE)[0])
    m = re.search(r"<title>\s*(.*?)\s*</title>", raw, re.IGNORECASE | re.DOTALL)
    head = html.unescape(m.group(1)) if m else ""
    m = re.fullmatch(r"(.+?) by (.+?) - \d+ - .*", head)
    if m:
        return _clean(m.group(1)), _clean(m.group(2))
    m = re.fullmatch(r"\d+ - (.+?) - Downloaded from Blend Swap", head)
    if m:
        return _clean(m.group(1)), None
    m = re.search(r"Author: (\S+)", text)
    return None, (m.group(1).rstrip(".") if m else None)


def _clean(s: str) -> str:
    return _SPACE.sub(" ", s).strip()


def licence_evidence(model: CatalogModel) -> str | None:
    """The catalog's own statement that one model is CC0, for a model without a licence file:
    ``"PluginFurnitureCatalog.properties: license#N=CC0 ..."`` from the first of its
    :data:`EVIDENCE_FIELDS` that names CC0 (Creative Commons Zero), else None. Catalog-wide fields
    and the creator say nothing about one model's licence and are not read."""
    for key in EVIDENCE_FIELDS:
        value = model.properties.get(key, "")
        if _CC0_STATEMENT.search(value):
            return f"{CATALOG_NAME}: {key}#{model.index}={_clean(value)}"
    return None
