"""Where the four wheels stand on the periodic track at t = 0.

Wheel 1 leads and sits directly above a sleeper (node 0) at t = 0; wheels 2-4 are at
their true distances behind it (eq. 13). A position x (m, positive in the direction of
travel) lies in bay ``floor(x / l)`` at natural coordinate ``zeta = x / l - bay``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ridepsd.model.params import ModelParameters

__all__ = ["WheelPositions", "wheel_positions"]

INFLUENCE_BAYS = 10.0  # eq. 31-32: wheel forces act on the rail within ~10 sleeper bays


@dataclass(frozen=True)
class WheelPositions:
    """Wheel positions at t = 0.

    Attributes
    ----------
    x_m : ndarray, (4,)
        Positions along the track, m (wheel 1 at 0, the others negative: behind).
    bay : ndarray of int, (4,)
        Bay (cell) index holding each wheel.
    zeta : ndarray, (4,)
        Natural coordinate in that bay, in [0, 1).
    coupled : ndarray of bool, (4, 4)
        ``coupled[i, k]``: the force of wheel k deflects the rail under wheel i
        (same wheel, or within the influence range of eqs. 31-32).
    """

    x_m: np.ndarray
    bay: np.ndarray
    zeta: np.ndarray
    coupled: np.ndarray

    def time_lags_s(self, speed_mps: float) -> np.ndarray:
        """t_i of eq. 13: irregularity delay of wheel i behind wheel 1, s, (4,)."""
        return -self.x_m / speed_mps


def wheel_positions(
    params: ModelParameters, influence_bays: float = INFLUENCE_BAYS
) -> WheelPositions:
    """Wheel positions at t = 0 for the vehicle and sleeper spacing of ``params``."""
    spacing = params.track.sleeper_spacing_m
    x = -np.asarray(params.vehicle.wheel_offsets_m, dtype=float)
    in_bays = x / spacing
    bay = np.floor(in_bays + 1e-12).astype(int)
    zeta = np.clip(in_bays - bay, 0.0, None)
    coupled = np.abs(x[:, None] - x[None, :]) <= influence_bays * spacing
    return WheelPositions(x_m=x, bay=bay, zeta=zeta, coupled=coupled)
