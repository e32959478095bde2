"""The evaluation tests reuse the synthetic push clips of the world-model tests."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "worldmodel"))
