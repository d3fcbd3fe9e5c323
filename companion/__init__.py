"""Obstacle-avoidance brain of a drone's companion computer."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("companion")
except PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "unknown"
