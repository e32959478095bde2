"""Helpers shared by the subcommands: progress bars and output."""

from __future__ import annotations

import argparse
import json
import re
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


def parse_size(text: str) -> tuple[int, int]:
    """An argparse type for image sizes written ``HxW`` (e.g. ``480x832``) -> (H, W)."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match or min(int(match[1]), int(match[2])) < 1:
        raise argparse.ArgumentTypeError(f"size must be HxW with positive integers, e.g. 64x112 (got {text!r})")
    return int(match[1]), int(match[2])
