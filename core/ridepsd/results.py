"""Result object of a prediction: per-channel one-sided per-Hz PSDs and standard deviations."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ridepsd.grids import integrate_psd
from ridepsd.model.channels import channel
from ridepsd.model.spectra import TrackSpectrum

__all__ = [
    "ChannelSpectrum",
    "PeriodStd",
    "SpectralResult",
    "UnitSpectrumResponse",
    "period_channel_spectra",
    "pyplot",
]


def pyplot(headless: bool):
    """matplotlib.pyplot (the ``plot`` extra); the Agg backend when writing files."""
    try:
        import matplotlib

        if headless:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError("plotting needs matplotlib: pip install 'ridepsd[plot]'") from error
    return plt


@dataclass(frozen=True)
class PeriodStd:
    """Standard deviation of a moving-model channel over the sleeper period, in the
    channel's unit: ``mean`` (root of the period-mean variance), ``min``, ``max``."""

    mean: float
    min: float
    max: float

    def to_dict(self) -> dict[str, float]:
        """``{"mean": ..., "min": ..., "max": ...}`` (the JSON form)."""
        return {"mean": self.mean, "min": self.min, "max": self.max}


@dataclass(frozen=True)
class ChannelSpectrum:
    """One channel's response.

    Attributes
    ----------
    name, unit : str
        Channel name and SI unit of the quantity (the PSD is in unit²/Hz).
    psd_per_hz : ndarray, (n_freq,)
        One-sided PSD per Hz on the result's frequency grid.
    std : float
        Standard deviation, the root of the integral of ``psd_per_hz`` over the band
        (for the moving model: at t = 0, wheel 1 above a sleeper).
    period_std : PeriodStd, optional
        Moving model only: mean (root of the period-mean variance), min and max.
    """

    name: str
    unit: str
    psd_per_hz: np.ndarray
    std: float
    period_std: PeriodStd | None = None


def period_channel_spectra(
    channels: tuple[str, ...], psd_t0: np.ndarray, variance: np.ndarray
) -> dict[str, ChannelSpectrum]:
    """Channel results of the moving model from the PSD at t = 0 and the variances.

    ``psd_t0`` (n_channels, n_freq); ``variance`` (K + 1, n_channels) at the instants
    0..T of the sleeper period. The period mean is the trapezoid rule over [0, T]: exact
    for periodic channels, and right for those that jump at t = T (the sleeper and
    ballast of the current bay), whose two one-sided values both enter.
    """
    weights = np.ones(variance.shape[0])
    weights[[0, -1]] = 0.5
    weights /= weights.sum()
    # every channel at once (one pass per statistic), then plain floats
    stats = np.sqrt(
        np.stack([variance[0], weights @ variance, variance.min(axis=0), variance.max(axis=0)])
    ).T.tolist()
    out = {}
    for c, name in enumerate(channels):
        t0, mean, low, high = stats[c]
        out[name] = ChannelSpectrum(
            name=name,
            unit=channel(name).unit,
            psd_per_hz=psd_t0[c],
            std=t0,
            period_std=PeriodStd(mean=mean, min=low, max=high),
        )
    return out


@dataclass(frozen=True)
class SpectralResult:
    """Predicted response spectra of one (model, speed, spectrum).

    Attributes
    ----------
    model : str
        ``fixed`` or ``moving``.
    speed_mps : float
        Vehicle speed, m/s.
    spectrum : str
        Irregularity spectrum name (``fra6``, ...).
    frequencies_hz : ndarray, (n_freq,)
        Frequency grid, Hz.
    input_psd_per_hz : ndarray, (n_freq,)
        One-sided per-Hz PSD of the irregularity seen at ``speed_mps``, m²/Hz.
    channels : dict of str -> ChannelSpectrum
    settings : dict
        What else defines the result (m, band, ...), for the record.
    indicators : ridepsd.indicators.ride.RideIndicators, optional
        Comfort and running-safety indicators, when computed (attached by the layer
        above, :func:`ridepsd.indicators.ride.ride_indicators`; this module does not
        depend on it).

    Examples
    --------
    >>> import numpy as np
    >>> from ridepsd import default_parameters, predict_fixed, spectrum_by_name
    >>> result = predict_fixed(default_parameters(), 100 / 3.6, spectrum_by_name("fra6"),
    ...                        np.geomspace(0.5, 20.0, 60))
    >>> result.psd("body_acc").shape  # one-sided per Hz on the grid, (m/s^2)^2/Hz
    (60,)
    >>> sorted(result.to_dict())[:4]
    ['channels', 'frequencies_hz', 'input_psd_per_hz', 'model']
    """

    model: str
    speed_mps: float
    spectrum: str
    frequencies_hz: np.ndarray
    input_psd_per_hz: np.ndarray
    channels: dict[str, ChannelSpectrum]
    settings: dict = field(default_factory=dict)
    indicators: object | None = None

    def psd(self, name: str) -> np.ndarray:
        """One-sided per-Hz PSD of channel ``name`` (unit²/Hz)."""
        return self._channel(name).psd_per_hz

    def std(self, name: str) -> float:
        """Standard deviation of channel ``name`` over the band (SI unit of the channel)."""
        return self._channel(name).std

    def peak(self, name: str, f_lo_hz: float = 0.0, f_hi_hz: float = np.inf) -> tuple[float, float]:
        """(frequency Hz, PSD value) of the largest PSD value of ``name`` in [f_lo, f_hi]."""
        psd = self.psd(name)
        inside = (self.frequencies_hz >= f_lo_hz) & (self.frequencies_hz <= f_hi_hz)
        if not inside.any():
            raise ValueError(f"no grid frequency in [{f_lo_hz}, {f_hi_hz}] Hz")
        index = np.flatnonzero(inside)[np.argmax(psd[inside])]
        return float(self.frequencies_hz[index]), float(psd[index])

    def _channel(self, name: str) -> ChannelSpectrum:
        if name not in self.channels:
            channel(name)  # raises with the list of known names if unknown
            raise ValueError(f"channel {name!r} was not computed; have: {', '.join(self.channels)}")
        return self.channels[name]

    def to_dict(self) -> dict:
        """JSON-ready dict: ``frequencies_hz`` and, per channel, ``unit``, ``psd``, ``std``."""
        return {
            "model": self.model,
            "speed_mps": self.speed_mps,
            "speed_kmh": self.speed_mps * 3.6,
            "spectrum": self.spectrum,
            "settings": self.settings,
            "frequencies_hz": self.frequencies_hz.tolist(),
            "input_psd_per_hz": self.input_psd_per_hz.tolist(),
            "channels": {
                name: {
                    "unit": c.unit,
                    "psd_unit": channel(name).psd_unit,
                    "psd": c.psd_per_hz.tolist(),
                    "std": c.std,
                    **({"period_std": c.period_std.to_dict()} if c.period_std else {}),
                }
                for name, c in self.channels.items()
            },
            **({"indicators": self.indicators.to_dict()} if self.indicators else {}),
        }

    def write_json(self, path: str | Path) -> None:
        """Write :meth:`to_dict` as JSON to ``path``."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1))

    def plot(self, channels: list[str] | None = None, path: str | Path | None = None):
        """Log-log PSD plot, one panel per channel; saved to ``path`` if given.

        Needs matplotlib (the ``plot`` extra). Returns the matplotlib Figure.
        """
        plt = pyplot(headless=path is not None)
        names = list(channels) if channels else list(self.channels)
        cols = 2 if len(names) > 1 else 1
        rows = -(-len(names) // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(6.0 * cols, 2.8 * rows), squeeze=False)
        for ax, name in zip(axes.ravel(), names, strict=False):
            c = self._channel(name)
            ax.loglog(self.frequencies_hz, c.psd_per_hz, lw=1.0)
            ax.set_title(f"{name}: std {c.std:.4g} {c.unit}", fontsize=9)
            ax.set_xlabel("frequency (Hz)")
            ax.set_ylabel(f"PSD ({channel(name).psd_unit})")
            ax.grid(True, which="both", lw=0.3)
        for ax in axes.ravel()[len(names) :]:
            ax.set_visible(False)
        fig.suptitle(
            f"{self.model} model, {self.speed_mps * 3.6:.0f} km/h, spectrum {self.spectrum}",
            fontsize=10,
        )
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=120)
        return fig


@dataclass(frozen=True)
class UnitSpectrumResponse:
    """|pseudo-response|² per unit input PSD over the period, for one speed.

    Attributes
    ----------
    speed_mps : float
    frequencies_hz : ndarray, (n_freq,)
    channels : tuple of str
    sample_times_s : ndarray, (K + 1,)
        Instants 0..T of the period, uniformly spaced (t = 0: wheel 1 above a sleeper;
        t = T: the left limit, before the next sleeper is reached).
    gain : ndarray, (K + 1, n_channels, n_freq)
        Output PSD per unit input PSD (both one-sided, per Hz), unit²/m².
    """

    speed_mps: float
    frequencies_hz: np.ndarray
    channels: tuple[str, ...]
    sample_times_s: np.ndarray
    gain: np.ndarray

    def to_result(self, spectrum: TrackSpectrum, settings: dict | None = None) -> SpectralResult:
        """PSDs (t = 0) and standard deviations (t = 0, period mean/min/max) for a spectrum."""
        input_psd = spectrum.temporal_psd_per_hz(self.frequencies_hz, self.speed_mps)
        psd_over_period = self.gain * input_psd  # eq. 59
        variance = integrate_psd(psd_over_period, self.frequencies_hz)  # (K + 1, n_channels)
        spectra = period_channel_spectra(self.channels, psd_over_period[0], variance)
        return SpectralResult(
            model="moving",
            speed_mps=self.speed_mps,
            spectrum=spectrum.name,
            frequencies_hz=self.frequencies_hz,
            input_psd_per_hz=input_psd,
            channels=spectra,
            settings=dict(settings or {}),
        )
