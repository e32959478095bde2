"""Helpers shared by the subcommands: progress bars and output."""

from __future__ import annotations

import json
import sys
from typing import Any

from tqdm import tqdm


def progress_bar(total: int | None, desc: str, unit: str = "it") -> tqdm:
    """A progress bar on stderr when it is a terminal; silent otherwise."""
    return tqdm(total=total, desc=desc, unit=unit, leave=False, dynamic_ncols=True,
                disable=not sys.stderr.isatty())


def print_json(obj: Any) -> None:
    """Print one JSON document on stdout."""
    print(json.dumps(obj, indent=2, default=str))
