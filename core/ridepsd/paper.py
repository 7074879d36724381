"""The paper's published numbers and the comparison of ridepsd against them.

Case of every published number: 100 km/h, FRA class 6 with the Chinese short-wave
spectrum below 1 m wavelength (``fra6``), band 0.5-2000 Hz, m = 20.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .fixed import fixed_transfer_functions, predict_fixed
from .params import ModelParameters
from .spectra import spectrum_by_name

__all__ = ["PAPER_CASE", "PaperRow", "compare_fixed_model", "format_rows"]

PAPER_CASE = {"speed_mps": 100.0 / 3.6, "spectrum": "fra6", "band_hz": (0.5, 2000.0), "m": 20}

# Section 6.2, fixed-vehicle model: (channel, search band Hz, published peak, tolerance).
FIXED_PEAKS = {
    "A body_acc PSD peak (m^2/s^4/Hz)": ("body_acc", (0.5, 10.0), 1.614036e-2, 0.01),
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


@dataclass(frozen=True)
class PaperRow:
    """One compared quantity: published value, ridepsd value, relative error, tolerance."""

    quantity: str
    paper: float
    ours: float
    tolerance: float
    frequency_hz: float | None = None

    @property
    def error(self) -> float:
        """Relative error (ours - paper) / paper."""
        return (self.ours - self.paper) / self.paper

    @property
    def within(self) -> bool:
        """True when |error| <= tolerance."""
        return abs(self.error) <= self.tolerance


def _refined_peak(params, channel, band_hz, m, n_points=4001) -> tuple[float, float]:
    """Peak of a channel's PSD on a dense linear grid of the search band (fixed model)."""
    spectrum = spectrum_by_name(PAPER_CASE["spectrum"])
    speed = PAPER_CASE["speed_mps"]
    f = np.linspace(band_hz[0], band_hz[1], n_points)
    psd = np.abs(fixed_transfer_functions(params, speed, f, m=m)[channel]) ** 2
    psd *= spectrum.temporal_psd_per_hz(f, speed)
    i = int(np.argmax(psd))
    return float(f[i]), float(psd[i])


def compare_fixed_model(params: ModelParameters) -> list[PaperRow]:
    """Fixed-vehicle model against the paper's section 6.2 and Table 4 values."""
    m = PAPER_CASE["m"]
    rows = []
    for label, (channel, band, paper, tolerance) in FIXED_PEAKS.items():
        frequency, value = _refined_peak(params, channel, band, m)
        rows.append(PaperRow(label, paper, value, tolerance, frequency))
    result = predict_fixed(
        params, PAPER_CASE["speed_mps"], spectrum_by_name(PAPER_CASE["spectrum"]), m=m
    )
    for label, (channel, paper, tolerance) in FIXED_STDS.items():
        rows.append(PaperRow(label, paper, result.std(channel), tolerance))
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
        lines.append(
            f"| {r.quantity} | {r.paper:.6g} | {r.ours:.6g} | {100 * r.error:+.2f} %{mark} "
            f"| {100 * r.tolerance:.0f} % | {at} |"
        )
    return "\n".join(lines)
