"""A real local HTTP server with byte-range requests, for the tests that read shards by URL."""

from __future__ import annotations

import contextlib
import http.server
import re
import threading
from collections.abc import Iterator
from pathlib import Path


class _RangeHandler(http.server.BaseHTTPRequestHandler):
    """GET and HEAD of files under ``root``, with single ``Range: bytes=a-b`` requests (206); a
    folder is served as an HTML page linking its entries (what fsspec lists and globs over HTTP)."""

    root: Path
    flip: dict[str, int] = {}  #: file name -> offset of a byte served inverted
    ranges: list[str] = []  #: every Range header seen

    def log_message(self, *args) -> None:  # keep pytest's output clean
        pass

    def _body(self) -> bytes | None:
        f = self.root / self.path.split("?")[0].lstrip("/")
        if f.is_dir():
            base = self.path.rstrip("/")
            links = "".join(f'<a href="{base}/{c.name}">{c.name}</a>\n' for c in sorted(f.iterdir()))
            return f"<html><body>\n{links}</body></html>\n".encode()
        if not f.is_file():
            self.send_error(404)
            return None
        data = bytearray(f.read_bytes())
        off = self.flip.get(f.name)
        if off is not None:
            data[off] ^= 0xFF
        return bytes(data)

    def _serve(self, head: bool) -> None:
        data = self._body()
        if data is None:
            return
        rng = self.headers.get("Range")
        if rng:
            self.ranges.append(rng)
            m = re.fullmatch(r"bytes=(\d+)-(\d*)", rng.strip())
            a = int(m.group(1))
            b = min(int(m.group(2)) if m.group(2) else len(data) - 1, len(data) - 1)
            self.send_response(206)
            self.send_header("Content-Range", f"bytes {a}-{b}/{len(data)}")
            data = data[a:b + 1]
        else:
            self.send_response(200)
        self.send_header("Accept-Ranges", "bytes")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        if not head:
            self.wfile.write(data)

    def do_GET(self) -> None:  # noqa: N802 (http.server's naming)
        self._serve(head=False)

    def do_HEAD(self) -> None:  # noqa: N802
        self._serve(head=True)


@contextlib.contextmanager
def serve(root: Path) -> Iterator[tuple[str, type[_RangeHandler]]]:
    """Serve the files under ``root`` on 127.0.0.1 (a free port) while the block runs: yields
    (base URL, the handler class, whose ``flip`` and ``ranges`` the test may set and read)."""
    handler = type("Handler", (_RangeHandler,), {"root": Path(root), "flip": {}, "ranges": []})
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}", handler
    finally:
        server.shutdown()
        server.server_close()
