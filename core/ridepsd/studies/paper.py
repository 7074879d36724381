"""The paper's published numbers and the comparison of ridepsd against them.

Case of every published number: 100 km/h, FRA class 6 with the Chinese short-wave
spectrum below 1 m wavelength (``fra6``), band 0.5-2000 Hz, m = 20.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ridepsd.grids import frequency_grid
from ridepsd.model.params import ModelParameters
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.solvers.fixed import fixed_transfer_functions, predict_fixed
from ridepsd.solvers.pem import moving_period_matrices, unit_spectrum_response

__all__ = [
    "PAPER_CASE",
    "PaperRow",
    "compare_fixed_model",
    "compare_moving_model",
    "format_rows",
]

PAPER_CASE = {"speed_mps": 100.0 / 3.6, "spectrum": "fra6", "band_hz": (0.5, 2000.0), "m": 20}

FIXED_PEAKS_A_BAND = (0.5, 10.0)
# Section 6.2, fixed-vehicle model: (channel, search band Hz, published peak, tolerance).
FIXED_PEAKS = {
    "A body_acc PSD peak (m^2/s^4/Hz)": ("body_acc", FIXED_PEAKS_A_BAND, 1.614036e-2, 0.01),
    "B wheel1_force PSD peak (N^2/Hz)": ("wheel1_force", (20.0, 200.0), 4.055e7, 0.01),
    "C wheel2_force PSD peak (N^2/Hz)": ("wheel2_force", (20.0, 200.0), 3.1681e7, 0.05),
    "D sleeper1_acc PSD peak 48-55 Hz (m^2/s^4/Hz)": ("sleeper1_acc", (48.0, 55.0), 39.5725, 0.01),
}
# Table 4 ("the proposed method"), which section 6.2 shows the fixed model matches for the
# vehicle; the tolerances are those the fixed model is held to.
FIXED_STDS = {
    "body_acc std (m/s^2)": ("body_acc", 0.1126, 0.01),
    "bogie1_acc std (m/s^2)": ("bogie1_acc", 0.4388, 0.02),
    "sleeper1_acc std (m/s^2)": ("sleeper1_acc", 38.738, 0.03),
}
TABLE4_WHEEL_FORCE_STD_N = 26189.0

# Section 6.2, moving-vehicle model peaks: (channel, band Hz, published, tolerance).
MOVING_PEAKS = {
    "B wheel1_force PSD peak (N^2/Hz)": ("wheel1_force", (20.0, 200.0), 4.1143e7, 0.06),
    "C wheel2_force PSD peak (N^2/Hz)": ("wheel2_force", (20.0, 200.0), 1.5451e7, 0.10),
    "E sleeper1_acc PSD peak 48-55 Hz (m^2/s^4/Hz)": ("sleeper1_acc", (48.0, 55.0), 52.4057, 0.05),
}
# Table 4, "the proposed method" (t = 0, wheel 1 above a sleeper).
MOVING_STDS = {
    "body_acc std (m/s^2)": ("body_acc", 0.1126, 0.03),
    "bogie1_acc std (m/s^2)": ("bogie1_acc", 0.4388, 0.03),
    "sleeper1_acc std (m/s^2)": ("sleeper1_acc", 38.738, 0.03),
    "ballast1_acc std (m/s^2)": ("ballast1_acc", 20.315, 0.03),
}


@dataclass(frozen=True)
class PaperRow:
    """One compared quantity: published value, ridepsd value, relative error, tolerance."""

    quantity: str
    paper: float
    ours: float
    tolerance: float | None
    frequency_hz: float | None = None

    @property
    def error(self) -> float:
        """Relative error (ours - paper) / paper."""
        return (self.ours - self.paper) / self.paper

    @property
    def within(self) -> bool:
        """True when |error| <= tolerance (always true for a reported-only row)."""
        return self.tolerance is None or abs(self.error) <= self.tolerance


def _dense_peak(gain, band_hz, n_points=4001) -> tuple[float, float]:
    """Peak of |H|² S_r on a dense linear grid of the band; ``gain(f)`` gives |H(f)|²."""
    spectrum = spectrum_by_name(PAPER_CASE["spectrum"])
    f = np.linspace(band_hz[0], band_hz[1], n_points)
    psd = gain(f) * spectrum.temporal_psd_per_hz(f, PAPER_CASE["speed_mps"])
    i = int(np.argmax(psd))
    return float(f[i]), float(psd[i])


def _fixed_gain(params, channel):
    speed, m = PAPER_CASE["speed_mps"], PAPER_CASE["m"]
    return lambda f: np.abs(fixed_transfer_functions(params, speed, f, m=m)[channel]) ** 2


def compare_fixed_model(params: ModelParameters) -> list[PaperRow]:
    """Fixed-vehicle model against the paper's section 6.2 and Table 4 values."""
    m = PAPER_CASE["m"]
    rows = []
    for label, (channel, band, paper, tolerance) in FIXED_PEAKS.items():
        frequency, value = _dense_peak(_fixed_gain(params, channel), band)
        rows.append(PaperRow(label, paper, value, tolerance, frequency))
    result = predict_fixed(
        params, PAPER_CASE["speed_mps"], spectrum_by_name(PAPER_CASE["spectrum"]), m=m
    )
    for label, (channel, paper, tolerance) in FIXED_STDS.items():
        rows.append(PaperRow(label, paper, result.std(channel), tolerance))
    return rows


def compare_moving_model(params: ModelParameters) -> list[PaperRow]:
    """Moving-vehicle model (t = 0) against Table 4 and the section 6.2 peaks.

    Includes peak A against the fixed model (paper: 0.0021 % apart) and the Table 4
    wheel-force std as a reported-only row (not reproduced by this model; docs/design.md).
    """
    speed, m = PAPER_CASE["speed_mps"], PAPER_CASE["m"]
    spectrum = spectrum_by_name(PAPER_CASE["spectrum"])
    matrices = moving_period_matrices(params, speed, PAPER_CASE["band_hz"][1], m=m)

    def moving_gain(channel):
        index = matrices.channels.index(channel)
        return lambda f: unit_spectrum_response(matrices, f).gain[0, index]

    rows = []
    _, a_fixed = _dense_peak(_fixed_gain(params, "body_acc"), FIXED_PEAKS_A_BAND)
    f_moving, a_moving = _dense_peak(moving_gain("body_acc"), FIXED_PEAKS_A_BAND)
    rows.append(
        PaperRow("A body_acc peak, moving vs fixed model", a_fixed, a_moving, 0.0005, f_moving)
    )
    for label, (channel, band, paper, tolerance) in MOVING_PEAKS.items():
        frequency, value = _dense_peak(moving_gain(channel), band)
        rows.append(PaperRow(label, paper, value, tolerance, frequency))
    grid = frequency_grid(
        *PAPER_CASE["band_hz"],
        speed_mps=speed,
        sleeper_spacing_m=params.track.sleeper_spacing_m,
        discontinuities_hz=spectrum.switch_frequencies_hz(speed),
    )
    result = unit_spectrum_response(matrices, grid).to_result(spectrum)
    for label, (channel, paper, tolerance) in MOVING_STDS.items():
        rows.append(PaperRow(label, paper, result.std(channel), tolerance))
    rows.append(
        PaperRow(
            "wheel1_force std (N), reported only",
            TABLE4_WHEEL_FORCE_STD_N,
            result.std("wheel1_force"),
            None,
        )
    )
    return rows


def format_rows(rows: list[PaperRow]) -> str:
    """Markdown table: quantity, paper, ours, error, tolerance, peak frequency."""
    lines = [
        "| quantity | paper | ridepsd | error | tolerance | at (Hz) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        at = f"{r.frequency_hz:.3f}" if r.frequency_hz is not None else ""
        mark = "" if r.within else " **out**"
        tolerance = "reported" if r.tolerance is None else f"{100 * r.tolerance:g} %"
        lines.append(
            f"| {r.quantity} | {r.paper:.6g} | {r.ours:.6g} | {100 * r.error:+.3f} %{mark} "
            f"| {tolerance} | {at} |"
        )
    return "\n".join(lines)
