"""Suite-wide: pytest puts this folder on sys.path, so helpers here (http_range) import from any test;
the shared fixtures of ``tests/fixtures/`` (the hand-made box room, the synthetic scene folders) are
put on it here."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "fixtures"))
