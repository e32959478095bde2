"""h2r: human hand videos to robot manipulation videos.

The product package: robot registry, on-disk formats, dataset loaders, simulation, the convert
pipeline and the ``h2r`` command. The stage libraries are ``retarget``, ``render`` and ``worldmodel``.
"""

from h2r.errors import H2RError

__version__ = "0.1.0"
__all__ = ["H2RError", "__version__"]
