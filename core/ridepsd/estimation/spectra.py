"""Welch spectra of measured channels, section by section of track.

A record is cut into **sections of track distance** (default 200 m, from the integrated
speed). In each section every channel gets a Welch estimate: Hann segments with 50 %
overlap whose length is a fixed track length (``segment_length_m``, so the wavelength
resolution is the same at every speed: N = fs L_seg / v samples), computed with
:func:`scipy.signal.spectrogram`. A segment is discarded, and counted, when it holds a
bad sample (NaN: gaps, non-finite, saturated, stalled; :mod:`ridepsd.estimation.records`)
or when the speed inside it leaves +-5 % of its mean; a channel with fewer than
``min_segments`` good segments is dropped from the section.

**Statistics of a Welch estimate** (:class:`WelchCovariance`). For a Gaussian signal of
one-sided PSD S, the DFT of segment a at bin i, X_a(i), is complex Gaussian, and the
periodograms of two bins of two segments have the covariance |C(i, j; tau)|², with

    C(i, j; tau) = int S(f) W(f - f_i) conj(W(f - f_j)) exp(i 2 pi f tau) df,

W the Hann window's transform (normalised: int |W|² df = 1) and tau the time between
the segments' starts. C(i, i; 0) is the expected Welch value (the PSD smoothed by the
window). Summed over the good segment pairs, this gives the covariance of any band means
(:meth:`WelchCovariance.band_covariance`), for the model's spectrum, not for white noise:
a vehicle's spectra carry fringes finer than a Welch bin (the bogie centres 18 m apart
repeat the input 18 m / v later), which correlate bins and even segments that do not
overlap — computed as if white, the variance of a car-body band estimate came out 10-60 %
too small. C is evaluated on a grid 8 times finer than the bins, within +-4 bins (the
Hann main lobe is +-2), for segment lags up to :data:`MAX_LAG` half-segments.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import scipy.signal

from ridepsd.estimation.records import MeasuredRecord
from ridepsd.model.channels import CAR_BODY_CHANNELS

__all__ = [
    "CrossSpectrum",
    "SectionOptions",
    "SectionSpectra",
    "WelchCovariance",
    "WelchSpectrum",
    "bin_resolved_bands",
    "channel_spectrum",
    "cross_spectrum",
    "fractional_octave_bands",
    "section_spectra",
    "window_transform",
]

# segment length per channel (m of track): the car body's content lies below ~10 Hz
# car-body sensors (centre and above the pivots) see the slow car-body modes: longer segments
DEFAULT_SEGMENT_LENGTH_M = dict.fromkeys(CAR_BODY_CHANNELS, 50.0)
FALLBACK_SEGMENT_LENGTH_M = 25.0
# channel pairs (x, y) whose cross-spectrum a section keeps: the secondary suspension's
# transmissibility, the car body seen from the bogie
DEFAULT_TRANSMISSIBILITY_PAIRS = (("bogie1_acc", "body_acc"),)


@dataclass(frozen=True)
class SectionOptions:
    """How a record is cut into sections and segments.

    Attributes
    ----------
    section_length_m : float
        Track length of a section, m.
    segment_length_m : dict of str -> float
        Welch segment length per channel, m of track (others: 25 m).
    max_speed_change : float
        A segment whose speed leaves ``(1 +- max_speed_change)`` times its mean is discarded.
    min_segments : int
        A channel with fewer good segments in a section is dropped from it.
    min_speed_mps : float
        Sections slower than this (standstill) are skipped.
    transmissibility_pairs : tuple of (str, str)
        Channel pairs (x, y) whose cross-spectrum each section keeps
        (:class:`CrossSpectrum`), when both are recorded.
    transmissibility_segment_m : float or None
        Their common Welch segment, m of track; None (default): 0.95 of a section, one
        Hann segment per section that a window pools with its neighbours'. A segment that
        long resolves the car body's bounce at speed (bins 0.26 Hz apart at 180 km/h,
        against a half-power width 2 zeta f of about 0.4 Hz near 1 Hz; 100 m segments
        smear it over two bins there, and a stiffer secondary spring went unseen above
        110 km/h).
    """

    section_length_m: float = 200.0
    segment_length_m: dict = field(default_factory=lambda: dict(DEFAULT_SEGMENT_LENGTH_M))
    max_speed_change: float = 0.05
    min_segments: int = 4
    min_speed_mps: float = 2.0
    transmissibility_pairs: tuple = DEFAULT_TRANSMISSIBILITY_PAIRS
    transmissibility_segment_m: float | None = None

    def __post_init__(self):
        if not self.section_length_m > 0:
            raise ValueError(f"section_length_m = {self.section_length_m!r}: need > 0")
        if not 0 < self.max_speed_change < 1:
            raise ValueError(f"max_speed_change = {self.max_speed_change!r}: need 0..1")
        if self.min_segments < 1:
            raise ValueError(f"min_segments = {self.min_segments!r}: need >= 1")
        if self.transmissibility_segment_m is not None and not self.transmissibility_segment_m > 0:
            raise ValueError(
                f"transmissibility_segment_m = {self.transmissibility_segment_m!r}: need > 0"
            )

    def segment_m(self, name: str) -> float:
        """Welch segment length of channel ``name``, m."""
        return float(self.segment_length_m.get(name, FALLBACK_SEGMENT_LENGTH_M))


@dataclass(frozen=True)
class WelchSpectrum:
    """One channel's Welch estimate in one section.

    Attributes
    ----------
    channel : str
    frequencies_hz : ndarray, (n_bins,)
    psd : ndarray, (n_bins,)
        One-sided PSD, (m/s²)²/Hz.
    segments : int
        Good segments averaged (K).
    lag_pairs : tuple of int
        Pairs of good segments 1, 2, ..., :data:`MAX_LAG` half-segments apart.
    nperseg : int
        Segment length N, samples.
    sample_rate_hz : float
    speed_mps : float
        Mean speed over the good segments, m/s.
    """

    channel: str
    frequencies_hz: np.ndarray
    psd: np.ndarray
    segments: int
    lag_pairs: tuple
    nperseg: int
    sample_rate_hz: float
    speed_mps: float

    @property
    def resolution_hz(self) -> float:
        return self.sample_rate_hz / self.nperseg

    def fine_frequencies_hz(self, last_bin: int) -> np.ndarray:
        """The grid :class:`WelchCovariance` needs the PSD on to cover bins 0..last_bin:
        :data:`OVERSAMPLE` points per bin from -:data:`KERNEL_BINS` bins (f <= 0 there:
        the PSD is taken as 0)."""
        half = KERNEL_BINS * OVERSAMPLE
        m = np.arange(-half, OVERSAMPLE * last_bin + half + 1)
        return m * self.resolution_hz / OVERSAMPLE


MAX_LAG = 6  # segment lags (half segments) whose periodogram covariance is summed
OVERSAMPLE = 8  # fine-grid points per Welch bin
KERNEL_BINS = 4  # half width of the window transform kept, bins


_WINDOWS: dict[int, np.ndarray] = {}


def window_transform(nperseg: int) -> np.ndarray:
    """Hann transform W at k / OVERSAMPLE bins, k = -32..32, normalised sum |W|² = 1."""
    if nperseg not in _WINDOWS:
        w = scipy.signal.get_window("hann", nperseg)
        spectrum = np.fft.fft(w, OVERSAMPLE * nperseg)
        half = KERNEL_BINS * OVERSAMPLE
        kept = np.concatenate([spectrum[-half:], spectrum[: half + 1]])
        _WINDOWS[nperseg] = kept / np.sqrt(np.sum(np.abs(kept) ** 2))
        if len(_WINDOWS) > 256:
            _WINDOWS.pop(next(iter(_WINDOWS)))
    return _WINDOWS[nperseg]


class WelchCovariance:
    """Expected values and covariances of one Welch spectrum's bins, for a PSD that is
    ``theta`` times one part plus another: S = theta S_scaled + S_fixed.

    Parameters
    ----------
    spectrum : WelchSpectrum
        The estimate (its segment length, good segments and their lags).
    scaled, fixed : ndarray
        The two parts of the PSD on :meth:`WelchSpectrum.fine_frequencies_hz`
        (``last_bin``), (m/s²)²/Hz.
    last_bin : int
    noise : float
        The white sensor noise floor included in ``fixed``, (m/s²)²/Hz: the part another
        channel does not share (:meth:`coherent_with`).
    """

    def __init__(self, spectrum: WelchSpectrum, scaled, fixed, last_bin: int, noise: float = 0.0):
        self.spectrum = spectrum
        self.scaled = np.asarray(scaled, dtype=float)
        self.fixed = np.asarray(fixed, dtype=float)
        self.last_bin = int(last_bin)
        self.noise = float(noise)
        self._cross: dict = {}
        w = window_transform(spectrum.nperseg)
        half = KERNEL_BINS * OVERSAMPLE
        k = np.arange(-half, half + 1)
        shifts = np.arange(-2 * KERNEL_BINS, 2 * KERNEL_BINS + 1)  # d = j - i, bins
        lags = np.arange(MAX_LAG + 1)
        # H[k, lag, d] = W_k conj(W_{k - 8 d}) exp(i 2 pi k lag / 16)
        partner = np.zeros((k.size, shifts.size), dtype=complex)
        for col, d in enumerate(shifts):
            other = k - OVERSAMPLE * d
            inside = np.abs(other) <= half
            partner[inside, col] = np.conj(w[other[inside] + half])
        phase = np.exp(2j * np.pi * np.outer(k, lags) / (2 * OVERSAMPLE))
        kernel = (w[:, None, None] * phase[:, :, None] * partner[:, None, :]).reshape(k.size, -1)
        windows = np.lib.stride_tricks.sliding_window_view
        self._c = []
        for part in (scaled, fixed):
            rows = windows(np.asarray(part, dtype=float), k.size)[::OVERSAMPLE][: last_bin + 1]
            self._c.append((rows @ kernel).reshape(-1, lags.size, shifts.size))
        self.expected_scaled = self._c[0][:, 0, 2 * KERNEL_BINS].real
        self.expected_fixed = self._c[1][:, 0, 2 * KERNEL_BINS].real
        counts = np.array([spectrum.segments, *spectrum.lag_pairs], dtype=float)
        self._counts = counts / float(spectrum.segments) ** 2
        self.shifts = shifts
        self._last = None

    def coherent_with(self, other: WelchCovariance) -> WelchCovariance:
        """The statistics between this channel's bins and ``other``'s, on the same bin
        grid, both driven by one irregularity through gains without phase (the
        statistics tier's channels, y_c = irfft(sqrt(G_c) X)): their cross-spectrum is
        sqrt(S_a S_b) of the signal parts, the sensor noise excluded, and its
        :meth:`pair_sums` are Cov(P_a(i), P_b(i + d)). Where the two gains' ratio
        changes across the window's kernel (the lowest bins) the two periodograms weigh
        the input's lines differently and decorrelate; the geometric mean of the two
        channels' own covariances would call them fully coherent there."""
        key = id(other)
        if key not in self._cross or self._cross[key][0] is not other:
            last = min(self.last_bin, other.last_bin)
            n = OVERSAMPLE * last + 2 * KERNEL_BINS * OVERSAMPLE + 1
            signal_a = np.clip(self.fixed[:n] - self.noise, 0.0, None)
            signal_b = np.clip(other.fixed[:n] - other.noise, 0.0, None)
            cross = WelchCovariance(
                self.spectrum,
                np.sqrt(self.scaled[:n] * other.scaled[:n]),
                np.sqrt(signal_a * signal_b),
                last,
            )
            self._cross[key] = (other, cross)
        return self._cross[key][1]

    def expected(self, theta: float) -> np.ndarray:
        """Expected Welch value at every bin 0..last_bin."""
        return theta * self.expected_scaled + self.expected_fixed

    def pair_sums(self, theta: float) -> np.ndarray:
        """T (n_bins, 2 KERNEL_BINS + 1): T[i, d] = Cov(P(i), P(i + d)) of the
        segment-averaged estimate (zero for |d| > 2 KERNEL_BINS)."""
        if self._last is not None and self._last[0] == theta:
            return self._last[1]
        c = theta * self._c[0] + self._c[1]  # (n_bins, lags, d)
        q = np.abs(c) ** 2
        total = self._counts[0] * q[:, 0]
        # a lag-L pair contributes C_L(i, j) and C_L(j, i): the second is stored at (j, -d)
        n = q.shape[0]
        partner = np.arange(n)[:, None] + self.shifts[None, :]  # j = i + d
        inside = (partner >= 0) & (partner < n)
        flipped = q[
            np.clip(partner, 0, n - 1), 1:, self.shifts.size - 1 - np.arange(self.shifts.size)
        ]
        reversed_ = np.where(inside[:, :, None], flipped, 0.0).transpose(0, 2, 1)
        table = total + np.tensordot(q[:, 1:] + reversed_, self._counts[1:], axes=([1], [0]))
        self._last = (theta, table)
        return table


@dataclass(frozen=True)
class CrossSpectrum:
    """Two channels' Welch auto- and cross-spectra in one section, on a common segment.

    Attributes
    ----------
    x, y : str
        The channels; ``gxy`` = E[conj(X) Y], so that ``gxy / gxx`` estimates H_y / H_x.
    frequencies_hz : ndarray, (n_bins,)
    gxx, gyy : ndarray, (n_bins,)
        One-sided PSDs, (m/s²)²/Hz, means over the good segments.
    gxy : ndarray, (n_bins,) complex
        One-sided cross-spectral density, (m/s²)²/Hz.
    segments : int
        Good segments (good in both channels) averaged.
    nperseg : int
    sample_rate_hz, speed_mps : float
    """

    x: str
    y: str
    frequencies_hz: np.ndarray
    gxx: np.ndarray
    gyy: np.ndarray
    gxy: np.ndarray
    segments: int
    nperseg: int
    sample_rate_hz: float
    speed_mps: float


@dataclass(frozen=True)
class SectionSpectra:
    """The Welch spectra of one section of track.

    Attributes
    ----------
    index : int
        Section number along the record (0 = the first full section).
    start_m, end_m : float
        Track distance from the record's first sample, m.
    start_s, end_s : float
        Time of the section's first and last sample, s.
    speed_mps : float
        Mean speed over the section, m/s.
    spectra : dict of str -> WelchSpectrum
        The channels with enough good segments.
    discarded : dict of str -> int
        Segments discarded per ``<channel>:bad_samples`` / ``<channel>:speed_change``, and
        channels dropped (``<channel>:dropped``).
    cross : dict of (str, str) -> CrossSpectrum
        The :attr:`SectionOptions.transmissibility_pairs` recorded, with a good segment.
    """

    index: int
    start_m: float
    end_m: float
    start_s: float
    end_s: float
    speed_mps: float
    spectra: dict
    discarded: dict
    cross: dict = field(default_factory=dict)


def section_spectra(record: MeasuredRecord, options: SectionOptions | None = None):
    """The :class:`SectionSpectra` of every full section of ``record``.

    Examples
    --------
    >>> import numpy as np
    >>> from ridepsd.estimation.records import MeasuredRecord
    >>> rng = np.random.default_rng(0)
    >>> n = 2048 * 41  # 41 s at 20 m/s: 820 m, four full 200 m sections
    >>> record = MeasuredRecord(2048.0, 0.0, np.full(n, 20.0), {"wheel1_acc": rng.normal(size=n)})
    >>> sections = section_spectra(record)
    >>> len(sections), sections[0].spectra["wheel1_acc"].segments
    (4, 15)
    """
    options = options or SectionOptions()
    fs = record.sample_rate_hz
    distance = record.distance_m
    # where the last sample's interval ends; a section short of it by under one sample
    # (the rounding of its sample count) is full
    step = record.speed_mps[-1] / fs
    end = distance[-1] + step
    edges = np.arange(0.0, end + step + 1e-6 * options.section_length_m, options.section_length_m)
    starts = np.searchsorted(distance, edges)
    out = []
    for index, (i0, i1) in enumerate(itertools.pairwise(starts)):
        speed = record.speed_mps[i0:i1]
        if i1 - i0 < 2 or speed.mean() < options.min_speed_mps:
            continue
        spectra, discarded = {}, {}
        for name, values in record.channels.items():
            result = channel_spectrum(name, values[i0:i1], speed, fs, options, discarded)
            if result is not None:
                spectra[name] = result
        cross = {}
        for pair in options.transmissibility_pairs:
            if all(c in record.channels for c in pair):
                x, y = (record.channels[c][i0:i1] for c in pair)
                found = cross_spectrum(pair, x, y, speed, fs, options)
                if found is not None:
                    cross[tuple(pair)] = found
        out.append(
            SectionSpectra(
                index=index,
                start_m=float(edges[index]),
                end_m=float(edges[index + 1]),
                start_s=float(record.start_s + i0 / fs),
                end_s=float(record.start_s + (i1 - 1) / fs),
                speed_mps=float(speed.mean()),
                spectra=spectra,
                discarded=discarded,
                cross=cross,
            )
        )
    return out


def _good_segments(bad: np.ndarray, speed: np.ndarray, nperseg: int, options) -> tuple:
    """(starts, bad, moving) of a section's half-overlapping segments of ``nperseg``."""
    step = nperseg // 2
    n_seg = (bad.size - nperseg) // step + 1 if bad.size >= nperseg else 0
    starts = np.arange(n_seg) * step
    window = np.lib.stride_tricks.sliding_window_view
    if n_seg == 0:
        return starts, np.zeros(0, bool), np.zeros(0, bool)
    bad_segment = window(bad, nperseg)[starts].any(axis=1)
    v = window(speed, nperseg)[starts]
    mean = v.mean(axis=1)
    moving = (v.max(axis=1) > mean * (1 + options.max_speed_change)) | (
        v.min(axis=1) < mean * (1 - options.max_speed_change)
    )
    return starts, bad_segment, moving


def window_mean(speed: np.ndarray, nperseg: int, starts: np.ndarray) -> np.ndarray:
    """Mean speed of each segment (m/s)."""
    return np.lib.stride_tricks.sliding_window_view(speed, nperseg)[starts].mean(axis=1)


def cross_spectrum(
    pair: tuple, x: np.ndarray, y: np.ndarray, speed: np.ndarray, fs: float, options
) -> CrossSpectrum | None:
    """Two channels' Welch spectra over one section's samples, on Hann segments of
    ``options.transmissibility_segment_m`` (half overlapping; a segment with a
    bad sample in either channel, or whose speed leaves +-``max_speed_change``, is left
    out). None without a good segment.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> options = SectionOptions(transmissibility_segment_m=100.0)
    >>> x = rng.normal(size=20480)
    >>> y = 2.0 * x  # y = 2 x: the transmissibility is 2, coherence 1
    >>> c = cross_spectrum(("a", "b"), x, y, np.full(x.size, 20.0), 2048.0, options)
    >>> c.segments, bool(np.allclose(c.gxy[1:] / c.gxx[1:], 2.0))
    (3, True)
    """
    # quantised to steps of 2^(1/32) (2.2 %): sections at about one speed share a bin
    # grid, so that a window can pool their spectra bin by bin
    # (from the median speed: a speed ramp at the start of a section does not move it)
    length_m = options.transmissibility_segment_m or 0.95 * options.section_length_m
    exact = fs * length_m / float(np.median(speed))
    nperseg = round(2.0 ** (round(32.0 * np.log2(max(exact, 16.0))) / 32.0))
    nperseg = nperseg + nperseg % 2
    bad = np.isnan(x) | np.isnan(y)
    starts, bad_segment, moving = _good_segments(bad, speed, nperseg, options)
    good = ~bad_segment & ~moving
    if not np.any(good):
        return None
    args = {
        "fs": fs,
        "window": "hann",
        "nperseg": nperseg,
        "noverlap": nperseg - nperseg // 2,
        "detrend": "constant",
        "scaling": "density",
        "mode": "complex",
    }
    f, _, sx = scipy.signal.spectrogram(np.where(bad, 0.0, x), **args)
    _, _, sy = scipy.signal.spectrogram(np.where(bad, 0.0, y), **args)
    sx, sy = sx[:, : starts.size][:, good], sy[:, : starts.size][:, good]
    one_sided = np.full(f.size, 2.0)
    one_sided[0] = 1.0
    if nperseg % 2 == 0:
        one_sided[-1] = 1.0
    return CrossSpectrum(
        x=pair[0],
        y=pair[1],
        frequencies_hz=f,
        gxx=one_sided * np.mean(np.abs(sx) ** 2, axis=1),
        gyy=one_sided * np.mean(np.abs(sy) ** 2, axis=1),
        gxy=one_sided * np.mean(np.conj(sx) * sy, axis=1),
        segments=int(np.count_nonzero(good)),
        nperseg=nperseg,
        sample_rate_hz=fs,
        speed_mps=float(window_mean(speed, nperseg, starts)[good].mean()),
    )


def channel_spectrum(
    name: str,
    x: np.ndarray,
    speed: np.ndarray,
    fs: float,
    options: SectionOptions,
    discarded: dict,
) -> WelchSpectrum | None:
    """One channel's Welch estimate over one section's samples.

    ``x`` (m/s², (n,), NaN where bad) and ``speed`` (m/s at each sample, (n,)) sampled at
    ``fs`` Hz. Discarded segments are counted into ``discarded``; None (and
    ``<name>:dropped``) when fewer than ``options.min_segments`` are good.
    """
    nperseg = round(fs * options.segment_m(name) / speed.mean())
    nperseg = max(nperseg + nperseg % 2, 16)  # even, for the half-segment overlap
    step = nperseg // 2
    n_seg = (x.size - nperseg) // step + 1 if x.size >= nperseg else 0
    if n_seg < 1:
        discarded[f"{name}:dropped"] = 1
        return None
    starts = np.arange(n_seg) * step
    window = np.lib.stride_tricks.sliding_window_view
    bad = window(np.isnan(x), nperseg)[starts].any(axis=1)
    v = window(speed, nperseg)[starts]
    mean = v.mean(axis=1)
    moving = (v.max(axis=1) > mean * (1 + options.max_speed_change)) | (
        v.min(axis=1) < mean * (1 - options.max_speed_change)
    )
    good = ~bad & ~moving
    discarded[f"{name}:bad_samples"] = int(np.count_nonzero(bad))
    discarded[f"{name}:speed_change"] = int(np.count_nonzero(moving & ~bad))
    if np.count_nonzero(good) < options.min_segments:
        discarded[f"{name}:dropped"] = 1
        return None
    f, _, sxx = scipy.signal.spectrogram(
        np.where(np.isnan(x), 0.0, x),
        fs=fs,
        window="hann",
        nperseg=nperseg,
        noverlap=nperseg - step,
        detrend="constant",
        scaling="density",
        mode="psd",
    )
    sxx = sxx[:, :n_seg]
    return WelchSpectrum(
        channel=name,
        frequencies_hz=f,
        psd=sxx[:, good].mean(axis=1),
        segments=int(np.count_nonzero(good)),
        lag_pairs=tuple(
            int(np.count_nonzero(good[lag:] & good[:-lag])) for lag in range(1, MAX_LAG + 1)
        ),
        nperseg=nperseg,
        sample_rate_hz=fs,
        speed_mps=float(mean[good].mean()),
    )


def fractional_octave_bands(f_lo_hz: float, f_hi_hz: float, per_decade: int = 10) -> np.ndarray:
    """Base-10 fractional-octave bands (IEC 61260) inside [f_lo, f_hi]: (n, 3) rows of
    (lower edge, centre, upper edge), Hz. ``per_decade`` bands per decade: 10 (the
    default) are the one-third-octave bands, 40 the one-twelfth-octave bands."""
    k = np.arange(
        np.floor(per_decade * np.log10(f_lo_hz)) - 1, np.ceil(per_decade * np.log10(f_hi_hz)) + 2
    )
    centre = 10.0 ** (k / per_decade)
    half = 10 ** (1 / (2 * per_decade))
    lower, upper = centre / half, centre * half
    inside = (lower >= f_lo_hz) & (upper <= f_hi_hz)
    return np.column_stack([lower, centre, upper])[inside]


def bin_resolved_bands(
    f_lo_hz: float, f_hi_hz: float, resolution_hz: float, per_decade: int = 10
) -> np.ndarray:
    """Fractional-octave bands inside [f_lo, f_hi] where they are at least one Welch bin
    wide, and one band per bin below: (n, 3) rows of (lower edge, centre, upper edge), Hz.

    A fractional-octave band is narrower than a bin below about ``per_decade / ln 10``
    bins (4.3 for one-third octaves), where a band of one bin is the finest the Welch
    estimate resolves: these bands keep every bin from ``f_lo`` up. The bin bands' edges
    lie half a bin either side of the bins (centres k * ``resolution_hz``); the last one
    ends where the first octave band begins, so that every bin belongs to one band.

    Examples
    --------
    >>> bin_resolved_bands(2.0, 10.0, 1.0).round(2)
    array([[1.5 , 2.  , 2.5 ],
           [2.5 , 3.  , 3.5 ],
           [3.5 , 4.  , 4.47],
           [4.47, 5.01, 5.62],
           [5.62, 6.31, 7.08],
           [7.08, 7.94, 8.91]])
    """
    octave = fractional_octave_bands(f_lo_hz, f_hi_hz, per_decade)
    octave = octave[octave[:, 2] - octave[:, 0] >= resolution_hz]
    start = octave[0, 0] if octave.size else f_hi_hz
    k = np.arange(np.ceil(f_lo_hz / resolution_hz), np.ceil(start / resolution_hz))
    centre = k * resolution_hz
    lower = centre - 0.5 * resolution_hz
    upper = np.append(lower[1:], start)[: k.size]
    return np.vstack([np.column_stack([lower, centre, upper]), octave])
