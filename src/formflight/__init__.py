"""formflight: distributed formation control of UAV swarms."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("formflight")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
