"""Running-safety statistics of a stationary Gaussian force from its one-sided PSD.

For a zero-mean stationary Gaussian process x(t) with one-sided PSD G(f) per Hz:

- spectral moments ``m_n = integral f^n G(f) df`` (f in Hz, so m0 is the variance and
  the rates below are in 1/s);
- Rice's mean rate of up-crossings of the level a:
  ``nu_a = sqrt(m2 / m0) exp(-a^2 / (2 m0))`` (zero level: ``nu_0 = sqrt(m2 / m0)``);
  the rate of maxima is ``sqrt(m4 / m2)`` and the bandwidth parameter
  ``epsilon = sqrt(1 - m2^2 / (m0 m4))``;
- Davenport's (1964) largest value over a window of T seconds, from Poisson
  up-crossings of high levels (:func:`expected_maximum` integrates the distribution;
  for large nu_0 T it tends to):
  ``E[max] = sigma (sqrt(2 ln(nu_0 T)) + gamma / sqrt(2 ln(nu_0 T)))`` (gamma: Euler's
  constant), with standard deviation ``sigma pi / sqrt(6) / sqrt(2 ln(nu_0 T))``.
  Below nu_0 T = e it is not defined and raises.

Applied to the dynamic wheel-rail force, divided by the static wheel load P0, this gives
the dynamic wheel-load ratio dP/P0: its rms, its expected peak over the window, and the
chance that wheel unloading exceeds a limit (GB/T 5599, dP/P0 <=
:data:`~ridepsd.indicators.limits.UNLOADING_RATIO`) in the window.
The linear model is symmetric: unloading peaks have the statistics of loading peaks.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ridepsd.grids import trapezoid_weights
from ridepsd.indicators.limits import UNLOADING_RATIO

__all__ = [
    "WheelLoadStatistics",
    "davenport_asymptotic",
    "expected_maximum",
    "spectral_moments",
    "upcrossing_rate",
    "wheel_load_statistics",
    "wheel_load_statistics_from_moments",
]

EULER_GAMMA = 0.5772156649015329


def spectral_moments(
    frequencies_hz: np.ndarray,
    psd_per_hz: np.ndarray,
    orders=(0, 2, 4),
    band_hz: tuple[float, float] = (0.0, math.inf),
) -> dict[int, float]:
    """``{n: integral f^n G(f) df}`` over ``band_hz`` by the trapezoid rule on the grid.

    ``frequencies_hz`` (n,), ``psd_per_hz`` (n,) one-sided, unit²/Hz. m_n is in
    unit² s^-n.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    g = np.asarray(psd_per_hz, dtype=float)
    if f.shape != g.shape or (f.size and f[0] < 0):
        raise ValueError("frequencies_hz (>= 0) and psd_per_hz must have equal shapes")
    if np.any(g < 0) or not np.all(np.isfinite(g)):
        raise ValueError("psd_per_hz must be finite and >= 0")
    weights = trapezoid_weights(f, band_hz)
    return {n: float((weights * f**n) @ g) for n in orders}


def upcrossing_rate(m0: float, m2: float, level: float = 0.0) -> float:
    """Rice's mean up-crossing rate of ``level`` (1/s) from the moments m0, m2."""
    if m0 <= 0:
        raise ValueError("m0 must be > 0")
    return math.sqrt(m2 / m0) * math.exp(-(level**2) / (2.0 * m0))


def expected_maximum(std, zero_upcrossing_hz, duration_s: float):
    """(mean, standard deviation) of the largest value over ``duration_s`` seconds.

    Davenport's model: up-crossings of a high level a are Poisson with Rice's rate, so
    ``P(max <= a) = exp(-nu_0 T exp(-a^2 / (2 sigma^2)))``; its mean and standard
    deviation are integrated numerically (the closed forms of the module docstring are
    their large-nu_0 T limit, 0.5-1 % higher at nu_0 T = 150). Poisson up-crossings
    suit broad-band processes; a very narrow-band one (damping ratio 0.1) clusters its
    crossings and its mean maximum is about 1 % lower. ``std`` in the process's unit,
    ``zero_upcrossing_hz`` = sqrt(m2 / m0); both may be arrays of one shape (several
    processes at once), and the results then are arrays of that shape.
    """
    crossings = np.asarray(zero_upcrossing_hz, dtype=float) * duration_s
    if not np.all(crossings > math.e):
        raise ValueError(
            f"nu0 T = {np.min(crossings):.3g}: the peak distribution needs more than e "
            "up-crossings in the window (make the window longer)"
        )
    r = np.linspace(0.0, math.sqrt(2.0 * math.log(np.max(crossings))) + 10.0, 801)
    exceed = -np.expm1(-crossings[..., None] * np.exp(-0.5 * r**2))  # P(max > r sigma)
    weights = np.full(r.size, r[1] - r[0])
    weights[[0, -1]] *= 0.5
    mean = exceed @ weights
    second = exceed @ (2.0 * r * weights)
    spread = np.sqrt(np.maximum(second - mean**2, 0.0))
    if mean.ndim == 0:
        return std * float(mean), std * float(spread)
    return np.asarray(std) * mean, np.asarray(std) * spread


def davenport_asymptotic(crossings: float) -> tuple[float, float]:
    """Davenport's closed forms (mean, std) of the maximum in units of sigma for
    nu_0 T = ``crossings`` (module docstring); the large-nu_0 T limit."""
    root = math.sqrt(2.0 * math.log(crossings))
    return root + EULER_GAMMA / root, math.pi / math.sqrt(6.0) / root


@dataclass(frozen=True)
class WheelLoadStatistics:
    """Dynamic wheel-load statistics of one wheel over a window.

    Attributes (N for forces, 1/s for rates, s for the window):
    ``std_n`` (sigma of the dynamic force), ``zero_upcrossing_hz``, ``maxima_rate_hz``,
    ``bandwidth`` (epsilon), ``window_s``, ``expected_peak_n`` and ``peak_std_n``
    (Davenport), ``static_load_n`` (P0), ``ratio_rms`` = sigma / P0,
    ``ratio_expected_peak`` = E[max] / P0, ``limit_ratio`` (dP/P0 limit),
    ``limit_upcrossing_hz`` (rate of unloading beyond the limit),
    ``limit_exceedance_probability`` (at least once in the window, Poisson),
    ``limit_time_fraction`` (fraction of time beyond the limit), ``band_hz`` (the
    evaluation band).
    """

    std_n: float
    zero_upcrossing_hz: float
    maxima_rate_hz: float
    bandwidth: float
    window_s: float
    expected_peak_n: float
    peak_std_n: float
    static_load_n: float
    ratio_rms: float
    ratio_expected_peak: float
    limit_ratio: float
    limit_upcrossing_hz: float
    limit_exceedance_probability: float
    limit_time_fraction: float
    band_hz: tuple[float, float]

    def to_dict(self) -> dict:
        return asdict(self)


def wheel_load_statistics(
    frequencies_hz: np.ndarray,
    force_psd_per_hz: np.ndarray,
    static_load_n: float,
    window_s: float,
    limit_ratio: float = UNLOADING_RATIO,
    band_hz: tuple[float, float] = (0.0, math.inf),
) -> WheelLoadStatistics:
    """dP/P0 statistics of one wheel from its force PSD (N²/Hz, one-sided), over
    ``band_hz`` (the evaluation filter of the force)."""
    m = spectral_moments(frequencies_hz, force_psd_per_hz, band_hz=band_hz)
    return wheel_load_statistics_from_moments(
        m[0], m[2], m[4], static_load_n, window_s, limit_ratio, band_hz
    )[0]


def wheel_load_statistics_from_moments(
    m0,
    m2,
    m4,
    static_load_n: float,
    window_s: float,
    limit_ratio: float,
    band_hz: tuple[float, float],
) -> list[WheelLoadStatistics]:
    """:func:`wheel_load_statistics` from the spectral moments (N², N²/s², N²/s⁴) of
    one or more wheels (equal-length 1-D arrays, or scalars); one entry per wheel."""
    m0, m2, m4 = (np.atleast_1d(np.asarray(x, dtype=float)) for x in (m0, m2, m4))
    if not static_load_n > 0:
        raise ValueError("static_load_n must be > 0")
    if not 0 < limit_ratio:
        raise ValueError("limit_ratio must be > 0")
    if np.any(m0 <= 0) or np.any(m2 <= 0):
        raise ValueError("the force PSD is zero: no statistics")
    sigma = np.sqrt(m0)
    nu0 = np.sqrt(m2 / m0)
    peaks, peak_stds = expected_maximum(sigma, nu0, window_s)
    level = limit_ratio * static_load_n
    out = []
    for i in range(m0.size):
        s, rate, peak = float(sigma[i]), float(nu0[i]), float(peaks[i])
        nu_limit = upcrossing_rate(m0[i], m2[i], level)
        out.append(
            WheelLoadStatistics(
                std_n=s,
                zero_upcrossing_hz=rate,
                maxima_rate_hz=math.sqrt(m4[i] / m2[i]),
                bandwidth=math.sqrt(max(0.0, 1.0 - m2[i] ** 2 / (m0[i] * m4[i]))),
                window_s=float(window_s),
                expected_peak_n=peak,
                peak_std_n=float(peak_stds[i]),
                static_load_n=float(static_load_n),
                ratio_rms=s / static_load_n,
                ratio_expected_peak=peak / static_load_n,
                limit_ratio=float(limit_ratio),
                limit_upcrossing_hz=nu_limit,
                limit_exceedance_probability=-math.expm1(-nu_limit * window_s),
                limit_time_fraction=0.5 * math.erfc(level / (s * math.sqrt(2.0))),
                band_hz=(float(band_hz[0]), float(band_hz[1])),
            )
        )
    return out
