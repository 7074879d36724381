"""Measured vs predicted spectra, the track roughness behind them, and the vehicle's fit.

**Model of a measured band.** Every predicted PSD is linear in the irregularity PSD. With
the configured spectrum split into the part that scales with the roughness A_v and the
fixed short-wave part (:meth:`ridepsd.model.spectra.TrackSpectrum.temporal_parts_per_hz`),
the expected Welch estimate of channel c at bin k is

    mu_k(theta) = g_c [theta a_long(f_k) + a_short(f_k)] + n_c,
    a_part(f_k) = int G_c(f) S_part(f) K(f - f_k) df,

with G_c the unit gain (:mod:`ridepsd.estimation.models`), K the Hann segment's spectral
window (the prediction smoothed by the same kernel as the measurement), n_c the sensor
noise floor and g_c the channel's calibration gain (1 until :func:`calibrate`);
theta = A_v / A_v(configured). A band's mean P_b over its bins is modelled as
mu_b chi²_nu / nu with the degrees of freedom nu_b of :meth:`WelchSpectrum.dof`.

**Estimate.** One-third-octave bands, bins at the sleeper-passing multiples k v / l
masked. The channels an accelerometer set provides are coherent (one irregularity drives
them all), so their periodograms share their randomness and cannot be added as independent
evidence: each band is taken from the one channel with the most Fisher information there
(decided from the prediction, not the data), and the bands, disjoint in frequency, are
independent. theta maximises the Gamma likelihood sum_b (nu_b / 2)(-ln mu_b - P_b / mu_b)
(Fisher scoring in ln theta); its standard error is the inverse Fisher information, the
interval ln theta +- z SE. Class probabilities follow from the same normal law of ln A_v
over the class ranges of :func:`ridepsd.model.spectra.roughness_class_bounds`.

**Deviation and fit.** Per channel and band the ratio P_b / mu_b (configured roughness)
with its chi-square interval and a flag at the false-alarm rate ``band_false_alarm``;
per channel the deviance sum_b nu_b (r_b - 1 - ln r_b) about the channel's own best
theta with its chi-square p-value: a vehicle that does not behave like the model changes
the shape of the spectra, which no roughness scale can absorb.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import scipy.signal
import scipy.stats

from ridepsd.estimation.models import GainSource
from ridepsd.estimation.spectra import (
    SectionSpectra,
    WelchCovariance,
    WelchSpectrum,
    bin_resolved_bands,
    fractional_octave_bands,
)
from ridepsd.model.channels import AXLE_BOX_CHANNELS, BOGIE_CHANNELS, CAR_BODY_CHANNELS
from ridepsd.model.params import ModelParameters
from ridepsd.model.spectra import TrackSpectrum, roughness_class_bounds, spectrum_by_name

__all__ = [
    "BandFit",
    "Calibration",
    "ChannelFit",
    "EstimatorOptions",
    "RoughnessEstimate",
    "SectionEstimate",
    "band_covariance",
    "calibrate",
    "channel_bands",
    "estimate_section",
]

# with an identified vehicle (EstimatorOptions.reference): the share of the fault
# false-alarm rate given to the elements' factor tests; the channel tests keep the rest
ELEMENT_SHARE = 0.8

# per sensor family: car body (centre and pivots), bogie frames, axle boxes
DEFAULT_BAND_LIMITS_HZ = {
    **dict.fromkeys(CAR_BODY_CHANNELS, (0.5, 20.0)),
    **dict.fromkeys(BOGIE_CHANNELS, (1.0, 200.0)),
    **dict.fromkeys(AXLE_BOX_CHANNELS, (2.0, 800.0)),
}


@dataclass(frozen=True)
class EstimatorOptions:
    """What an estimate assumes.

    Attributes
    ----------
    spectrum : str
        The configured irregularity spectrum (its A_v is the reference of theta).
    noise_psd : dict of str -> float
        Sensor noise floor per channel, white, (m/s²)²/Hz (default 0).
    band_limits_hz : dict of str -> (float, float)
        Bands used per channel (also cut at 0.8 x Nyquist and 3 Welch bins).
    calibration : dict of str -> float
        Per-channel gains g_c (from :func:`calibrate`; default 1).
    calibration_se_log : dict of str -> float
        Standard error of ln g_c (from :func:`calibrate`; default 0): a persistent error,
        added to every section's roughness interval and to the vehicle-fault tests, which
        would otherwise read a calibration error accumulated over sections as a fault.
    discrepancy : dict of str -> float
        Per channel tau_c, the model's error per band on the ln scale (from
        :func:`ridepsd.estimation.identify.identify_vehicle`; default 0): every band of
        the channel carries the extra relative variance tau_c² (its dof become
        2 / (2 / nu + tau²)), and the part of a channel's roughness error it causes is
        the same in every section (added to the vehicle tests like a calibration error).
    passing_mask_bins : float
        Bins within this many bins of a sleeper-passing multiple are masked.
    levels : tuple of float
        Confidence levels of the roughness intervals.
    band_false_alarm : float
        False-alarm rate of one band's deviation flag.
    fault_false_alarm : float
        False-alarm rate of a section's vehicle-fault flag (all its tests together).
    reference : VehicleReference, optional
        The identified vehicle (:class:`ridepsd.estimation.diagnosis.VehicleReference`):
        each section also tests the suspension elements' factors against it over the
        fault window (:attr:`SectionEstimate.diagnosis`), and a section whose element has
        changed is estimated with the changed factor.
    fault_window : int
        Sections whose evidence the vehicle-fault flag accumulates: this one and up to
        ``fault_window - 1`` before it (5 sections of 200 m: 1 km of track). A degraded
        damper moves every section's channel ratios the same way; a chance misfit does
        not persist.
    min_bins : int
        A band needs this many unmasked bins.
    bands_per_decade : int
        Band density: 10, one-third-octave bands (the estimator's); the identification
        uses narrower ones (:attr:`ridepsd.estimation.identify.IdentifyOptions.bands_per_decade`).
    resolved_bands : bool
        Below the frequency where a fractional-octave band is one Welch bin wide, one
        band per bin (:func:`~ridepsd.estimation.spectra.bin_resolved_bands`),
        ``min_bins`` ignored: every bin the Welch estimate resolves from the third (the
        fault evidence's bands, where an element's signature lies in the few lowest
        bins; the roughness estimate keeps the octave bands of two bins or more).
    """

    spectrum: str = "fra4"
    noise_psd: dict = field(default_factory=dict)
    band_limits_hz: dict = field(default_factory=lambda: dict(DEFAULT_BAND_LIMITS_HZ))
    calibration: dict = field(default_factory=dict)
    calibration_se_log: dict = field(default_factory=dict)
    discrepancy: dict = field(default_factory=dict)
    passing_mask_bins: float = 1.5
    levels: tuple = (0.9, 0.95)
    band_false_alarm: float = 0.01
    fault_false_alarm: float = 0.01
    fault_window: int = 5
    min_bins: int = 2
    bands_per_decade: int = 10
    resolved_bands: bool = False
    reference: object | None = field(default=None, compare=False)

    def __post_init__(self):
        track = spectrum_by_name(self.spectrum)
        if track.roughness is None:
            raise ValueError(f"spectrum {self.spectrum!r} has no FRA roughness A_v to scale")
        for level in self.levels:
            if not 0 < level < 1:
                raise ValueError(f"levels {self.levels}: need values in (0, 1)")
        for name in ("band_false_alarm", "fault_false_alarm"):
            rate = getattr(self, name)
            if not 0 < rate < 0.5:
                raise ValueError(f"{name} = {rate!r}: a false-alarm rate needs 0 < rate < 0.5")
        for name, tau in self.discrepancy.items():
            if not (np.isfinite(tau) and tau >= 0):
                raise ValueError(f"discrepancy of {name} = {tau!r}: need a finite value >= 0")
        if not (isinstance(self.bands_per_decade, int) and self.bands_per_decade >= 3):
            raise ValueError(f"bands_per_decade = {self.bands_per_decade!r}: need an integer >= 3")
        if not (isinstance(self.fault_window, int) and self.fault_window >= 1):
            raise ValueError(f"fault_window = {self.fault_window!r}: need an integer >= 1")

    @property
    def track(self) -> TrackSpectrum:
        return spectrum_by_name(self.spectrum)


@dataclass(frozen=True)
class BandFit:
    """One channel's band: measured, expected, and their ratio.

    ``measured`` and the ``expected_*`` values are mean PSDs over the band's bins,
    (m/s²)²/Hz; ``ratio`` = measured / expected at the configured roughness with its
    chi-square interval (``ratio_low``, ``ratio_high``, at 1 - band_false_alarm) and
    ``deviates`` when 1 lies outside it; ``dof`` includes the model discrepancy
    ``discrepancy`` (tau², relative variance of the band's model error); ``rescaled``:
    the expected parts were changed after the Welch tables (another parameter set,
    :mod:`ridepsd.estimation.parametric`), which then keep their relative covariance.
    """

    lower_hz: float
    centre_hz: float
    upper_hz: float
    bins: int
    dof: float
    measured: float
    expected_long: float
    expected_short: float
    noise: float
    ratio: float
    ratio_low: float
    ratio_high: float
    deviates: bool
    discrepancy: float = 0.0
    rescaled: bool = False
    covariance: WelchCovariance | None = field(default=None, repr=False, compare=False)
    bin_index: np.ndarray | None = field(default=None, repr=False, compare=False)

    def expected(self, theta: float) -> float:
        return theta * self.expected_long + self.expected_short + self.noise


@dataclass(frozen=True)
class ChannelFit:
    """One channel of a section: its bands, its own roughness scale and its fit.

    ``theta`` and ``theta_se_log`` are the channel's own estimate (ln-scale standard error);
    ``deviance`` the misfit about it with ``p_value`` (chi-square, bands - 1 dof);
    ``discrepancy_se_log`` the part of ``theta_se_log`` the model's discrepancy causes,
    the same in every section.
    """

    channel: str
    bands: tuple
    theta: float
    theta_se_log: float
    deviance: float
    p_value: float
    discrepancy_se_log: float = 0.0


@dataclass(frozen=True)
class RoughnessEstimate:
    """The roughness of a section.

    Attributes
    ----------
    theta : float
        A_v / A_v(configured).
    a_v : float
        A_v, cm²·rad/m.
    se_log : float
        Standard error of ln A_v.
    intervals : dict of float -> (float, float)
        A_v interval per confidence level.
    class_probabilities : dict of int -> float
        FRA class 1..6.
    most_probable_class : int
    bands : int
        Bands used (from all channels).
    track : str
        ``rougher`` / ``smoother`` than configured (theta = 1 outside the interval of
        the widest level), or ``as configured``.
    """

    theta: float
    a_v: float
    se_log: float
    intervals: dict
    class_probabilities: dict
    most_probable_class: int
    bands: int
    track: str = "as configured"

    @property
    def db(self) -> float:
        """10 log10 theta: dB relative to the configured roughness."""
        return float(10 * np.log10(self.theta))


@dataclass(frozen=True)
class SectionEstimate:
    """Everything estimated in one section."""

    section: SectionSpectra
    roughness: RoughnessEstimate | None
    channels: dict
    fault: bool
    fault_p_value: float
    excluded_channels: tuple = ()
    fault_sections: int = 1
    diagnosis: object | None = None
    evidence: object | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict:
        """JSON-ready summary (no arrays)."""
        s = self.section
        out = {
            "index": s.index,
            "start_m": s.start_m,
            "end_m": s.end_m,
            "start_s": s.start_s,
            "end_s": s.end_s,
            "speed_kmh": s.speed_mps * 3.6,
            "discarded": dict(s.discarded),
            "fault": self.fault,
            "fault_p_value": self.fault_p_value,
            "fault_sections": self.fault_sections,
            "excluded_channels": list(self.excluded_channels),
            "diagnosis": self.diagnosis.to_dict() if self.diagnosis is not None else None,
            "channels": {},
        }
        if self.roughness is not None:
            r = self.roughness
            out["roughness"] = {
                "theta": r.theta,
                "db": r.db,
                "a_v_cm2_rad_per_m": r.a_v,
                "se_log": r.se_log,
                "intervals": {f"{level:g}": list(bounds) for level, bounds in r.intervals.items()},
                "class_probabilities": {str(k): p for k, p in r.class_probabilities.items()},
                "most_probable_class": r.most_probable_class,
                "bands": r.bands,
                "track": r.track,
            }
        for name, fit in self.channels.items():
            out["channels"][name] = {
                "segments": s.spectra[name].segments,
                "theta": fit.theta,
                "theta_se_log": fit.theta_se_log,
                "deviance": fit.deviance,
                "p_value": fit.p_value,
                "deviating_bands": int(sum(b.deviates for b in fit.bands)),
                "bands": [
                    {
                        "centre_hz": b.centre_hz,
                        "dof": b.dof,
                        "measured": b.measured,
                        "expected": b.expected(1.0),
                        "ratio": b.ratio,
                        "ratio_interval": [b.ratio_low, b.ratio_high],
                        "deviates": b.deviates,
                    }
                    for b in fit.bands
                ],
            }
        return out


def channel_bands(spectrum: WelchSpectrum, gains, options: EstimatorOptions, spacing_m):
    """The channel's :class:`BandFit` list (ratios at the configured roughness) from
    ``gains`` (a :class:`~ridepsd.estimation.models.UnitGains` at the spectrum's speed);
    ``spacing_m``: the sleeper spacing, whose passing multiples are masked."""
    name = spectrum.channel
    f = spectrum.frequencies_hz
    df = spectrum.resolution_hz
    lo, hi = options.band_limits_hz.get(name, (1.0, 0.4 * spectrum.sample_rate_hz))
    lo, hi = max(lo, 3 * df), min(hi, 0.4 * spectrum.sample_rate_hz)
    min_bins = 1 if options.resolved_bands else options.min_bins
    if hi <= lo:
        bands = np.empty((0, 3))
    elif options.resolved_bands:
        bands = bin_resolved_bands(lo, hi, df, options.bands_per_decade)
    else:
        bands = fractional_octave_bands(lo, hi, options.bands_per_decade)
    if bands.size == 0:
        return []
    last_bin = int(np.searchsorted(f, bands[-1, 2]))
    noise = float(options.noise_psd.get(name, 0.0))
    gain = float(options.calibration.get(name, 1.0))
    tau2 = float(options.discrepancy.get(name, 0.0)) ** 2
    fine = spectrum.fine_frequencies_hz(last_bin)
    positive = fine > 0
    unit = np.zeros_like(fine)
    unit[positive] = gains.at(name, fine[positive])
    parts = options.track.temporal_parts_per_hz(np.where(positive, fine, 1.0), spectrum.speed_mps)
    scaled = np.where(positive, gain * unit * parts["long"], 0.0)
    fixed = np.where(positive, gain * unit * parts["short"] + noise, 0.0)
    covariance = WelchCovariance(spectrum, scaled, fixed, last_bin, noise=noise)
    configured = _banded(covariance.pair_sums(1.0))
    passing = spectrum.speed_mps / spacing_m
    nearest = np.abs(f - passing * np.maximum(np.round(f / passing), 1.0))
    usable = nearest > options.passing_mask_bins * df
    alpha = options.band_false_alarm
    rows = []
    for lower, centre, upper in bands:
        bins = np.flatnonzero((f >= lower) & (f < upper) & usable)
        if bins.size < min_bins:
            continue
        a_long = float(covariance.expected_scaled[bins].mean())
        a_short = float(covariance.expected_fixed[bins].mean()) - noise
        mu = a_long + a_short + noise
        variance = configured[np.ix_(bins, bins)].sum() / bins.size**2
        if mu > 0 and variance > 0:
            # nu = 2 / (relative variance), the discrepancy adding tau² to it
            dof = 2.0 * mu**2 / variance if tau2 == 0 else 2.0 / (variance / mu**2 + tau2)
            rows.append((lower, centre, upper, bins, a_long, a_short, dof))
    if not rows:
        return []
    dofs = np.array([row[-1] for row in rows])
    chi_lo = scipy.stats.chi2.ppf(alpha / 2, dofs) / dofs
    chi_hi = scipy.stats.chi2.ppf(1 - alpha / 2, dofs) / dofs
    out = []
    for (lower, centre, upper, bins, a_long, a_short, dof), lo_k, hi_k in zip(
        rows, chi_lo, chi_hi, strict=True
    ):
        measured = float(spectrum.psd[bins].mean())
        ratio = measured / (a_long + a_short + noise)
        out.append(
            BandFit(
                lower_hz=float(lower),
                centre_hz=float(centre),
                upper_hz=float(upper),
                bins=int(bins.size),
                dof=float(dof),
                measured=measured,
                expected_long=a_long,
                expected_short=a_short,
                noise=noise,
                ratio=ratio,
                ratio_low=ratio / hi_k,
                ratio_high=ratio / lo_k,
                deviates=bool(ratio < lo_k or ratio > hi_k),
                discrepancy=tau2,
                covariance=covariance,
                bin_index=bins,
            )
        )
    return out


def _fit_theta(bands) -> tuple[float, float]:
    """ML theta and the standard error of ln theta from bands (Fisher scoring; the error
    from the sandwich I^-1 Var(score) I^-1 with the bands' covariance, since adjacent
    bands share correlated bins at their edges)."""
    nu = np.array([b.dof for b in bands])
    p = np.array([b.measured for b in bands])
    a = np.array([b.expected_long for b in bands])
    fixed = np.array([b.expected_short + b.noise for b in bands])
    if not np.any(a > 0):
        return float("nan"), float("inf")
    # start: the information-weighted moment estimate
    phi = np.log(max(np.sum(nu * (p - fixed).clip(min=0)) / np.sum(nu * a), 1e-6))
    for _ in range(100):
        theta = np.exp(phi)
        mu = theta * a + fixed
        d_mu = theta * a  # d mu / d phi
        score = np.sum(0.5 * nu * (p / mu - 1.0) * d_mu / mu)
        info = np.sum(0.5 * nu * (d_mu / mu) ** 2)
        step = np.clip(score / info, -2.0, 2.0)
        phi += step
        if abs(step) < 1e-10:
            break
    theta = np.exp(phi)
    mu = theta * a + fixed
    info = np.sum(0.5 * nu * (theta * a / mu) ** 2)
    weights = 0.5 * nu * theta * a / mu**2  # d score / d P_b
    variance = weights @ band_covariance(bands, theta) @ weights
    return float(theta), float(np.sqrt(variance) / info)


def _discrepancy_error(bands, theta: float) -> float:
    """Standard error of ln theta that the bands' model discrepancy alone causes (the
    sandwich of :func:`_fit_theta` with only tau² mu² as the bands' covariance)."""
    tau2 = np.array([b.discrepancy for b in bands])
    if not np.any(tau2 > 0):
        return 0.0
    nu = np.array([b.dof for b in bands])
    a = np.array([b.expected_long for b in bands])
    mu = np.array([b.expected(theta) for b in bands])
    info = np.sum(0.5 * nu * (theta * a / mu) ** 2)
    weights = 0.5 * nu * theta * a / mu**2
    return float(np.sqrt(np.sum(weights**2 * tau2 * mu**2)) / info)


def _banded(table: np.ndarray) -> np.ndarray:
    """The dense (n, n) matrix D[i, i + d] = table[i, d + R] of a pair-sum table (n, 2R + 1)
    (:meth:`ridepsd.estimation.spectra.WelchCovariance.pair_sums`), zero beyond its reach."""
    n, width = table.shape
    reach = (width - 1) // 2
    dense = np.zeros((n, n + 2 * reach))
    rows = np.arange(n)[:, None]
    dense[rows, rows + np.arange(width)[None, :]] = table  # column j + R holds bin j
    return dense[:, reach : reach + n]


def _membership(bands, rows: int) -> np.ndarray:
    """M (n_bands, rows): 1 / bins of the band at its bins (those below ``rows``), so that
    M D M^T is the covariance of the band means."""
    m = np.zeros((len(bands), rows))
    for k, band in enumerate(bands):
        bins = band.bin_index[band.bin_index < rows]
        m[k, bins] = 1.0 / band.bin_index.size
    return m


def band_covariance(bands, theta: float) -> np.ndarray:
    """Covariance of the band means (n_bands, n_bands) at roughness scale ``theta``
    (:class:`ridepsd.estimation.spectra.WelchCovariance`): M D M^T per pair of bin grids.
    Bands of two channels on the same bin grid share one irregularity
    (:meth:`~ridepsd.estimation.spectra.WelchCovariance.coherent_with`), on different
    grids they are taken as independent here. A band whose expected value differs from
    its Welch table's (the parts scaled for another parameter set) keeps the table's
    relative covariance; each band's model discrepancy (:attr:`BandFit.discrepancy`)
    adds tau² mu² to its variance."""
    groups: dict[int, list[int]] = {}
    for k, band in enumerate(bands):
        groups.setdefault(id(band.covariance), []).append(k)
    first = {key: bands[members[0]].covariance for key, members in groups.items()}
    tables = {key: welch.pair_sums(theta) for key, welch in first.items()}
    cov = np.zeros((len(bands), len(bands)))
    keys = list(groups)
    for x, key_a in enumerate(keys):
        for key_b in keys[x:]:
            table = tables[key_a]
            if key_b != key_a:
                sa, sb = first[key_a].spectrum, first[key_b].spectrum
                if (sa.nperseg, sa.sample_rate_hz) != (sb.nperseg, sb.sample_rate_hz):
                    continue
                table = first[key_a].coherent_with(first[key_b]).pair_sums(theta)
            dense = _banded(table)
            a, b = groups[key_a], groups[key_b]
            m_a = _membership([bands[k] for k in a], dense.shape[0])
            m_b = _membership([bands[k] for k in b], dense.shape[0])
            block = m_a @ dense @ m_b.T
            cov[np.ix_(a, b)] = block
            cov[np.ix_(b, a)] = block.T
    # bands whose expected parts were changed after their Welch tables (a parameter
    # change, :mod:`ridepsd.estimation.parametric`) keep the tables' relative covariance
    mu = np.array([band.expected(theta) for band in bands])
    if any(band.rescaled for band in bands):
        expected = {key: welch.expected(theta) for key, welch in first.items()}
        tabled = np.array([expected[id(b.covariance)][b.bin_index].mean() for b in bands])
        scale = np.where([b.rescaled for b in bands], mu / tabled, 1.0)
        cov *= np.outer(scale, scale)
    # the model's discrepancy: independent between bands
    cov[np.diag_indices_from(cov)] += np.array([band.discrepancy for band in bands]) * mu**2
    return cov


def _deviance(bands, theta: float) -> tuple[float, float]:
    """Deviance about ``theta`` and its p-value, the chi-square law matched (Satterthwaite)
    to the correlation of the bands' standardised residuals."""
    r = np.array([b.measured / b.expected(theta) for b in bands])
    nu = np.array([b.dof for b in bands])
    deviance = float(np.sum(nu * (r - 1.0 - np.log(r))))
    mu = np.array([b.expected(theta) for b in bands])
    cov = band_covariance(bands, theta) / np.outer(mu, mu)
    scale = 1.0 / np.sqrt(np.diag(cov))
    corr = cov * np.outer(scale, scale)
    # one parameter fitted: the residuals live in B - 1 dimensions
    trace, trace2 = np.trace(corr) - 1.0, np.sum(corr**2) - 1.0
    if trace <= 0 or trace2 <= 0:
        return deviance, 1.0
    c, h = trace2 / trace, trace**2 / trace2
    return deviance, float(scipy.stats.chi2.sf(deviance / c, h))


def _information(band: BandFit) -> float:
    """Fisher information of ln theta at theta = 1 carried by one band (prediction only)."""
    return 0.5 * band.dof * (band.expected_long / band.expected(1.0)) ** 2


def estimate_section(
    section: SectionSpectra,
    gains: GainSource,
    params: ModelParameters,
    options: EstimatorOptions | None = None,
    *,
    previous: tuple = (),
) -> SectionEstimate:
    """Roughness, class probabilities, band deviations and the vehicle's fit in one section.

    Parameters
    ----------
    section : SectionSpectra
        From :func:`ridepsd.estimation.spectra.section_spectra`.
    gains : callable
        Gain source, ``speed_mps -> UnitGains`` (:mod:`ridepsd.estimation.models`).
    params : ModelParameters
        The model (its sleeper spacing sets the masked passing frequencies).
    options : EstimatorOptions, optional
    previous : tuple of SectionEstimate
        The estimates of the sections before this one, oldest first: the vehicle-fault
        flag accumulates the last ``options.fault_window - 1`` of them with this one.
    """
    options = options or EstimatorOptions()
    spacing = params.track.sleeper_spacing_m
    fits = {}
    for name, spectrum in section.spectra.items():
        bands = channel_bands(spectrum, gains(spectrum.speed_mps), options, spacing)
        if not bands:
            continue
        theta, se = _fit_theta(bands)
        deviance, p_value = (
            _deviance(bands, theta) if np.isfinite(theta) and len(bands) > 1 else (0.0, 1.0)
        )
        persistent = _discrepancy_error(bands, theta) if np.isfinite(theta) else 0.0
        fits[name] = ChannelFit(name, tuple(bands), theta, se, deviance, p_value, persistent)
    window = previous[max(len(previous) - options.fault_window + 1, 0) :]
    history = [e.channels for e in window] + [fits]
    fault_p, culprit = _vehicle_tests(history, set(fits), options.calibration_se_log)
    evidence = diagnosis = None
    if options.reference is not None:
        # two families of tests (weighted Bonferroni): the elements' factors at
        # ELEMENT_SHARE of the false-alarm rate, the channels' agreement (a net for what
        # no element explains) at the rest
        evidence = options.reference.evidence(section, gains, params, options)
        evidence_window = [e.evidence for e in window] + [evidence]
        rate = ELEMENT_SHARE * options.fault_false_alarm
        diagnosis = options.reference.diagnose(evidence_window, rate)
        element_p = diagnosis.p_value if diagnosis else 1.0
        fault_p = min(1.0, fault_p / (1 - ELEMENT_SHARE), element_p / ELEMENT_SHARE)
    fault = bool(fault_p < options.fault_false_alarm)
    if fault and diagnosis is not None and diagnosis.p_value < options.fault_false_alarm:
        # a named element has changed: the section's roughness with its new factor
        changed = options.reference.bands_under(evidence, diagnosis)
        refitted = {
            name: dataclasses.replace(fits[name], bands=tuple(bands))
            for name, bands in changed.items()
            if name in fits
        }
        return SectionEstimate(
            section=section,
            roughness=_combined(refitted, options),
            channels=fits,
            fault=True,
            fault_p_value=float(fault_p),
            fault_sections=len(history),
            diagnosis=diagnosis,
            evidence=evidence,
        )
    # channels that the vehicle's fault has moved must not move the roughness estimate:
    # drop the most implicated one until the others agree (or one is left)
    kept, p_kept = set(fits), fault_p
    while p_kept < options.fault_false_alarm and len(kept) > 1 and culprit is not None:
        kept.discard(culprit)
        p_kept, culprit = _vehicle_tests(history, kept, options.calibration_se_log)
        if options.reference is not None:
            p_kept = min(1.0, p_kept / (1 - ELEMENT_SHARE))
    excluded = tuple(name for name in fits if name not in kept)
    roughness = _combined({n: f for n, f in fits.items() if n in kept}, options)
    return SectionEstimate(
        section=section,
        roughness=roughness,
        channels=fits,
        fault=fault,
        fault_p_value=float(fault_p),
        excluded_channels=excluded,
        fault_sections=len(history),
        diagnosis=diagnosis,
        evidence=evidence,
    )


def _vehicle_tests(history: list, names: set, calibration_se_log: dict) -> tuple[float, str | None]:
    """The vehicle-fault p-value (Bonferroni over its tests) of the sections' channel fits
    ``history`` (oldest first, the current section last), over the channels ``names``,
    and the channel most implicated; ``calibration_se_log``: the channels' calibration
    errors (:attr:`EstimatorOptions.calibration_se_log`).

    Tests: each channel's deviance in the current section (its spectrum's shape) and,
    for each pair of channels, the agreement of their own roughness scales over the
    sections (one irregularity drives all; a damper changes the ratio body / bogie or
    bogie / axle box, which no roughness can): per section d = ln(theta_a / theta_b)
    with variance SE_a² + SE_b², combined by inverse variance,
    z = sum(d / var) / sqrt(sum(1 / var)). The channels' errors are positively
    correlated (same irregularity), so this variance is an upper bound and the test
    conservative; the sections are disjoint stretches of track, so their d are
    independent. The deviances are not summed over sections: with few Welch
    degrees of freedom per band (the car body's) each is a little heavier-tailed than
    its chi-square law, and a sum over 5 km of car-body sections flagged 2.5 % of
    healthy ones instead of 1 %. With one section these are that section's own tests.
    """
    current = history[-1]
    tests: list[tuple[float, tuple[str, ...]]] = [
        (current[name].p_value, (name,)) for name in sorted(names) if name in current
    ]
    usable = sorted(names)
    for i, a in enumerate(usable):
        for b in usable[i + 1 :]:
            weight, total = 0.0, 0.0
            for h in history:
                fa, fb = h.get(a), h.get(b)
                if fa is None or fb is None:
                    continue
                variance = fa.theta_se_log**2 + fb.theta_se_log**2
                if not (np.isfinite(fa.theta * fb.theta * variance) and variance > 0):
                    continue
                weight += 1.0 / variance
                total += np.log(fa.theta / fb.theta) / variance
            if weight > 0:
                # the mean over the sections, and its variance: theirs plus the gains'
                # calibration errors and the model's discrepancy, the same in every section
                known = sum(
                    calibration_se_log.get(c, 0.0) ** 2
                    + (current[c].discrepancy_se_log ** 2 if c in current else 0.0)
                    for c in (a, b)
                )
                z = (total / weight) / np.sqrt(1.0 / weight + known)
                tests.append((float(2 * scipy.stats.norm.sf(abs(z))), (a, b)))
    if not tests:
        return 1.0, None
    p_value = min(1.0, min(p for p, _ in tests) * len(tests))
    # the culprit: the channel in the most failing tests (ties: the smallest p)
    blame: dict[str, float] = {}
    for p, involved in tests:
        for name in involved:
            blame[name] = blame.get(name, 0.0) - np.log(max(p, 1e-300))
    culprit = max(blame, key=blame.get) if blame else None
    return p_value, culprit


def _combined(fits: dict, options: EstimatorOptions) -> RoughnessEstimate | None:
    """theta from the most informative channel in each band; its standard error holds
    the channels' calibration errors too."""
    best: dict[float, tuple[str, BandFit]] = {}
    for name, fit in fits.items():
        for band in fit.bands:
            key = round(band.centre_hz, 6)
            if key not in best or _information(band) > _information(best[key][1]):
                best[key] = (name, band)
    chosen = [(name, b) for name, b in best.values() if b.expected_long > 0]
    if not chosen:
        return None
    bands = [b for _, b in chosen]
    theta, se = _fit_theta(bands)
    if not np.isfinite(theta):
        return None
    se = float(np.hypot(se, _calibration_error(chosen, theta, options.calibration_se_log)))
    reference = options.track.roughness
    a_v = theta * reference
    intervals = {}
    for level in options.levels:
        z = scipy.stats.norm.ppf(0.5 + level / 2)
        intervals[level] = (float(a_v * np.exp(-z * se)), float(a_v * np.exp(z * se)))
    probabilities = {}
    for c, (lower, upper) in roughness_class_bounds().items():
        hi = scipy.stats.norm.cdf((np.log(upper) - np.log(a_v)) / se) if np.isfinite(upper) else 1
        lo = scipy.stats.norm.cdf((np.log(lower) - np.log(a_v)) / se) if lower > 0 else 0
        probabilities[c] = float(hi - lo)
    low, high = intervals[max(options.levels)]
    relative = "rougher" if low > reference else "smoother" if high < reference else "as configured"
    return RoughnessEstimate(
        theta=theta,
        a_v=float(a_v),
        se_log=se,
        intervals=intervals,
        class_probabilities=probabilities,
        most_probable_class=max(probabilities, key=probabilities.get),
        bands=len(bands),
        track=relative,
    )


def _calibration_error(chosen, theta: float, calibration_se_log: dict) -> float:
    """Standard error of ln theta from the calibration errors of the channels whose bands
    ``chosen`` ((channel, band) pairs) it was fitted on: an error d in ln g_c scales the
    model part of c's bands, which moves the ML ln theta by -d times c's share
    sum_b (nu/2) (theta a_b / mu_b) (m_b / mu_b) / sum_b (nu/2) (theta a_b / mu_b)²
    (implicit differentiation of the score; m_b the model part, mu_b with the noise).
    Channels' errors taken as independent."""
    if not calibration_se_log:
        return 0.0
    share: dict[str, float] = {}
    info = 0.0
    for name, b in chosen:
        mu = b.expected(theta)
        long = theta * b.expected_long / mu
        info += 0.5 * b.dof * long**2
        model = (theta * b.expected_long + b.expected_short) / mu
        share[name] = share.get(name, 0.0) + 0.5 * b.dof * long * model
    return float(
        np.sqrt(sum((v / info * calibration_se_log.get(n, 0.0)) ** 2 for n, v in share.items()))
    )


@dataclass(frozen=True)
class Calibration:
    """Per-channel gains g_c fitted on reference sections of known roughness, and the
    standard errors of their logarithms (what :class:`EstimatorOptions` takes as
    ``calibration`` and ``calibration_se_log``)."""

    gains: dict
    se_log: dict

    def options(self, options: EstimatorOptions) -> EstimatorOptions:
        """``options`` with these gains and their errors."""
        return dataclasses.replace(
            options, calibration=dict(self.gains), calibration_se_log=dict(self.se_log)
        )


def calibrate(
    sections,
    true_theta: float,
    gains: GainSource,
    params: ModelParameters,
    options: EstimatorOptions | None = None,
) -> Calibration:
    """Per-channel gains g_c from reference sections of known roughness (theta known):
    the ML scale of each channel's expected bands, with the standard error of its
    logarithm (one 200 m section: about 0.2 for the car body, 0.1 for the bogie and the
    axle box); :meth:`Calibration.options` puts both into the estimator's options."""
    options = options or EstimatorOptions()
    spacing = params.track.sleeper_spacing_m
    collected: dict[str, list] = {}
    for section in sections:
        for name, spectrum in section.spectra.items():
            bands = channel_bands(spectrum, gains(spectrum.speed_mps), options, spacing)
            collected.setdefault(name, []).extend(bands)
    out, errors = {}, {}
    for name, bands in collected.items():
        # the scale of the whole model term: fit theta with the short part scaled alike
        scaled = [
            dataclasses.replace(
                b, expected_long=true_theta * b.expected_long + b.expected_short, expected_short=0.0
            )
            for b in bands
        ]
        gain, se = _fit_theta(scaled)
        out[name] = gain * float(options.calibration.get(name, 1.0))
        errors[name] = se
    return Calibration(out, errors)
