"""h2r: human hand videos to robot manipulation videos.

The product package: robot registry, on-disk formats, dataset loaders, simulation, the convert
pipeline and the ``h2r`` command. The stage libraries are ``retarget``, ``render`` and ``worldmodel``.
"""

import os

# MuJoCo picks its GL backend when first imported: render headless (EGL) unless the user chose one.
os.environ.setdefault("MUJOCO_GL", "egl")

from h2r.errors import H2RError  # noqa: E402

__version__ = "0.1.0"
__all__ = ["H2RError", "__version__"]
