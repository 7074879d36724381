"""Limits the monitor judges its predictions by (one home for each figure).

WARN above a limit; ERROR above :data:`ERROR_FACTOR` times it for the stds and the
unloading ratio, and above the limit + :data:`WZ_ERROR_MARGIN` for Sperling's index (a
ride index, whose grades are steps of about 0.25-0.5).
"""

from __future__ import annotations

from dataclasses import dataclass

from .comfort import SPERLING_GRADES

__all__ = [
    "BODY_ACC_MPS2",
    "ERROR_FACTOR",
    "SPERLING_WZ",
    "UNLOADING_RATIO",
    "WHEEL_FORCE_RATIO",
    "WZ_ERROR_MARGIN",
    "Limits",
]

BODY_ACC_MPS2 = 0.5  # std of the car-body acceleration, m/s²
WHEEL_FORCE_RATIO = 0.5  # std of a wheel's dynamic force / static wheel load
SPERLING_WZ = SPERLING_GRADES["good"]  # GB 5599: "good" ride up to here
UNLOADING_RATIO = 0.6  # GB/T 5599: wheel unloading dP/P0
ERROR_FACTOR = 1.5
WZ_ERROR_MARGIN = 0.25


@dataclass(frozen=True)
class Limits:
    """The WARN limits (module docstring)."""

    body_acc_mps2: float = BODY_ACC_MPS2
    wheel_force_ratio: float = WHEEL_FORCE_RATIO
    sperling_wz: float = SPERLING_WZ
    unloading_ratio: float = UNLOADING_RATIO
