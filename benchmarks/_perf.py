"""Write one benchmark's numbers into docs/performance.md, replacing that benchmark's section.

Each benchmark owns a section delimited by ``<!-- bench:NAME -->`` and ``<!-- /bench:NAME -->``;
other sections are left untouched, so benchmarks can run in any order.
"""

from __future__ import annotations

import os
import platform
import re
from pathlib import Path

from lenscope.atomic import write_text

PERF = Path(__file__).resolve().parent.parent / "docs" / "performance.md"
HEADER = "# Performance\n\nNumbers written by `make bench-*`; each section names the machine it ran on.\n"


def machine() -> str:
    """A one-line description of this machine: CPU model, core count, memory, OS, Python."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kb / 2**20:.0f} GiB RAM"
    except (OSError, ValueError, IndexError):
        pass
    return f"{cpu}, {os.cpu_count()} cores{mem}, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def write_section(name: str, title: str, body: str) -> None:
    """Replace (or append) the section ``name`` of docs/performance.md with ``title`` and ``body``."""
    text = PERF.read_text() if PERF.exists() else HEADER
    block = f"<!-- bench:{name} -->\n## {title}\n\n{body.rstrip()}\n<!-- /bench:{name} -->\n"
    pattern = re.compile(rf"<!-- bench:{re.escape(name)} -->.*?<!-- /bench:{re.escape(name)} -->\n", re.S)
    text = pattern.sub(lambda _: block, text) if pattern.search(text) else text.rstrip() + "\n\n" + block
    write_text(PERF, text)


def table(header: list[str], rows: list[list[object]]) -> str:
    """A markdown table."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)
