"""Ride-comfort frequency weightings and indices, applied directly to acceleration PSDs.

A weighting W(f) is the complex frequency response of a standard's analogue filter; a
weighted rms is ``sqrt(integral |W(f)|^2 S(f) df)`` over the one-sided PSD S (m²/s⁴/Hz).

**EN 12299 / ISO 2631 weightings.** The filter is the product (s = j 2 pi f,
omega_i = 2 pi f_i) of

- band limiting: high pass ``s^2 / (s^2 + omega1 s / Q1 + omega1^2)`` and low pass
  ``omega2^2 / (s^2 + omega2 s / Q2 + omega2^2)``, Q1 = Q2 = 1/sqrt(2);
- acceleration-velocity transition ``(1 + s / omega3) / (1 + s / (Q4 omega4) + s^2 / omega4^2)``;
- upward step ``(omega5 / omega6)^2 (1 + s / (Q5 omega5) + s^2 / omega5^2)
  / (1 + s / (Q6 omega6) + s^2 / omega6^2)`` (1 at high frequency);
- gain K.

:data:`EN12299_WB` (vertical) and :data:`EN12299_WD` (horizontal) use EN 12299's
constants. The Wb of ISO 2631-4 / ISO 8041 / BS 6841 (Q4 = 0.55, Q5 = 0.90, Q6 = 0.95)
is **not** EN 12299's (Q4 = 0.63, Q5 = Q6 = 0.80); it is here as :data:`ISO2631_WB` for
comparison only. Wd is the same in both.

**EN 12299 mean comfort** (standard method) combines the 95th percentiles of 5 s rms
values of the weighted accelerations, ``N_MV = 6 sqrt(a_XP95^2 + a_YP95^2 + a_ZP95^2)``.
This half-vehicle model has the vertical axis only, so :func:`mean_comfort_vertical`
gives the vertical term ``6 a_ZP95`` (a lower bound of N_MV). For a stationary Gaussian
acceleration the 5 s mean square has mean sigma_w² and variance
``(1/T) integral G_w(f)^2 df`` (G_w the one-sided weighted PSD, T = 5 s); its
distribution is taken as the Gamma law with those two moments, whose 95th percentile
gives a_ZP95.

**Sperling's ride index.** For a sinusoid of amplitude b (cm/s²) at f (Hz),
``Wz = 0.896 (b^3 F(f) / f)^0.1`` with Sperling's correction factor F(f) (vertical:
0.325 f² below 5.9 Hz, 400 / f² to 20 Hz, 1 above; horizontal: 0.8 f² below 5.4 Hz,
650 / f² to 26 Hz, 1 above). Writing it as ``0.896 (b (F/f)^(1/3))^0.3`` makes
(F(f)/f)^(1/3) an amplitude weighting; for a PSD the weighted amplitude is taken as
sqrt(2) times the weighted rms, ``Wz = 0.896 (sqrt(2) a_w)^0.3`` with
``a_w = sqrt(integral (F/f)^(2/3) S df)`` in cm/s², which is the sinusoid formula
exactly for a narrow-band PSD. Default band 0.5-30 Hz (Sperling's range).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import special

from ridepsd.grids import trapezoid_weights

__all__ = [
    "EN12299_WB",
    "EN12299_WD",
    "ISO2631_WB",
    "WeightingFilter",
    "comfort_grade",
    "mean_comfort_from_integrals",
    "mean_comfort_vertical",
    "sperling_factor",
    "sperling_from_weighted_rms",
    "sperling_grade",
    "sperling_index",
    "sperling_weighting_squared",
    "weighted_rms",
]


@dataclass(frozen=True)
class WeightingFilter:
    """An EN 12299 / ISO 2631 frequency weighting (frequencies in Hz; ``inf`` drops a stage).

    Call :meth:`response` for the complex response and :meth:`magnitude` for |W|.
    """

    name: str
    f1_hz: float
    f2_hz: float
    f3_hz: float
    f4_hz: float
    q4: float
    f5_hz: float
    q5: float
    f6_hz: float
    q6: float
    gain: float
    q1: float = 1.0 / math.sqrt(2.0)
    q2: float = 1.0 / math.sqrt(2.0)

    def response(self, frequencies_hz) -> np.ndarray:
        """Complex response W(j 2 pi f), same shape as ``frequencies_hz``."""
        s = 2j * np.pi * np.asarray(frequencies_hz, dtype=float)
        w1, w2 = 2 * np.pi * self.f1_hz, 2 * np.pi * self.f2_hz
        high_pass = s**2 / (s**2 + w1 * s / self.q1 + w1**2)
        low_pass = w2**2 / (s**2 + w2 * s / self.q2 + w2**2)
        transition = _first_order(s, self.f3_hz) / _second_order(s, self.f4_hz, self.q4)
        step = _second_order(s, self.f5_hz, self.q5) / _second_order(s, self.f6_hz, self.q6)
        if not (math.isinf(self.f5_hz) or math.isinf(self.f6_hz)):
            step = step * (self.f5_hz / self.f6_hz) ** 2
        return self.gain * high_pass * low_pass * transition * step

    def magnitude(self, frequencies_hz) -> np.ndarray:
        """|W(f)|, same shape as ``frequencies_hz``."""
        return np.abs(self.response(frequencies_hz))


def _first_order(s, f_hz):
    return 1.0 + (0.0 if math.isinf(f_hz) else s / (2 * np.pi * f_hz))


def _second_order(s, f_hz, q):
    if math.isinf(f_hz):
        return np.ones_like(s)
    w = 2 * np.pi * f_hz
    return 1.0 + s / (q * w) + s**2 / w**2


INF = math.inf
EN12299_WB = WeightingFilter(
    "Wb (EN 12299)", 0.4, 100.0, 16.0, 16.0, 0.63, 2.5, 0.8, 4.0, 0.8, 1.024
)
EN12299_WD = WeightingFilter("Wd (EN 12299)", 0.4, 100.0, 2.0, 2.0, 0.63, INF, 1.0, INF, 1.0, 1.0)
ISO2631_WB = WeightingFilter(
    "Wb (ISO 2631-4, BS 6841)", 0.4, 100.0, 16.0, 16.0, 0.55, 2.5, 0.9, 4.0, 0.95, 1.024
)


def _integral(frequencies_hz, integrand, band_hz) -> float:
    return float(trapezoid_weights(frequencies_hz, band_hz) @ np.asarray(integrand, dtype=float))


def weighted_rms(
    frequencies_hz, psd_per_hz, weighting: WeightingFilter, band_hz=(0.0, math.inf)
) -> float:
    """sqrt(integral |W|² S df) over ``band_hz``: the weighted rms, in the PSD's unit
    (m/s² for an acceleration PSD in m²/s⁴/Hz)."""
    weight2 = weighting.magnitude(frequencies_hz) ** 2
    return math.sqrt(_integral(frequencies_hz, weight2 * np.asarray(psd_per_hz), band_hz))


def mean_comfort_vertical(
    frequencies_hz, psd_per_hz, interval_s: float = 5.0, band_hz=(0.0, math.inf)
) -> tuple[float, float]:
    """(a_ZP95 in m/s², the vertical term 6 a_ZP95 of EN 12299's N_MV) from a vertical
    acceleration PSD (m²/s⁴/Hz): 95th percentile of the ``interval_s`` rms values of the
    Wb-weighted acceleration, Gamma law of the mean square (module docstring)."""
    weighted = EN12299_WB.magnitude(frequencies_hz) ** 2 * np.asarray(psd_per_hz, dtype=float)
    mean_square = _integral(frequencies_hz, weighted, band_hz)
    squared_integral = _integral(frequencies_hz, weighted**2, band_hz)
    return mean_comfort_from_integrals(mean_square, squared_integral, interval_s)


def mean_comfort_from_integrals(
    mean_square: float, squared_psd_integral: float, interval_s: float
) -> tuple[float, float]:
    """(a_ZP95, 6 a_ZP95) from sigma_w² = integral G_w df and integral G_w² df."""
    if mean_square <= 0:
        return 0.0, 0.0
    variance = squared_psd_integral / interval_s
    shape, scale = mean_square**2 / variance, variance / mean_square
    a_p95 = math.sqrt(special.gammaincinv(shape, 0.95) * scale)  # the Gamma law's P95
    return a_p95, 6.0 * a_p95


def comfort_grade(n_mv: float) -> str:
    """EN 12299's comfort scale for N_MV."""
    for bound, text in (
        (1, "very comfortable"),
        (2, "comfortable"),
        (4, "medium"),
        (5, "uncomfortable"),
    ):
        if n_mv < bound:
            return text
    return "very uncomfortable"


def sperling_factor(frequencies_hz, direction: str = "vertical") -> np.ndarray:
    """Sperling's frequency correction factor F(f) (dimensionless)."""
    f = np.asarray(frequencies_hz, dtype=float)
    if direction == "vertical":
        knee, top, numerator, low = 5.9, 20.0, 400.0, 0.325
    elif direction == "horizontal":
        knee, top, numerator, low = 5.4, 26.0, 650.0, 0.8
    else:
        raise ValueError(f"direction {direction!r}: 'vertical' or 'horizontal'")
    with np.errstate(divide="ignore"):
        return np.where(f < knee, low * f**2, np.where(f <= top, numerator / f**2, 1.0))


def sperling_weighting_squared(frequencies_hz, direction: str = "vertical") -> np.ndarray:
    """(F(f) / f)^(2/3): the power weighting of Sperling's index (1/Hz^(2/3))."""
    f = np.asarray(frequencies_hz, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(f > 0, (sperling_factor(f, direction) / f) ** (2.0 / 3.0), 0.0)


def sperling_index(
    frequencies_hz, psd_per_hz, direction: str = "vertical", band_hz=(0.5, 30.0)
) -> float:
    """Sperling's ride index Wz from an acceleration PSD in m²/s⁴/Hz (module docstring)."""
    weighted = sperling_weighting_squared(frequencies_hz, direction) * np.asarray(psd_per_hz)
    return sperling_from_weighted_rms(math.sqrt(_integral(frequencies_hz, weighted, band_hz)))


def sperling_from_weighted_rms(a_w_mps2: float) -> float:
    """Wz = 0.896 (sqrt(2) a_w)^0.3 with a_w, the (F/f)^(1/3)-weighted rms, in cm/s²
    (given here in m/s²)."""
    return 0.896 * (math.sqrt(2.0) * 100.0 * a_w_mps2) ** 0.3


# GB 5599 passenger-car grades: each up to (below) its figure
SPERLING_GRADES = {"excellent": 2.5, "good": 2.75, "acceptable": 3.0}


def sperling_grade(wz: float) -> str:
    """Passenger-car ride quality grade of GB 5599 for a Sperling index."""
    return next((g for g, top in SPERLING_GRADES.items() if wz < top), "not acceptable")
