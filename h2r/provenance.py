"""Where an output came from: the h2r code version and the versions of the libraries that shape its numbers."""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

from h2r import __version__

# simulation, rendering, kinematics and the model: a different version of any may change the data or scores
PACKAGES = ("numpy", "scipy", "torch", "mujoco", "moderngl", "pin", "casadi", "opencv-python-headless", "trimesh",
            "open3d-cpu", "open3d")


def code_version() -> str:
    """``h2r <version>`` plus the git commit of the source tree when it is a checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        sha = ""
    return f"h2r {__version__}" + (f" ({sha})" if sha else "")


def package_versions() -> dict[str, str]:
    """The installed versions of PACKAGES (those not installed are left out)."""
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return versions


def provenance() -> dict[str, Any]:
    """The record written beside generated data and evaluations."""
    return {"code": code_version(), "python": platform.python_version(), "machine": platform.machine(),
            "packages": package_versions()}
