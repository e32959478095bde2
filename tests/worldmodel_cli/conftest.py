"""Tests of h2r's world-model commands (``h2r train``, ``h2r generate``) on the world-model library tests' synthetic
clips (``tests/worldmodel/synthetic.py``), so that folder is importable here."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "worldmodel"))
