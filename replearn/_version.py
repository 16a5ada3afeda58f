"""The installed version of replearn, or ``0+unknown`` in a source tree that is not installed."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("replearn")
except PackageNotFoundError:  # run from a source tree that is not installed
    __version__ = "0+unknown"
