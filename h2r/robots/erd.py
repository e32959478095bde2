"""Locate the data of the installed ``example-robot-data`` distribution.

Since 5.0 the PyPI package is data only: its URDFs and meshes sit under
``<site-packages>/cmeel.prefix/share/example-robot-data/robots``. We find that folder through the
distribution's file list, so no path is guessed from the interpreter layout.
"""

from __future__ import annotations

import functools
import importlib.metadata
from pathlib import Path

from h2r.errors import H2RError

DISTRIBUTION = "example-robot-data"
_MARKER = "example-robot-data/robots/"


@functools.cache
def robots_dir() -> Path:
    """The ``robots/`` folder of example-robot-data (holds ``panda_description`` etc.)."""
    try:
        dist = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        raise H2RError(f"the Python package {DISTRIBUTION!r} is not installed; "
                       f"run `pip install '{DISTRIBUTION}>=5.0'`") from None
    for file in dist.files or ():
        text = file.as_posix()
        if _MARKER in text:
            prefix = text[: text.index(_MARKER) + len(_MARKER)]
            folder = Path(dist.locate_file(prefix)).resolve()
            if folder.is_dir():
                return folder
    raise H2RError(f"{DISTRIBUTION} is installed but has no 'robots/' data folder; "
                   f"reinstall it with `pip install --force-reinstall '{DISTRIBUTION}>=5.0'`")


def package_root() -> Path:
    """The folder that ``package://example-robot-data/...`` URIs are relative to."""
    return robots_dir().parent.parent


def erd_path(relative: str) -> Path:
    """An existing file under ``robots/`` (e.g. ``panda_description/urdf/panda.urdf``)."""
    path = robots_dir() / relative
    if not path.is_file():
        raise H2RError(f"{path}: not found in {DISTRIBUTION}; reinstall it or check the robot entry")
    return path
