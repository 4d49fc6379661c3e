"""Entangled granular media: Monte Carlo packing of u-particles and DEM collapse studies.

After Gravish, Franklin, Hu & Goldman, "Entangled granular media", PRL 108, 208001 (2012).
"""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("dem-entangled")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

from .geometry import Shape, u_particle  # noqa: E402

__all__ = ["Shape", "u_particle", "__version__"]
