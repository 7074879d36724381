"""The project's own exception and warning classes (one home for each)."""

from __future__ import annotations

import warnings
from collections.abc import Callable

__all__ = [
    "CacheWarning",
    "IdentificationWarning",
    "MeasurementWarning",
    "NotPreparedError",
    "RidepsdWarning",
    "UndampedRailWarning",
    "route_warnings",
]


class NotPreparedError(RuntimeError):
    """A query needs grid speeds that are not computed yet (call ``prepare`` first, or
    wait for the background precompute); ``missing_kmh`` lists them."""

    def __init__(self, message: str, missing_kmh: tuple[float, ...] = ()):
        super().__init__(message)
        self.missing_kmh = tuple(missing_kmh)


class RidepsdWarning(UserWarning):
    """Base of every warning ridepsd issues (filter them with this class)."""


class CacheWarning(RidepsdWarning):
    """A cache file was discarded, or the cache folder cannot be written."""


class IdentificationWarning(RidepsdWarning):
    """A reference run cannot tell some of the vehicle's parameters apart, or is thin
    (one speed, a channel missing in most sections): the estimate holds, with less."""


class MeasurementWarning(RidepsdWarning):
    """Measured data that had to be repaired or partly discarded (bad samples, gaps)."""


class UndampedRailWarning(RidepsdWarning):
    """The rail has no damping: rail statistics depend on the ring and the grid."""


def route_warnings(emit: Callable[[str], None]) -> None:
    """Send every :class:`RidepsdWarning` to ``emit(text)`` (a command's stderr, a ROS
    node's logger) instead of Python's file:line format; other warnings as before."""
    default = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, RidepsdWarning):
            emit(str(message))
        else:
            default(message, category, filename, lineno, file, line)

    warnings.showwarning = show
