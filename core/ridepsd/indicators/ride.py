"""Ride-comfort and running-safety indicators of one prediction (a SpectralResult).

Comfort comes from the carbody vertical acceleration ``body_acc`` (its PSD at t = 0; over
the sleeper period the body's std changes by less than 1e-4): EN 12299 Wb-weighted rms,
the vertical term of EN 12299's mean comfort N_MV, and Sperling's Wz
(:mod:`ridepsd.indicators.comfort`). Safety comes from each computed wheel-rail force channel
(:mod:`ridepsd.indicators.safety`) over an evaluation band: running-safety assessments judge
low-pass filtered wheel forces, and over the full predicted band the short-wave (P2,
near 50 Hz at 100 km/h) force of this linear model reaches 0.4 P0 rms on class 6, so
that the dP/P0 limit is crossed many times a second. The default band is 0.5-20 Hz; set
``safety_band_hz`` for another filter. Within it the PSD at t = 0 is used (the
sleeper-period variation of the wheel force lies above 40 Hz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ridepsd.grids import trapezoid_weights
from ridepsd.indicators import comfort, safety
from ridepsd.indicators.limits import UNLOADING_RATIO
from ridepsd.results import SpectralResult

__all__ = [
    "COMFORT_TOPICS",
    "IndicatorSettings",
    "RideIndicators",
    "format_indicators",
    "ride_indicators",
]

COMFORT_TOPICS = ("wb_rms", "n_mv_vertical", "sperling_wz")
WHEEL_FORCE_CHANNELS = ("wheel1_force", "wheel2_force", "wheel3_force", "wheel4_force")


@dataclass(frozen=True)
class IndicatorSettings:
    """How the indicators are evaluated.

    ``window_s``: window of the expected peak and of the exceedance probability, s;
    ``unloading_limit``: dP/P0 limit (GB/T 5599,
    :data:`~ridepsd.indicators.limits.UNLOADING_RATIO`); ``comfort_interval_s``: the rms
    interval of EN 12299's percentiles (5 s); ``sperling_band_hz``: Sperling's band;
    ``safety_band_hz``: evaluation band of the wheel forces (Hz).
    """

    window_s: float = 60.0
    unloading_limit: float = UNLOADING_RATIO
    comfort_interval_s: float = 5.0
    sperling_band_hz: tuple[float, float] = (0.5, 30.0)
    safety_band_hz: tuple[float, float] = (0.5, 20.0)

    def __post_init__(self):
        if not self.window_s > 0 or not self.comfort_interval_s > 0:
            raise ValueError("window_s and comfort_interval_s must be > 0")
        if not self.unloading_limit > 0:
            raise ValueError("unloading_limit must be > 0")


@dataclass(frozen=True)
class RideIndicators:
    """Indicators of one result; accelerations in m/s², forces in N.

    ``wb_rms_mps2``: EN 12299 Wb-weighted rms of the body acceleration; ``a_zp95_mps2`` and
    ``n_mv_vertical``: the 95th percentile of 5 s weighted rms values and 6 times it;
    ``sperling_wz``; ``wheels``: channel -> :class:`ridepsd.indicators.safety.WheelLoadStatistics`.
    """

    wb_rms_mps2: float | None
    a_zp95_mps2: float | None
    n_mv_vertical: float | None
    sperling_wz: float | None
    wheels: dict[str, safety.WheelLoadStatistics] = field(default_factory=dict)

    def comfort_values(self) -> dict[str, float]:
        """The comfort scalars by topic name (``wb_rms`` m/s², ``n_mv_vertical``,
        ``sperling_wz``); empty without the body channel."""
        if self.wb_rms_mps2 is None:
            return {}
        values = (self.wb_rms_mps2, self.n_mv_vertical, self.sperling_wz)
        return dict(zip(COMFORT_TOPICS, values, strict=True))

    def unloading_peaks(self) -> dict[str, float]:
        """Expected peak dP/P0 over the window, per wheel-force channel."""
        return {name: w.ratio_expected_peak for name, w in self.wheels.items()}

    def to_dict(self) -> dict:
        known = self.wb_rms_mps2 is not None
        return {
            "wb_rms_mps2": self.wb_rms_mps2,
            "a_zp95_mps2": self.a_zp95_mps2,
            "n_mv_vertical": self.n_mv_vertical,
            "sperling_wz": self.sperling_wz,
            "comfort_grade": comfort.comfort_grade(self.n_mv_vertical) if known else None,
            "sperling_grade": comfort.sperling_grade(self.sperling_wz) if known else None,
            "wheels": {name: w.to_dict() for name, w in self.wheels.items()},
        }


class IndicatorWeights:
    """Quadrature weights of every indicator on one frequency grid, so that a result's
    indicators are a few dot products (the predictor builds one for its output grid).

    ``wb`` (n,): trapezoid weights times |Wb|²; ``sperling`` (n,): weights over the
    Sperling band times (F/f)^(2/3); ``moments`` (3, n): weights over the safety band
    times f^0, f^2, f^4.
    """

    def __init__(self, frequencies_hz: np.ndarray, settings: IndicatorSettings):
        f = np.asarray(frequencies_hz, dtype=float)
        self.frequencies_hz = f
        self.settings = settings
        self.wb2 = comfort.EN12299_WB.magnitude(f) ** 2
        self.trapezoid = trapezoid_weights(f)
        self.wb = self.trapezoid * self.wb2
        self.sperling = trapezoid_weights(
            f, settings.sperling_band_hz
        ) * comfort.sperling_weighting_squared(f)
        safety_band = trapezoid_weights(f, settings.safety_band_hz)
        self.moments = np.stack([safety_band, safety_band * f**2, safety_band * f**4])


def ride_indicators(
    result: SpectralResult,
    static_load_n: float,
    settings: IndicatorSettings | None = None,
    weights: IndicatorWeights | None = None,
) -> RideIndicators:
    """The indicators of ``result``; channels it lacks give None / no wheel entry.

    ``weights``: precomputed for ``result.frequencies_hz`` and ``settings`` (built here
    if not given).
    """
    settings = settings or IndicatorSettings()
    if weights is None or weights.frequencies_hz is not result.frequencies_hz:
        weights = IndicatorWeights(result.frequencies_hz, settings)
    wb = a95 = nmv = wz = None
    if "body_acc" in result.channels:
        psd = result.psd("body_acc")
        mean_square = float(weights.wb @ psd)
        wb = math.sqrt(mean_square)
        squared = float(weights.trapezoid @ (weights.wb2 * psd) ** 2)
        a95, nmv = comfort.mean_comfort_from_integrals(
            mean_square, squared, settings.comfort_interval_s
        )
        wz = comfort.sperling_from_weighted_rms(math.sqrt(float(weights.sperling @ psd)))
    names = [name for name in WHEEL_FORCE_CHANNELS if name in result.channels]
    wheels = {}
    if names:
        forces = np.stack([result.psd(name) for name in names], axis=1)
        m0, m2, m4 = weights.moments @ forces
        statistics = safety.wheel_load_statistics_from_moments(
            m0,
            m2,
            m4,
            static_load_n,
            settings.window_s,
            settings.unloading_limit,
            settings.safety_band_hz,
        )
        wheels = dict(zip(names, statistics, strict=True))
    return RideIndicators(wb, a95, nmv, wz, wheels)


def format_indicators(indicators: RideIndicators) -> str:
    """A few text lines for a terminal."""
    lines = []
    if indicators.wb_rms_mps2 is not None:
        lines.append(
            f"comfort: Wb rms {indicators.wb_rms_mps2:.4g} m/s^2, a_ZP95 "
            f"{indicators.a_zp95_mps2:.4g} m/s^2, N_MV (vertical) {indicators.n_mv_vertical:.3g} "
            f"({comfort.comfort_grade(indicators.n_mv_vertical)}), Sperling Wz "
            f"{indicators.sperling_wz:.3g} ({comfort.sperling_grade(indicators.sperling_wz)})"
        )
    for name, w in indicators.wheels.items():
        lines.append(
            f"safety {name} ({w.band_hz[0]:g}-{w.band_hz[1]:g} Hz): dP/P0 rms "
            f"{w.ratio_rms:.3f}, expected peak in {w.window_s:g} s {w.ratio_expected_peak:.3f} "
            f"(limit {w.limit_ratio:g}, P(exceed) "
            f"{w.limit_exceedance_probability:.2g}), nu0 {w.zero_upcrossing_hz:.1f} Hz"
        )
    return "\n".join(lines)
