"""The installed formflight version, for results and reports to record."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("formflight")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
