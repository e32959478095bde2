"""Tests of h2r's operator modules (``h2r.stages``) on its robots and clips. The retarget library's own checks
(``tests/retarget/retarget_checks.py``) are reused on the registered robots, so that folder is importable here."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "retarget"))
