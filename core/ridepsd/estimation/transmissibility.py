"""The transmissibility of two channels as a function of the vehicle's parameters.

One irregularity drives every channel, so the cross-spectrum of two of them gives their
transmissibility T = H_y / H_x with the roughness cancelled: the bogie (x) and the car
body (y) give the secondary suspension's. A section keeps the pair's Welch spectra
(:class:`~ridepsd.estimation.spectra.CrossSpectrum`); over sections of one bin grid:

- **estimate**: T^ = G_xy / G_xx of the sections' spectra, each section weighted by the
  inverse of its x level (the roughness changes between sections, and a plain sum would
  let the roughest decide, its residual scaling with it) and the known white noise of x
  taken out of G_xx (H1 reads low by it where x is quiet);
- **error**: complex Gaussian with variance G_yy (1 - gamma²) / ((n - 1) G_xx), gamma²
  the *measured* coherence and n the effective number of segments (Bendat and Piersol,
  Random Data, ch. 9): a bin the model does not explain (a car-body null, an input the
  pair does not share, noise) has low coherence and weighs little, from the data alone;
- **model**: the fixed-vehicle model's T at each Welch bin, both spectra smoothed by the
  Hann window's kernel as a Welch estimate is: the bogies' 17.5 m lag decorrelates a
  100 m segment's spectra, and the kernel carries that into the expected T. With
  :func:`~ridepsd.solvers.fixed.wheel_input_transfer` (speed independent, on the log
  grid of :class:`~ridepsd.estimation.parametric.TransferGrid`) and the wheels' delays:
  H_c(f) = T_c(f) . E(f) (eq. 30);
- **likelihood**: -ln L = sum over bins |T^ - T(x)|² / var (+ const).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ridepsd.estimation.spectra import KERNEL_BINS, OVERSAMPLE, CrossSpectrum, window_transform
from ridepsd.model.geometry import wheel_positions

__all__ = [
    "MIN_PAIR_SEGMENTS",
    "TRANSMISSIBILITY_BAND_HZ",
    "PairGroup",
    "PairModel",
    "effective_segments",
    "pair_groups",
    "pair_nll",
    "pooled_transmissibility",
]

# the bins the secondary suspension's transmissibility is fitted on: from the car body's
# lowest band up to where the car body's response has faded into its noise
TRANSMISSIBILITY_BAND_HZ = (0.5, 10.0)
# Hann, half overlap: neighbouring segments' periodograms correlate 0.167 (squared
# 0.028); K segments count as K / (1 + 2 * 0.028 (1 - 1 / K))
_HANN_OVERLAP_RHO2 = 0.0278


def effective_segments(k: int) -> float:
    """The number of independent segments ``k`` half-overlapping Hann segments count
    as (neighbours' periodograms correlate 0.167)."""
    return k / (1.0 + 2.0 * _HANN_OVERLAP_RHO2 * (1.0 - 1.0 / k))


def pair_nll(t_hat, variance, model, segments: int) -> np.ndarray:
    """-ln L of the model's T ``model`` (..., n) against T^ and its estimated variance
    (n,) from ``segments`` pooled segments, summed over the bins.

    The variance is itself estimated from the segments (the measured coherence), so
    s = |T^ - T|² / var follows F(2, 2 (n - 1)) rather than the exponential law of a
    known variance (Bendat and Piersol, the frequency response's confidence region):
    -ln L = (1 + m / 2) ln(1 + 2 s / m) per bin, m = 2 (n - 1), which is s for many
    segments and keeps a window of few from reading its scatter as a change."""
    m = 2.0 * (effective_segments(segments) - 1.0)
    s = np.abs(t_hat - model) ** 2 / variance
    return np.sum((1.0 + m / 2.0) * np.log1p(2.0 * s / m), axis=-1)


def _bins(cross: CrossSpectrum) -> np.ndarray:
    lo, hi = TRANSMISSIBILITY_BAND_HZ
    f = cross.frequencies_hz
    return np.flatnonzero((f >= lo) & (f <= hi))


@dataclass(frozen=True)
class PairModel:
    """One section's transmissibility bins as functions of the parameters.

    Built from the section's :class:`CrossSpectrum` and a
    :class:`~ridepsd.estimation.parametric.TransferGrid` holding both channels;
    :meth:`values` gives the model's T at the bins for one parameter set.
    """

    cross: CrossSpectrum
    bins: np.ndarray  # (n,) Welch bin indices within TRANSMISSIBILITY_BAND_HZ
    lower: np.ndarray  # (n_fine,) log-grid index below each fine point
    frac: np.ndarray  # (n_fine,) its interpolation weight on the next grid point
    phase: np.ndarray  # (n_fine, 4) the wheels' delays E_i at the fine points
    psd: np.ndarray  # (n_fine,) the input's spectrum (the ratio does not need its scale)
    rows: np.ndarray  # (n, 65) fine-point index of each bin's kernel
    kernel: np.ndarray  # (65,) |W|² of the Hann window at the fine offsets

    @classmethod
    def build(cls, cross: CrossSpectrum, transfer, track) -> PairModel | None:
        """None when the section has no bin in the band."""
        bins = _bins(cross)
        if bins.size == 0:
            return None
        df = cross.sample_rate_hz / cross.nperseg
        half = KERNEL_BINS * OVERSAMPLE
        m = np.arange(OVERSAMPLE * bins[0] - half, OVERSAMPLE * bins[-1] + half + 1)
        fine = np.maximum(m * df / OVERSAMPLE, transfer.frequencies_hz[0])
        grid = transfer.frequencies_hz
        position = np.interp(np.log(fine), np.log(grid), np.arange(grid.size))
        lower = np.minimum(np.floor(position).astype(int), grid.size - 2)
        lags = wheel_positions(transfer.base).time_lags_s(cross.speed_mps)
        parts = track.temporal_parts_per_hz(fine, cross.speed_mps)
        rows = (OVERSAMPLE * (bins - bins[0]))[:, None] + np.arange(2 * half + 1)[None, :]
        return cls(
            cross=cross,
            bins=bins,
            lower=lower,
            frac=position - lower,
            phase=np.exp(-2j * np.pi * fine[:, None] * lags[None, :]),
            psd=parts["long"] + parts["short"],
            rows=rows,
            kernel=np.abs(window_transform(cross.nperseg)) ** 2,
        )

    def _response(self, t: np.ndarray) -> np.ndarray:
        """H = T . E at the fine points from T (n_grid, 4) on the log grid."""
        at = t[self.lower] * (1.0 - self.frac)[:, None] + t[self.lower + 1] * self.frac[:, None]
        return np.sum(at * self.phase, axis=1)

    def values(self, transfers: dict) -> np.ndarray:
        """The model's expected T^ (n,) complex for one parameter set's transfers
        ({channel: (n_grid, 4) complex}, :meth:`TransferGrid.transfers`)."""
        hx = self._response(transfers[self.cross.x])
        hy = self._response(transfers[self.cross.y])
        gxy = (np.conj(hx) * hy * self.psd)[self.rows] @ self.kernel
        gxx = (np.abs(hx) ** 2 * self.psd)[self.rows] @ self.kernel
        return np.divide(gxy, gxx, out=np.zeros_like(gxy), where=gxx > 0)


def pooled_transmissibility(crosses: list, noise_x: float) -> tuple[np.ndarray, np.ndarray]:
    """T^ and its complex variance at the band's bins from sections' spectra of one bin
    grid (a list of :class:`CrossSpectrum` with equal ``nperseg`` and sample rate).

    Examples
    --------
    >>> import numpy as np
    >>> from ridepsd.estimation.spectra import SectionOptions, cross_spectrum
    >>> rng = np.random.default_rng(2)
    >>> options = SectionOptions(transmissibility_segment_m=100.0)  # 3 segments each
    >>> sections = []
    >>> for _ in range(5):  # y = 0.5 x + noise: T = 0.5, coherence 0.96
    ...     x = rng.normal(size=20480)
    ...     y = 0.5 * x + 0.1 * rng.normal(size=x.size)
    ...     speed = np.full(x.size, 20.0)
    ...     sections.append(cross_spectrum(("x", "y"), x, y, speed, 2048.0, options))
    >>> t, var = pooled_transmissibility(sections, noise_x=0.0)
    >>> z = np.abs(t - 0.5) ** 2 / var  # complex: exponential with mean 1
    >>> bool(0.7 < z.mean() < 1.3)
    True
    """
    bins = _bins(crosses[0])
    k = sum(c.segments for c in crosses)
    weights = [1.0 / np.mean(c.gxx[bins]) for c in crosses]
    gxx_all = sum(w * c.segments * c.gxx[bins] for w, c in zip(weights, crosses, strict=True))
    noise = sum(w * c.segments * noise_x for w, c in zip(weights, crosses, strict=True))
    gxx = np.maximum(gxx_all - noise, 0.05 * gxx_all)
    gyy = sum(w * c.segments * c.gyy[bins] for w, c in zip(weights, crosses, strict=True))
    gxy = sum(w * c.segments * c.gxy[bins] for w, c in zip(weights, crosses, strict=True))
    n = effective_segments(k)
    residual = np.maximum(gyy * gxx - np.abs(gxy) ** 2, 1e-12 * gyy * gxx)
    return gxy / gxx, residual / (max(n - 1.0, 1.0) * gxx**2)


# fewest segments of one bin grid a transmissibility is estimated from: the residual's
# variance comes from the segments themselves (one segment is coherent by itself)
MIN_PAIR_SEGMENTS = 4


@dataclass(frozen=True)
class PairGroup:
    """The sections of one pair and bin grid pooled: T^ (n,) complex and its variance
    (n,) (:func:`pooled_transmissibility`) with the sections' :class:`PairModel`, whose
    mean is the group's expected T^."""

    members: tuple
    t_hat: np.ndarray
    variance: np.ndarray

    def expected(self, transfers: dict) -> np.ndarray:
        """The model's T^ (n,) complex for one parameter set's transfers."""
        return np.mean([m.values(transfers) for m in self.members], axis=0)

    def residual(self, transfers: dict) -> np.ndarray:
        """(2 n,) real: Re and Im of (T^ - T) over their standard deviation, so that
        -ln L = residual @ residual / 2 (+ const)."""
        r = (self.t_hat - self.expected(transfers)) / np.sqrt(0.5 * self.variance)
        return np.concatenate([r.real, r.imag])


def pair_groups(sections, transfer, track, noise_psd: dict) -> list:
    """The :class:`PairGroup` of every pair and bin grid among ``sections``' cross-spectra
    (:attr:`~ridepsd.estimation.spectra.SectionSpectra.cross`) whose channels
    ``transfer`` holds and that have at least :data:`MIN_PAIR_SEGMENTS` segments."""
    found: dict = {}
    for section in sections:
        for (x, y), cross in section.cross.items():
            if x not in transfer.channels or y not in transfer.channels:
                continue
            model = PairModel.build(cross, transfer, track)
            if model is not None:
                key = (x, y, cross.nperseg, cross.sample_rate_hz)
                found.setdefault(key, []).append(model)
    groups = []
    for (x, _, _, _), members in found.items():
        if sum(m.cross.segments for m in members) < MIN_PAIR_SEGMENTS:
            continue
        t_hat, variance = pooled_transmissibility(
            [m.cross for m in members], float(noise_psd.get(x, 0.0))
        )
        groups.append(PairGroup(tuple(members), t_hat, variance))
    return groups
