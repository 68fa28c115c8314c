"""Random-access reading of shards from a local path or an fsspec URL, verified on every read.

``ShardReader`` finds the shard's index (the sidecar ``<shard>.index.json`` when there is one, otherwise
the ``__index__`` member at the end of the tar), then fetches only the byte ranges of the members asked
for. Every member's checksum (xxh3_128) is checked before it is decoded, and the decoded shape and dtype
are checked against the index: a corrupt array is never returned. Each byte range is read once into one
immutable ``bytes`` buffer; members are hashed and decoded in place from views of it (no intermediate
copies). Decoded arrays go to a byte-bounded LRU cache.

Reads format versions 4, 3 and 2 (version 3 is version 4 without labels: ``label_modalities()`` is
empty; version 2 is version 3 without direct views: ``views()`` is empty).

Over 500 lines on purpose: one reader of every format version, its cache and its checksum checks.
"""

from __future__ import annotations

import copy
import logging
import os
import posixpath
import threading
from collections import OrderedDict
from collections.abc import Sequence

import fsspec
import numpy as np
from fsspec.implementations.local import LocalFileSystem

from lenscope.errors import IntegrityError
from lenscope.shards import format as fmt

log = logging.getLogger(__name__)

#: default size of the decoded-array cache (bytes)
CACHE_BYTES = 1 << 30
#: members closer than this (bytes) are fetched in one range read
COALESCE_GAP = 64 << 10
#: modalities returned as float32 (stored as half or float32)
_FLOAT_KINDS = ("rgb", "rays", "normal", "albedo")
_TAIL_FIRST = 256 << 10
_TAIL_MAX = 256 << 20


class SkippedScene(IntegrityError):
    """Raised by a reader with ``on_corrupt="skip"`` for a scene it found corrupt and now skips."""


class LRUCache:
    """A thread-safe byte-bounded LRU cache of read-only numpy arrays."""

    def __init__(self, capacity_bytes: int):
        if capacity_bytes < 0:
            raise ValueError(f"cache_bytes: must be >= 0, got {capacity_bytes}")
        self.capacity = int(capacity_bytes)
        self.size = 0
        self._items: OrderedDict[tuple, np.ndarray] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: tuple) -> np.ndarray | None:
        with self._lock:
            arr = self._items.get(key)
            if arr is not None:
                self._items.move_to_end(key)
            return arr

    def put(self, key: tuple, arr: np.ndarray) -> None:
        if arr.nbytes > self.capacity:
            return
        arr.flags.writeable = False
        with self._lock:
            old = self._items.pop(key, None)
            if old is not None:
                self.size -= old.nbytes
            self._items[key] = arr
            self.size += arr.nbytes
            while self.size > self.capacity:
                _, dropped = self._items.popitem(last=False)
                self.size -= dropped.nbytes

    def __getstate__(self):
        return {"capacity": self.capacity}  # a copy starts empty (e.g. in a DataLoader worker)

    def __setstate__(self, state):
        self.__init__(state["capacity"])

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
            self.size = 0

    def __len__(self) -> int:
        return len(self._items)


class ShardReader:
    """Read scenes of one shard (local path or fsspec URL such as ``s3://``, ``https://``, ``memory://``).

    ``cache_bytes`` bounds the decoded-array cache; pass ``cache`` instead to share one byte budget between
    the readers of a dataset (keys include the shard URL). ``on_corrupt="raise"`` raises
    :class:`lenscope.errors.IntegrityError` naming the shard and member at the first problem;
    ``"skip"`` logs a warning and drops the scene instead: it no longer appears in :meth:`scenes`, and
    the call that found the problem raises :class:`SkippedScene` (an IntegrityError) once, so a caller
    can draw another scene. Safe to share between threads; pickles without its open file.

    ``mmap=True`` (local files only; opt-in) maps the shard and checks and decodes members in place,
    without copying them out of the page cache (verified reads about twice as fast). It trusts the file
    not to change in place while open: a shard truncated under a mapping kills the process (SIGBUS),
    and bytes changed after their check would be decoded unchecked. The writer never does either (it
    replaces shards by rename, which leaves open mappings intact); the default copies each byte range
    once into immutable ``bytes``, which no later change of the file can reach.
    """

    def __init__(self, path_or_url: str | os.PathLike, cache_bytes: int = CACHE_BYTES, on_corrupt: str = "raise",
                 cache: LRUCache | None = None, mmap: bool = False):
        if on_corrupt not in ("raise", "skip"):
            raise ValueError(f"on_corrupt: expected 'raise' or 'skip', got {on_corrupt!r}")
        self.url = os.fspath(path_or_url)
        if mmap and not isinstance(fsspec.core.url_to_fs(self.url)[0], LocalFileSystem):
            raise ValueError(f"mmap: only local files can be mapped, got {self.url!r}")
        self.use_mmap = bool(mmap)
        self._mm = None
        self.name = posixpath.basename(self.url.rstrip("/"))
        self.on_corrupt = on_corrupt
        self.cache = cache if cache is not None else LRUCache(cache_bytes)
        self._lock = threading.RLock()
        self._fh = None
        self._pid = None
        self._bad: dict[str, str] = {}
        self._meta: dict[str, dict] = {}
        self._checked_all = False
        #: range reads issued and bytes fetched (for benchmarks and cache diagnostics)
        self.range_reads = 0
        self.bytes_read = 0
        self._load_index()

    # ------------------------------------------------------------------------------- raw bytes
    def __getstate__(self):
        state = self.__dict__.copy()
        state["_fh"] = state["_pid"] = state["_mm"] = None
        state["_lock"] = None
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._lock = threading.RLock()

    def _file(self):
        if self._fh is None or self._pid != os.getpid():
            self._fh = fsspec.open(self.url, "rb").open()
            self._pid = os.getpid()
            if self.use_mmap:
                import mmap

                path = fsspec.core.url_to_fs(self.url)[1]
                with open(path, "rb") as f:
                    if os.fstat(f.fileno()).st_size > 0:
                        self._mm = memoryview(mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ))
        return self._fh

    def _size(self) -> int:
        fs, path = fsspec.core.url_to_fs(self.url)
        return int(fs.size(path))

    def read_range(self, offset: int, length: int) -> bytes:
        """``length`` bytes at ``offset`` (fewer if the file ends before)."""
        with self._lock:
            f = self._file()
            if self._mm is not None:
                data = self._mm[offset:offset + length]  # a view of the mapping: no copy
            else:
                f.seek(offset)
                data = f.read(length)
            self.range_reads += 1
            self.bytes_read += len(data)
            return data

    def close(self) -> None:
        with self._lock:
            if self._fh is not None:
                self._fh.close()
            self._fh = None
            self._mm = None  # the mapping goes when the last view of it does

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ----------------------------------------------------------------------------------- index
    def _fail(self, member: str, why: str, scene: str | None = None):
        msg = f"{self.url}: member {member}: {why}"
        if self.on_corrupt == "skip" and scene is not None:
            if scene not in self._bad:
                log.warning("skipping scene %s: %s", scene, msg)
                self._bad[scene] = msg
            raise SkippedScene(msg)
        raise IntegrityError(msg)

    def _find_tail_index(self, size: int) -> bytes:
        """The ``__index__`` member's bytes, found by scanning the tar's tail for its header."""
        window = _TAIL_FIRST
        while True:
            start = max(0, size - window)
            start -= start % 512
            tail = self.read_range(start, size - start)
            for pos in range(len(tail) - 512 * 3, -1, -512):
                hdr = fmt.parse_header(tail[pos:pos + 512])
                if hdr and hdr[0] == fmt.INDEX_MEMBER:
                    data = tail[pos + 512:pos + 512 + hdr[1]]
                    if len(data) == hdr[1]:
                        return bytes(data)
                    break
            if start == 0 or window >= _TAIL_MAX:
                raise IntegrityError(f"{self.url}: member {fmt.INDEX_MEMBER}: not found (truncated or not a shard)")
            window *= 4

    def _load_index(self) -> None:
        import json

        try:
            size = self._size()
        except FileNotFoundError:
            raise IntegrityError(f"{self.url}: no such shard") from None
        sidecar = self.url + fmt.SIDECAR_SUFFIX
        raw = None
        try:
            with fsspec.open(sidecar, "rb") as f:
                raw = f.read()
            self.index_source = "sidecar"
        except (FileNotFoundError, OSError):
            pass
        if raw is None:
            raw = self._find_tail_index(size)
            self.index_source = "member"
        try:
            index = json.loads(raw.decode("utf-8"))
        except ValueError:
            raise IntegrityError(f"{self.url}: member {fmt.INDEX_MEMBER}: not valid JSON") from None
        self.index = fmt.check_index(index, self.url)
        self.size = size
        self._by_key: dict[tuple, dict] = {}
        self._scene_members: dict[str, list[dict]] = {s: [] for s in self.index["scenes"]}
        for e in self.index["members"]:
            self._by_key[(e["scene"], e["kind"], e["pose"], e["level"], e.get("view"))] = e
            self._scene_members[e["scene"]].append(e)
        expected = self.index["shard_bytes"]
        if size > expected:
            # e.g. re-packed with record padding: the per-member header and checksum checks still apply
            log.warning("%s: %d bytes, index says %d", self.url, size, expected)
        elif size < expected:
            cut = [e for e in self.index["members"] if e["offset"] + e["length"] > size]
            member = cut[0]["name"] if cut else fmt.INDEX_MEMBER
            msg = f"{self.url}: member {member}: shard is {size} bytes, index says {expected} (truncated)"
            if self.on_corrupt == "raise" or not cut:
                raise IntegrityError(msg)
            for e in cut:
                if e["scene"] not in self._bad:
                    log.warning("skipping scene %s: %s", e["scene"], msg)
                    self._bad[e["scene"]] = msg
        if self.index_source == "sidecar" and size >= self.index["index_offset"] + len(raw):
            # the sidecar must describe this very shard: its copy of the index must be identical
            off = self.index["index_offset"]
            if self.read_range(off, len(raw)) != raw:
                raise IntegrityError(f"{self.url}: member {fmt.INDEX_MEMBER}: differs from the sidecar {sidecar}")

    # ----------------------------------------------------------------------------- members
    def _entry(self, scene: str, kind: str, pose: int | None = None, level: int = 0, view: str | None = None) -> dict:
        e = self._by_key.get((scene, kind, pose, level, view))
        if e is None:
            self._fail(fmt.member_name(scene, kind, pose, level, view), "missing from the index", scene)
        return e

    def _check_scene(self, scene: str) -> None:
        if scene not in self._scene_members:
            raise KeyError(f"{self.url}: no scene {scene!r} (has {len(self._scene_members)} scenes)")
        if scene in self._bad:
            raise SkippedScene(self._bad[scene])

    def fetch_bytes(self, entries: list[dict]) -> list[memoryview]:
        """The verified bytes of index ``entries`` as read-only views of the range reads (coalesced range
        reads; tar header, length and checksum checked), in the order given."""
        order = sorted(range(len(entries)), key=lambda i: entries[i]["offset"])
        out: list = [None] * len(entries)
        groups: list[list[int]] = []
        for i in order:
            prev = entries[groups[-1][-1]] if groups else None
            if prev is not None and entries[i]["offset"] - (prev["offset"] + prev["length"]) <= COALESCE_GAP:
                groups[-1].append(i)
            else:
                groups.append([i])
        for g in groups:
            # each range starts at the member's tar header, so that a member that is not where the index
            # says (removed, moved, renamed) is named as missing rather than as corrupt
            start = entries[g[0]]["offset"] - 512
            end = max(entries[i]["offset"] + entries[i]["length"] for i in g)
            blob = memoryview(self.read_range(start, end - start))
            for i in g:
                e = entries[i]
                lo = e["offset"] - start
                head = fmt.parse_header(blob[lo - 512:lo])
                if head != (e["name"], e["length"]):
                    found = "no tar header" if head is None else f"the tar header there is {head[0]!r}"
                    self._fail(e["name"], f"missing from the shard at offset {e['offset']} ({found})", e["scene"])
                data = blob[lo:lo + e["length"]]
                if len(data) != e["length"]:
                    self._fail(e["name"], f"truncated ({len(data)} of {e['length']} bytes)", e["scene"])
                if fmt.checksum(data) != e[fmt.CHECKSUM]:
                    self._fail(e["name"], f"{fmt.CHECKSUM} checksum mismatch (corrupt bytes)", e["scene"])
                out[i] = data
        return out

    def _fetch(self, entries: list[dict]) -> list:
        """Decoded values of ``entries`` (verified bytes, then decoded shape and dtype checked)."""
        out = []
        for e, data in zip(entries, self.fetch_bytes(entries)):
            try:
                out.append(fmt.decode_member(e, data))
            except Exception as exc:  # noqa: BLE001 - a verified member that fails to decode is corrupt
                self._fail(e["name"], f"does not decode ({exc})", e["scene"])
        return out

    # ------------------------------------------------------------------------------- public API
    def scenes(self) -> list[str]:
        """Scene keys in shard order (without skipped scenes). With ``on_corrupt="skip"`` the small
        members (metadata, covisibility, view covisibility) of every scene are verified first."""
        if self.on_corrupt == "skip" and not self._checked_all:
            for s in self.index["scenes"]:
                if s not in self._bad:
                    try:
                        self.metadata(s)
                        self.covisibility(s)
                        self.view_covisibility(s)
                    except SkippedScene:
                        pass
            self._checked_all = True
        return [s for s in self.index["scenes"] if s not in self._bad]

    def metadata(self, scene: str) -> dict:
        """The scene's metadata record (seed, versions, settings, poses, camera, provenance, ...)."""
        self._check_scene(scene)
        if scene not in self._meta:
            meta = self._fetch([self._entry(scene, "meta")])[0]
            if not isinstance(meta, dict) or meta.get("version") != self.index["version"] or meta.get("scene") != scene:
                self._fail(fmt.member_name(scene, "meta"), f"unknown version or scene ({meta.get('version')!r})", scene)
            self._meta[scene] = meta
        return self._meta[scene]

    def camera(self, scene: str) -> dict:
        """The panorama camera record (``Equirectangular.to_dict()``) of the scene's renders."""
        return self.metadata(scene)["camera"]

    def poses(self, scene: str) -> np.ndarray:
        """Camera-to-world poses ``(K, 4, 4)`` float64 (world frame, metres)."""
        return np.array([p["c2w"] for p in self.metadata(scene)["poses"]], dtype=np.float64)

    def covisibility(self, scene: str) -> np.ndarray:
        """The ``(K, K)`` float32 offline covisibility matrix."""
        self._check_scene(scene)
        return self._memo((self.url, scene, "covisibility"),
                          lambda: self._fetch([self._entry(scene, "covisibility")])[0]).copy()

    def floorplan(self, scene: str) -> np.ndarray | None:
        """Segments ``(M, 2, 2)`` (x, y metres) of a horizontal cut through the scene mesh, if stored."""
        self._check_scene(scene)
        e = self._by_key.get((scene, "floorplan", None, 0, None))
        return None if e is None else self._fetch([e])[0]

    def _memo(self, key: tuple, make) -> np.ndarray:
        """The cached array of ``key``, made by ``make()`` and cached on a miss."""
        arr = self.cache.get(key)
        if arr is None:
            arr = make()
            self.cache.put(key, arr)
        return arr

    def _analytic_rays(self, scene: str, level: int) -> np.ndarray:
        def make() -> np.ndarray:
            from lenscope.camera_models import camera_from_dict

            meta = self.metadata(scene)
            lv = meta["levels"][level]
            cam = camera_from_dict(meta["camera"])
            if (lv["width"], lv["height"]) != (cam.width, cam.height):
                cam = cam.resized(lv["width"], lv["height"])
            return np.asarray(cam.ray_grid()[0], dtype=np.float32)

        return self._memo((self.url, scene, "rays-analytic", level), make)

    # ----------------------------------------------------------------------------------- labels
    def label_modalities(self, scene: str) -> tuple[str, ...]:
        """The per-pixel labels the scene has (a subset of ``("normal", "semantic", "instance",
        "albedo")``, in that order), for every pose, level and direct view; empty for scenes written
        without labels and for every version-2 and version-3 shard."""
        have = set(self.metadata(scene).get("labels") or [])
        return tuple(m for m in fmt.LABEL_MODALITIES if m in have)

    def objects(self, scene: str) -> list[dict]:
        """The scene's objects.json ``objects`` (a copy; [] without instance labels): ``{"id" (instance
        id), "object" (scene.json object id), "class" (class id), "class_name", "category", "asset",
        "bbox_min", "bbox_max" (world frame, metres)}`` sorted by id."""
        return copy.deepcopy((self.metadata(scene).get("objects") or {}).get("objects", []))

    def _check_modalities(self, scene: str, modalities: Sequence[str]) -> None:
        bad = [m for m in modalities if m not in fmt.MODALITIES]
        if bad:
            raise ValueError(f"modalities: unknown {bad}, expected a subset of {fmt.MODALITIES}")
        missing = [m for m in modalities if m in fmt.LABEL_MODALITIES and m not in self.label_modalities(scene)]
        if missing:
            have = ", ".join(self.label_modalities(scene)) or "none"
            raise ValueError(f"{self.url}: scene {scene!r} has no {missing[0]!r} labels (shard format version "
                             f"{self.index['version']}; its labels: {have})")

    def read(
        self,
        scene: str,
        poses: Sequence[int],
        modalities: Sequence[str] = ("rgb", "depth", "mask"),
        level: int = 0,
    ) -> dict[str, np.ndarray]:
        """Stacked arrays of ``poses`` (positions in the scene's pose list) at ``level`` (0 full, 1 = 1/4,
        2 = 1/8): ``rgb (N,H,W,3) float32`` scene-linear, ``depth (N,H,W) float32`` metres (radial),
        ``mask (N,H,W) bool``, ``rays (N,H,W,3) float32`` unit, OpenCV camera frame; and the labels
        the scene has (:meth:`label_modalities`; asking for another raises ValueError naming the scene
        and the modality): ``normal (N,H,W,3) float32`` unit world frame (0 on a miss), ``semantic
        (N,H,W) uint16`` class id, ``instance (N,H,W) uint16`` objects.json id (0: none), ``albedo
        (N,H,W,3) float32`` scene-linear. Levels 1 and 2 of normal, semantic and instance are nearest
        samples (docs/shard_format.md), albedo's an area mean like rgb's."""
        self._check_scene(scene)
        if level not in fmt.LEVEL_FACTORS:
            raise ValueError(f"level: expected one of {sorted(fmt.LEVEL_FACTORS)}, got {level!r}")
        self._check_modalities(scene, modalities)
        meta = self.metadata(scene)
        k_count = len(meta["poses"])
        poses = [int(p) for p in poses]
        if any(p < 0 or p >= k_count for p in poses):
            raise ValueError(f"poses: indices must be in [0, {k_count}), got {poses}")
        analytic = meta["rays"]["analytic"]
        have = self._cached([(scene, m, p, level) for m in modalities if not (m == "rays" and analytic)
                             for p in poses], lambda key: self._entry(*key))
        out: dict[str, np.ndarray] = {}
        for m in modalities:
            if m == "rays" and analytic:
                grid = self._analytic_rays(scene, level)
                out[m] = np.repeat(grid[None], len(poses), axis=0)
                continue
            first = have[(scene, m, poses[0], level)]
            dtype = np.float32 if m in _FLOAT_KINDS else first.dtype
            stacked = np.empty((len(poses), *first.shape), dtype=dtype)
            for j, p in enumerate(poses):
                stacked[j] = have[(scene, m, p, level)]  # one copy, casting half to float32 on the way
            out[m] = stacked
        return out

    # ------------------------------------------------------------------------- direct views
    def generation(self, scene: str) -> int:
        """The scene's generation: 1 (panoramas and direct views) or 2 (panoramas only; every
        version-2 shard)."""
        return int(self.metadata(scene).get("generation", 2))

    def views(self, scene: str) -> list[dict]:
        """The scene's direct views (a copy of the metadata's ``views``; [] for generation 2 and every
        version-2 shard): ``{"index", "pose" (position in the pose list), "name", "kind", "camera" (record
        for ``camera_from_dict``), "c2w" (4x4 camera-to-world, world frame, metres), "width", "height",
        "rays_analytic", "rays_max_abs_error"}`` in view order (grouped by pose ascending)."""
        return copy.deepcopy(self.metadata(scene).get("views", []))

    def view_covisibility(self, scene: str) -> np.ndarray:
        """The ``(V, V)`` float32 covisibility of the scene's direct views (``(0, 0)`` without views)."""
        self._check_scene(scene)
        if not self.metadata(scene).get("views"):
            return np.zeros((0, 0), np.float32)
        return self._memo((self.url, scene, "view_covisibility"),
                          lambda: self._fetch([self._entry(scene, "view_covisibility")])[0]).copy()

    def _cached(self, keys: list[tuple], entry_of) -> dict[tuple, np.ndarray]:
        """The decoded members named by ``keys`` (each once): from the cache, else fetched (verified)
        through their index entries ``entry_of(key)`` in one batch and cached."""
        have: dict[tuple, np.ndarray] = {}
        want: list[tuple] = []
        for key in dict.fromkeys(keys):
            hit = self.cache.get((self.url, *key))
            if hit is None:
                want.append(key)
            else:
                have[key] = hit
        if want:
            for k, v in zip(want, self._fetch([entry_of(k) for k in want])):
                self.cache.put((self.url, *k), v)
                have[k] = v
        return have

    def _analytic_view_rays(self, scene: str, view: dict) -> np.ndarray:
        def make() -> np.ndarray:
            from lenscope.camera_models import camera_from_dict

            return np.asarray(camera_from_dict(view["camera"]).ray_grid()[0], dtype=np.float32)

        return self._memo((self.url, scene, "view-rays-analytic", view["index"]), make)

    def read_views(
        self,
        scene: str,
        indices: Sequence[int],
        modalities: Sequence[str] = ("rgb", "depth", "mask"),
    ) -> dict[str, list[np.ndarray]]:
        """Arrays of the direct views ``indices`` (positions in :meth:`views`), as lists since views differ
        in size: ``rgb (H,W,3) float32`` scene-linear, ``depth (H,W) float32`` radial metres (0 where
        invalid), ``mask (H,W) bool``, ``rays (H,W,3) float32`` unit, the view's OpenCV camera frame
        (from the camera model when analytic: ``(0, 0, 0)`` where the model has no ray). Every member is
        verified as in :meth:`read`; decoded arrays are cached the same way. The labels the scene has
        (:meth:`label_modalities`) as in :meth:`read`, each ``(H, W[, 3])``."""
        self._check_scene(scene)
        self._check_modalities(scene, modalities)
        views = self.metadata(scene).get("views", [])
        indices = [int(i) for i in indices]
        if any(i < 0 or i >= len(views) for i in indices):
            raise ValueError(f"indices: view indices must be in [0, {len(views)}), got {indices}")
        have = self._cached([(scene, "view", m, i) for m in modalities for i in indices
                             if not (m == "rays" and views[i]["rays_analytic"])],
                            lambda key: self._entry(scene, key[2], views[key[3]]["pose"], 0, views[key[3]]["name"]))
        out: dict[str, list[np.ndarray]] = {}
        for m in modalities:
            arrays = []
            for i in indices:
                if m == "rays" and views[i]["rays_analytic"]:
                    arrays.append(self._analytic_view_rays(scene, views[i]).copy())
                    continue
                arr = have[(scene, "view", m, i)]
                arrays.append(arr.astype(np.float32) if m in _FLOAT_KINDS else arr.copy())  # always a copy
            out[m] = arrays
        return out

    def members(self, scene: str | None = None) -> list[dict]:
        """Index entries (of one scene, or of all)."""
        return list(self.index["members"] if scene is None else self._scene_members[scene])

    def verify_members(self, scene: str) -> None:
        """Fetch and verify every member of ``scene`` (raises or skips as ``on_corrupt`` says)."""
        self._check_scene(scene)
        for e in self._scene_members[scene]:
            self._fetch([e])
